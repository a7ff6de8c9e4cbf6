"""The "Presets, overlays, files" folder of one tab: the preset box, "Reset to preset",
"Overlay the current run", the download buttons (`app.sharing.downloads`) and "Load config
(JSON)" (whole or partial).

The preset box says the preset the settings in force are nearest to (it keeps its own on
a tie), marked "modified" once a setting differs from it; the tab's link starts from the
same preset (`preset_for`). So a Case 2 Show button of the Paper tab, or the case
switched to sat, turns the box to Case 2. A preset is applied on the tab's robot
(`app.sharing.links.preset_on`: the robot's defaults for its joints, reference and
horizon), and a config file may name only a robot the dashboard offers.

Threads: viser's callback threads run the buttons; a download reads the config in force
and the runs shown through the callables it is given (which take the session's locks).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence

import sims
from app.runtime import limits
from app.runtime.panel import QuietWrites
from app.sharing import downloads
from app.sharing.links import nearest_preset, preset_on
from app.views.overlay import Overlay
from app.widgets.view_controls import UserCallback
from sims import PRESET_TITLES, ConfigError, SimulationConfig, SimulationResult
from sims.config import MAX_CONFIG_BYTES

Shown = tuple[dict[str, SimulationResult] | None, Sequence[Overlay]]


class PresetsAndFiles:
    """The folder's widgets (build it inside the folder).

    Args:
        gui: the tab's GUI API, in the folder.
        preset: the preset the box starts at (a key of `sims.PRESET_TITLES`).
        quiet: the session's own writes of the settings (the box does not act on them).
        user: wraps a widget callback so it counts as somebody using the tab.
        apply_config: validates, shows and reruns a config (False, and said, if refused).
        keep_overlay: overlays the current run.
        current_config: the settings in force.
        shown: the runs shown and their overlays.
        send: sends the tab a file (name, content).
        notify: shows the tab a notification (title, body, color=...).
        offered: the robots the dashboard offers (`python -m app --robot`).
    """

    def __init__(
        self,
        gui,
        preset: str,
        *,
        quiet: QuietWrites,
        user: UserCallback,
        apply_config: Callable[[SimulationConfig], bool],
        keep_overlay: Callable[[], None],
        current_config: Callable[[], SimulationConfig],
        shown: Callable[[], Shown],
        send: Callable[[str, bytes], None],
        notify: Callable[..., None],
        offered: Sequence[str] = sims.robots.NAMES,
    ):
        self._offered = tuple(offered)
        self._apply_config, self._current_config, self._shown = apply_config, current_config, shown
        self._send, self._notify, self._quiet = send, notify, quiet
        self.preset = gui.add_dropdown(
            "Preset",
            tuple(PRESET_TITLES.values()),
            initial_value=PRESET_TITLES[preset],
            hint="Choosing one applies it; later changes are yours until a reset.",
        )
        self.preset.on_update(quiet.unless_writing(self._apply_preset))
        reset = gui.add_button("Reset to preset")
        reset.on_click(quiet.unless_writing(self._apply_preset))
        keep = gui.add_button(
            "Overlay the current run",
            hint="Drawn dashed under the next runs; the History tab "
            "(left) lists every run, to show, rename and compare.",
        )
        keep.on_click(user(keep_overlay))
        for kind, label in downloads.KINDS.items():
            button = gui.add_button(label)
            button.on_click(lambda _, kind=kind: self.download(kind))
        upload = gui.add_upload_button("Load config (JSON)", mime_type="application/json")
        upload.on_upload(lambda event: self.load_config(event.target.value))

    def preset_for(self, config: SimulationConfig) -> str:
        """The preset `config` is nearest to, the box's own on a tie (`nearest_preset`)."""
        return nearest_preset(config, self._preset_name())

    def mark_preset(self, config: SimulationConfig) -> None:
        """The preset box shows the preset `config` is nearest to (`preset_for`), and says
        "modified" once a setting of `config` differs from it."""
        name = self.preset_for(config)
        if self.preset.value != PRESET_TITLES[name]:
            with self._quiet.writing():  # showing it, not applying it
                self.preset.value = PRESET_TITLES[name]
        label = "Preset" if config == preset_on(name, config.robot) else "Preset (modified)"
        if self.preset.label != label:
            self.preset.label = label

    def load_config(self, uploaded) -> None:
        """Apply an uploaded config JSON (`uploaded.name`, `uploaded.content`), whole or
        partial: the settings it leaves out keep their current values."""
        try:
            limits.check_robot(_robot_in(uploaded.content, self._current_config()), self._offered)
            config, names = self._current_config().with_json_overrides(uploaded.content)
        except ConfigError as error:
            self._notify(f"Could not load {uploaded.name}", str(error), color="red")
            return
        if self._apply_config(config):
            shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
            body = (
                f"{shown} applied over the current settings; the others kept theirs."
                if len(names) < len(sims.PARAMETERS)
                else "Every setting from the file."
            )
            self._notify("Config loaded", f"{uploaded.name}: {body}", color="green")

    def download(self, kind: str) -> None:
        """Send the file of `kind` (a key of `app.sharing.downloads.KINDS`)."""
        results, overlays = self._shown()
        downloads.download(
            kind, self._current_config(), results, overlays, send=self._send, notify=self._notify
        )

    def _preset_name(self) -> str:
        return next(n for n, title in PRESET_TITLES.items() if title == self.preset.value)

    def _apply_preset(self) -> None:
        """The preset on the tab's robot."""
        self._apply_config(preset_on(self._preset_name(), self._current_config().robot))


def _robot_in(content: bytes, current: SimulationConfig) -> object:
    """The robot a config file names (the current one when it names none, or when it is
    no JSON object, or too large: `with_json_overrides` says so)."""
    if len(content) > MAX_CONFIG_BYTES:
        return current.robot
    try:
        data = json.loads(content)
    except ValueError:
        return current.robot
    return data.get("robot", current.robot) if isinstance(data, dict) else current.robot
