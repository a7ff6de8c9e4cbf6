"""Teach mode and the compare views of the arm: the sliders pose the joint frames at
exactly their angles (and the tool position shown is the drawn flange's), the playback
pauses while teaching and resumes after; side by side, three arms each follow their own
controller's run, built once and then only posed; a magnified arm is drawn at
q_d + k (q - q_d) and sends a pose only when that drawn arm moved by 0.004 rad. Then
once in headless Chromium, with screenshots in test-output/."""

from __future__ import annotations

import re
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from chromium import OUTPUT, WAIT_MS, click, dashboard_page, wait_until
from fakes import IDLE_TIMEOUT, FakeClient, fake_tab

import assets
from app.session import Session
from app.views.joint_poses import joint_orientations, magnified_angles
from app.views.scene import ONE_ARM, SIDE_BY_SIDE, VISIBLE_RAD, ArmScene, JointFrames
from app.views.teach import LAYOUT_TITLES
from sims import CONTROLLERS
from sims.robots.puma560.parameters import tool_positions

SHORT = {"duration": 4.0, "window_start": 1.0}


@pytest.fixture
def tab(server):
    with fake_tab(server, autoplay=True) as session:
        assert session.apply_config(session.config.with_values(SHORT))
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        # The test draws the frames itself: the clock stops ticking this tab, and a job
        # run on the clock's thread after that says no tick of it is still under way.
        session.clock.remove(session.playback)
        detached = threading.Event()
        session.clock.call_later(0.0, detached.set)
        assert detached.wait(IDLE_TIMEOUT)
        yield session
    server.scene.reset()


def actuated_wxyz(frames: JointFrames) -> np.ndarray:
    return np.array([frames.handles[i].wxyz for i in frames.actuated])


def drawn_flange(frames: JointFrames) -> np.ndarray:
    """The flange position of the arm as drawn: the joint frames' poses chained."""
    pose = np.eye(4)
    for handle in frames.handles:  # a serial chain, in joint-map order
        step = np.eye(4)
        step[:3, :3] = viser.transforms.SO3(np.asarray(handle.wxyz)).as_matrix()
        step[:3, 3] = handle.position
        pose = pose @ step
    return pose[:3, 3]


def samples(run, times: np.ndarray) -> np.ndarray:
    """Which sample of a run each playback time shows."""
    return np.minimum(np.searchsorted(run.time, times), len(run.time) - 1)


def paused_at(tab: Session, t: float) -> None:
    """Pause and draw the frame at playback time t (as the clock would)."""
    tab.playback_controls.set_playing(False)
    tab.playback.seek(t)
    tab.playback_controls.render(t)


def test_teach_poses_the_joints_at_the_slider_angles_and_shows_the_drawn_flange(tab):
    scene, view = tab.scene, tab.arm_view
    assert tab.playback.playing  # autoplay
    view.teaching.value = True
    assert not tab.playback.playing and tab.playback_controls.play.disabled
    assert not any(slider.disabled for slider in view.sliders)
    assert not scene._roots["/ghost"].visible  # the arm alone
    for slider, degrees in zip(view.sliders, (30.0, -45.5, 60.0), strict=True):
        slider.value = degrees
    angles = np.deg2rad([30.0, -45.5, 60.0])
    np.testing.assert_array_equal(view.angles, angles)
    full = np.append(angles, np.zeros(3))
    expected = joint_orientations(
        scene.arm.origin_wxyz[scene.arm.actuated], scene.arm.axes, full[None, :]
    )[0]
    np.testing.assert_array_equal(actuated_wxyz(scene.arm), expected)

    # The same rotations as the URDF's own kinematics (rounding only).
    urdf = assets.load_urdf(load_meshes=False)
    urdf.update_cfg(full)
    joints = list(urdf.joint_map.values())
    for i, handle in zip(scene.arm.actuated, actuated_wxyz(scene.arm), strict=True):
        rotation = viser.transforms.SO3(handle).as_matrix()
        np.testing.assert_allclose(
            rotation, urdf.get_transform(joints[i].child, joints[i].parent)[:3, :3], atol=1e-12
        )

    # The readout is the flange the page draws, to its three decimals.
    flange = drawn_flange(scene.arm)
    np.testing.assert_allclose(flange, tool_positions(angles[None, :])[0], atol=1e-12)
    shown = [float(v) for v in re.findall(r"[xyz] = (-?\d+\.\d+) m", view.readout.content)]
    np.testing.assert_allclose(shown, flange, atol=5e-4)

    # The playback leaves the taught pose alone (a scrub, a redraw).
    tab.playback.seek(2.0)
    tab.playback_controls.render(2.0)
    np.testing.assert_array_equal(actuated_wxyz(scene.arm), expected)

    view.teaching.value = False
    assert tab.playback.playing and not tab.playback_controls.play.disabled  # back to the playback
    assert all(slider.disabled for slider in view.sliders)
    paused_at(tab, 2.0)
    track = scene.track
    np.testing.assert_array_equal(actuated_wxyz(scene.arm), track.arm[track.frame(2.0)])
    assert scene._roots["/ghost"].visible


def test_teach_starts_from_the_pose_shown_and_keeps_the_joint_limits(tab):
    paused_at(tab, 1.0)
    view = tab.arm_view
    view.teaching.value = True
    run = tab.results["antsmc"]
    q = run.q[samples(run, tab.scene.track.times[[tab.scene.track.frame(1.0)]])][0]
    np.testing.assert_allclose(view.angles, q, atol=np.deg2rad(0.05))  # the slider's 0.1 deg
    limits = np.rad2deg(view.limits)
    np.testing.assert_allclose(limits, [(-160, 160), (-110, 110), (-135, 135)], atol=1e-9)
    for slider, (lower, upper) in zip(view.sliders, limits, strict=True):
        assert (slider.min, slider.max) == (lower, upper)
    view.teaching.value = False
    assert not tab.playback.playing  # it was paused when teaching began


def test_side_by_side_draws_three_arms_each_following_its_controllers_run(tab, monkeypatch):
    scene, view = tab.scene, tab.arm_view
    view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
    assert scene.layout == SIDE_BY_SIDE and list(scene.side) == list(CONTROLLERS)
    assert not scene._roots["/arm"].visible and not scene._roots["/ghost"].visible
    assert all(side.root.visible for side in scene.side.values())
    bases = np.array([side.root.position for side in scene.side.values()])
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(bases) for b in bases[i + 1 :]]
    assert min(gaps) >= 1.8  # apart: the arm reaches ~0.9 m
    assert [side.label.text for side in scene.side.values()] == ["Proposed ANTSMC", "SMC", "NTSMC"]

    paused_at(tab, 0.5)
    poses = {}
    for name, side in scene.side.items():
        run = tab.results[name]
        row = samples(run, side.track.times[[side.track.frame(0.5)]])[0]
        expected = side.frames.orientations(np.append(run.q[row], np.zeros(3))[None, :])[0]
        np.testing.assert_allclose(actuated_wxyz(side.frames), expected, atol=1e-15)
        poses[name] = expected
    assert not np.allclose(poses["antsmc"], poses["smc"], atol=1e-6)  # three poses
    assert not np.allclose(poses["smc"], poses["ntsmc"], atol=1e-6)

    # Built once: switching back and forth adds no scene node; a frame sends poses only.
    nodes = set(tab.client.scene._handle_from_node_name)
    view.layout.value = LAYOUT_TITLES[ONE_ARM]
    view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
    assert set(tab.client.scene._handle_from_node_name) == nodes
    sent = []
    interface = tab.client.scene._websock_interface
    queue = interface.queue_message
    monkeypatch.setattr(
        interface,
        "queue_message",
        lambda message: (sent.append(type(message).__name__), queue(message)),
    )
    tab.playback_controls.render(3.0)
    assert set(sent) <= {"SetOrientationMessage", "GuiUpdateMessage"}, sent
    assert 1 <= sent.count("SetOrientationMessage") <= 3 * 3  # three joints per arm


def test_a_magnified_arm_is_drawn_at_the_reference_plus_k_times_the_error(tab):
    scene, view = tab.scene, tab.arm_view
    view.magnification.value = "x100"
    assert scene.magnification == 100.0
    assert scene._label.visible and scene._label.text == "error x100"
    track, run = scene.track, tab.results["antsmc"]
    rows = samples(run, track.times)
    q, q_des = run.q[rows], run.q_des[rows]
    expected = q_des + np.clip(100.0 * (q - q_des), -np.pi, np.pi)
    np.testing.assert_allclose(track.angles[:, :3], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(track.angles[:, 6:9], q_des, rtol=0, atol=0)  # the ghost
    assert np.any(np.abs(expected - q_des) == np.pi)  # e(0) = 0.5 rad: clipped at first
    paused_at(tab, 3.0)
    frame = track.frame(3.0)
    np.testing.assert_allclose(actuated_wxyz(scene.arm), track.arm[frame], atol=1e-15)

    # Side by side magnifies every arm by the same k, and says so.
    view.magnification.value = "x1000"
    view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
    for name, side in scene.side.items():
        run = tab.results[name]
        rows = samples(run, side.track.times)
        drawn = run.q_des[rows] + np.clip(1000.0 * (run.q[rows] - run.q_des[rows]), -np.pi, np.pi)
        np.testing.assert_allclose(side.track.angles[:, :3], drawn, rtol=0, atol=1e-12)
        assert side.label.text.endswith("error x1000")


class StandInRun(SimpleNamespace):
    """A run's time and angles alone; like a result, it can be referred to weakly (the
    tracks the tabs share go with their run, `app.views.per_run`)."""


def test_a_magnified_arm_sends_a_pose_once_its_drawn_joints_moved_visibly(server):
    t = np.linspace(0.0, 2.0, 2001)
    q_des = np.zeros((len(t), 3))
    q = q_des + 1e-4 * t[:, None]  # an error growing by 1e-4 rad/s: invisible at k = 1
    run = StandInRun(time=t, q=q, q_des=q_des)
    scene = ArmScene(FakeClient(server))
    try:
        scene.follow(run, runs={name: run for name in CONTROLLERS})
        assert scene.pose_at(0.0)  # the first pose is always sent
        assert not scene.pose_at(2.0)  # moved 2e-4 rad < VISIBLE_RAD
        scene.show(magnification=100.0)
        assert scene.pose_at(0.0)
        # 100 * 1e-4 rad/s: 0.004 rad after 0.4 s (the grid is 1/30 s).
        assert not scene.pose_at(0.3)
        assert scene.pose_at(0.5)
        assert np.max(np.abs(scene.track.angles[15, :3] - scene.track.angles[0, :3])) >= VISIBLE_RAD
        scene.show(layout=SIDE_BY_SIDE)
        assert scene.pose_at(0.0)
        assert not scene.pose_at(0.3)
        assert scene.pose_at(0.5)
    finally:
        server.scene.reset()


def test_magnified_angles_are_the_reference_plus_k_times_the_error_within_half_a_turn():
    q_des = np.array([[0.1, -0.2, 0.3]])
    q = q_des + np.array([[1e-4, -2e-3, 0.5]])
    drawn = magnified_angles(q, q_des, 1000.0)
    np.testing.assert_allclose(drawn, q_des + [[0.1, -2.0, np.pi]], rtol=1e-9)
    np.testing.assert_array_equal(magnified_angles(q, q_des, 1.0), q)
    with pytest.raises(ValueError, match="magnification must be at least 1"):
        magnified_angles(q, q_des, 0.5)


# --- In the browser -----------------------------------------------------------------------

TINTS = {"antsmc": (0.75, 0.25, 0.25), "smc": (0.25, 0.45, 0.7), "ntsmc": (0.3, 0.65, 0.3)}


@pytest.fixture(scope="module")
def page():
    with dashboard_page() as (tab, session, _):
        yield tab, session


def arm_hues(tab) -> dict[str, int]:
    """Pixels of each controller's tint in the middle of the page (the 3D view between
    the panels: the plots' red, blue and green lines are on the left)."""
    from io import BytesIO

    from PIL import Image

    shot = tab.screenshot(clip={"x": 640, "y": 0, "width": 560, "height": 1000})
    rgb = np.asarray(Image.open(BytesIO(shot)).convert("RGB")).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return {
        "antsmc": int(np.sum((r > g + 50) & (r > b + 50))),
        "smc": int(np.sum((b > r + 50) & (b > g + 15))),
        "ntsmc": int(np.sum((g > r + 40) & (g > b + 40))),
    }


def next_frames(tab, session) -> None:
    """Wait until the clock drew a frame of the tab after now, and the page two
    animation frames more (so a screenshot shows what was sent)."""
    asked = time.monotonic()
    wait_until(lambda: session.playback.rendered_at > asked, "a new frame")
    tab.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def shown_side_by_side(session) -> bool:
    with session.display_lock:  # the callback thread builds and shows the arms under it
        scene = session.scene
        return (
            scene.layout == SIDE_BY_SIDE
            and len(scene.side) == len(CONTROLLERS)
            and all(side.root.visible for side in scene.side.values())
        )


def choose(tab, box: str, option: str) -> None:
    click(tab, tab.get_by_role("combobox", name=box))
    click(tab, tab.get_by_role("option", name=option))


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_side_by_side_magnified_and_teach_in_the_browser(page):
    tab, session = page
    OUTPUT.mkdir(exist_ok=True)
    scene = session.scene
    wait_until(lambda: session.playback.playing, "autoplay")
    click(tab, tab.get_by_text("Compare arms", exact=True))
    choose(tab, "Arms", LAYOUT_TITLES[SIDE_BY_SIDE])
    wait_until(lambda: shown_side_by_side(session), "the side-by-side layout")
    nodes = session.client.scene._handle_from_node_name
    for name in CONTROLLERS:
        assert nodes[f"/side/{name}"].visible
        assert any(node.startswith(f"/side/{name}/visual/") for node in nodes)
    # Three arms drawn: each controller's tint shows in the 3D view.
    wait_until(lambda: min(arm_hues(tab).values()) > 300, "three tinted arms on the page")
    tab.screenshot(path=OUTPUT / "teach_side_by_side.png")

    choose(tab, "Error magnified", "x1000")
    # The labels are drawn in WebGL (no DOM): the server's say what they show. They are
    # written after the arms' tracks are recomputed for the new magnification.
    wait_until(
        lambda: scene.side["ntsmc"].label.text == "NTSMC, error x1000", "the magnified labels"
    )
    assert scene.magnification == 1000.0
    next_frames(tab, session)
    tab.screenshot(path=OUTPUT / "teach_side_by_side_x1000.png")
    choose(tab, "Arms", LAYOUT_TITLES[ONE_ARM])
    # (The one arm's trace is red and its ghost blue: the green arm tells.)
    wait_until(lambda: arm_hues(tab)["ntsmc"] < 300, "the side-by-side arms hidden")
    assert scene._label.visible and scene._label.text == "error x1000"
    tab.screenshot(path=OUTPUT / "teach_one_arm_x1000.png")

    click(tab, tab.get_by_text("Teach", exact=True))
    click(tab, tab.get_by_text("Teach: pose by hand"))
    wait_until(lambda: scene.teaching and not session.playback.playing, "teach mode")
    uuid = session.arm_view.sliders[1]._impl.uuid  # the number field beside q2's slider
    tab.locator(f'[id="{uuid}"]').locator("xpath=..").locator("input[type=text]").fill("-60")
    tab.keyboard.press("Enter")  # a typed value applies on Enter
    tab.wait_for_function(
        "document.querySelector('#teach-readout')?.textContent.includes('-1.047')", timeout=WAIT_MS
    )
    assert session.arm_view.angles[1] == pytest.approx(np.deg2rad(-60.0))
    tab.screenshot(path=OUTPUT / "teach_mode.png")
    click(tab, tab.get_by_text("Teach: pose by hand"))
    wait_until(lambda: not scene.teaching and session.playback.playing, "the playback back")
