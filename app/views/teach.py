"""The arm's own controls in one tab: teach mode, which poses the arm by hand one joint
at a time (like `teach()` in Corke's Robotics Toolbox), and the views that tell the
chosen controllers apart once their arms look alike (side by side, the error magnified).
What the "Compare arms" folder shows is an `ArmsView`, which the tab's link carries
(`app.sharing.links`).

Threads: the widget callbacks run on viser's callback threads and change the scene under
the session's display lock, like every other change of what is displayed. The clock's
thread keeps posing the arm for the playback (`ArmScene.pose_at`), which leaves it alone
while teaching. The sliders are the robot's joints (`set_robot`: another robot's, within
its URDF's limits); the tool position shown comes from `sims.robots.kinematics`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.runtime.panel import QuietWrites
from app.views.scene import LAYOUTS, ONE_ARM, SIDE_BY_SIDE, ArmScene, Playback, joint_limits
from app.views.staging import is_puma
from sims import robots
from sims.robots import Robot
from sims.robots.kinematics import tool_link, tool_positions

MAGNIFICATIONS = (1, 10, 100, 1000)  # k: the arms drawn at q_d + k (q - q_d)
# The set has one to five controllers (the "Controllers" folder): an arm each.
LAYOUT_TITLES = {ONE_ARM: "One, with the reference", SIDE_BY_SIDE: "Side by side, one each"}
SLIDER_STEP_DEG = 0.1
TEACH_HINT = "Tick Teach to pose the arm by hand; the playback pauses meanwhile."


@dataclass(frozen=True)
class ArmsView:
    """What the "Compare arms" folder shows: the arms' layout (`ONE_ARM`, `SIDE_BY_SIDE`)
    and the error magnification k (one of `MAGNIFICATIONS`)."""

    layout: str = ONE_ARM
    magnification: int = 1


class ArmViewControls:
    """The "Compare arms" and "Teach" folders of one tab.

    Args:
        gui: where the folders go.
        display_lock: the session's lock over what is displayed.
        scene: returns the tab's scene (it is built after the controls).
        playback: returns the tab's playback clock (likewise).
        set_playing: plays or pauses the playback and says so on its button.
        play_button: the Play/Pause button, disabled while teaching.
        on_change: called with the new `ArmsView` once the arms show it (the tab's link
            carries it).
    """

    def __init__(
        self,
        gui,
        display_lock: threading.RLock,
        *,
        scene: Callable[[], ArmScene],
        playback: Callable[[], Playback],
        set_playing: Callable[[bool], None],
        play_button,
        on_change: Callable[[ArmsView], None] | None = None,
    ):
        self._lock, self._scene, self._playback = display_lock, scene, playback
        self._set_playing, self._play = set_playing, play_button
        self._on_change = on_change or (lambda _arms: None)
        self._quiet = QuietWrites()  # our own writes of the sliders
        self._resume = False  # whether the playback played when teaching began
        self.robot = robots.get(robots.DEFAULT)
        self.limits = joint_limits(self.robot)
        with gui.add_folder("Compare arms", expand_by_default=False):
            self.layout = gui.add_dropdown(
                "Arms",
                tuple(LAYOUT_TITLES.values()),
                hint="After ~2 s the arms look alike: see the chosen controllers' arms side "
                "by side, or magnify their error.",
            )
            self.layout.on_update(lambda _: self._show())
            self.magnification = gui.add_dropdown(
                "Error magnified",
                tuple(f"x{k}" for k in MAGNIFICATIONS),
                hint="Arms drawn at q_d + k (q - q_d), k times the tracking error (at most "
                "half a turn); the ghost stays at the reference q_d.",
            )
            self.magnification.on_update(lambda _: self._show())
        with gui.add_folder("Teach", expand_by_default=False) as self._teach_folder:
            self.teaching = gui.add_checkbox(
                "Teach: pose by hand",
                False,
                hint="The arm follows the sliders; untick to go back to the playback.",
            )
            self.teaching.on_update(lambda _: self._set_teaching(self.teaching.value))
            self._gui = gui
            self.sliders = self._add_sliders()
            self.readout = gui.add_html(_readout_html(None, self.robot))

    def _add_sliders(self) -> list:
        """A slider per joint of the robot, within its URDF's limits, under the checkbox
        (in the Teach folder: the caller is in it)."""
        sliders = []
        count = len(self.limits)
        for joint, (lower, upper) in enumerate(np.rad2deg(self.limits), start=1):
            slider = self._gui.add_slider(
                f"q{joint} (deg)",
                round(lower, 1),
                round(upper, 1),
                SLIDER_STEP_DEG,
                0.0,
                disabled=not self.teaching.value,
                hint=f"Joint {joint}, within the URDF's limits.",
                # Between the checkbox and the readout, whatever was built before.
                order=self.teaching.order + joint / (count + 1),
            )
            slider.on_update(lambda _: self._on_slider())
            sliders.append(slider)
        return sliders

    def set_robot(self, robot: Robot) -> None:
        """Teach `robot`'s joints from now on (teaching, if on, ends first)."""
        with self._lock:
            if robot is self.robot:
                return
            if self._scene().teaching:
                self._set_teaching(False)
            self.teaching.value = False
            self.robot, self.limits = robot, joint_limits(robot)
            for slider in self.sliders:
                slider.remove()
            with self._teach_folder:
                self.sliders = self._add_sliders()
            self.readout.content = _readout_html(None, robot)

    @property
    def angles(self) -> np.ndarray:
        """The sliders' joint angles (rad)."""
        return np.deg2rad([slider.value for slider in self.sliders])

    @property
    def arms(self) -> ArmsView:
        """What the dropdowns ask the arms to show."""
        return ArmsView(
            LAYOUTS[tuple(LAYOUT_TITLES.values()).index(self.layout.value)],
            int(self.magnification.value.lstrip("x")),
        )

    def open(self, changes: dict[str, object]) -> None:
        """The arms a link asks for (`ArmsView` fields), in the dropdowns and the scene."""
        if "layout" in changes:
            self.layout.value = LAYOUT_TITLES[changes["layout"]]
        if "magnification" in changes:
            self.magnification.value = f"x{changes['magnification']}"

    def _show(self) -> None:
        arms = self.arms
        self._playback().touch()
        with self._lock:
            self._scene().show(layout=arms.layout, magnification=float(arms.magnification))
        self._playback().redraw()
        self._on_change(arms)

    def _set_teaching(self, on: bool) -> None:
        playback, scene = self._playback(), self._scene()
        playback.touch()
        with self._lock:
            if on == scene.teaching:
                return
            if on:
                self._resume = playback.playing
                self._set_playing(False)
                start = np.clip(scene.angles_at(playback.time), *self.limits.T)
                with self._quiet.writing():
                    for slider, angle in zip(self.sliders, np.rad2deg(start), strict=True):
                        slider.value = round(float(angle), 1)
                self._pose()
            else:
                scene.end_teach()
                self.readout.content = _readout_html(None, self.robot)
            for slider in self.sliders:
                slider.disabled = not on
            self._play.disabled = on
            if not on:
                self._set_playing(self._resume or playback.playing)
        playback.redraw()

    def _on_slider(self) -> None:
        if self._quiet.active or not self.teaching.value:
            return
        self._playback().touch()
        with self._lock:
            if self._scene().teaching:
                self._pose()

    def _pose(self) -> None:
        """Under the display lock: the arm at the sliders' angles, and where its tool is."""
        angles = self.angles
        self._scene().teach(angles)
        self.readout.content = _readout_html(angles, self.robot)


def _readout_html(angles: np.ndarray | None, robot: Robot) -> str:
    """Where the robot's tool is at `angles` (None: the hint instead)."""
    if angles is None:
        return f'<div id="teach-readout" style="font-size:0.85em">{TEACH_HINT}</div>'
    x, y, z = tool_positions(robot, angles[None, :])[0]
    q = ", ".join(f"{a:.3f}" for a in angles)
    tool = "flange" if is_puma(robot) else tool_link(robot)
    return (
        f'<div id="teach-readout" style="font-size:0.85em">Tool ({tool}) at '
        f"x = {x:.3f} m, y = {y:.3f} m, z = {z:.3f} m<br>q = ({q}) rad"
        "</div>"
    )
