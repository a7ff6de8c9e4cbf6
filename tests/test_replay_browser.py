"""The replay page (`python -m app.replay`) as a user opens it from disk in Chromium:
the arm framed in the part of the canvas the "plots and metrics" panel leaves free, at a
projector's 1280x720 and at 1600x1000 (issue 22, point 1), and every plot drawing every
controller of the replay in its colour, a user law's too (point 2).

One replay of `antsmc,sta,ismc` (the example law `examples/ismc.py`) on the default
config, written in this process with the law loaded only while it is written.
"""

from __future__ import annotations

import numpy as np
import pytest
from chromium import OUTPUT, chromium_browser
from matplotlib.colors import to_hex
from test_replay import recording

from app.replay import cli
from sims import SimulationConfig
from sims.controllers import COLOURS
from sims.robots.puma560.parameters import DH, dh_transform
from sims.simulation import simulate
from tests.user_laws import EXAMPLES, laws_loaded_here

NAMES = ("antsmc", "sta", "ismc")
VISER_FOV = np.radians(75.0)  # viser's initial camera's vertical field of view by default
# Where a canvas shows a replay: every drawn point this far inside it (px), clear of
# the arm's meshes, which reach a few centimetres around the points projected.
MARGIN_PX = 8


@pytest.fixture(scope="module")
def law_replay(tmp_path_factory):
    """The replay's path and the colours of its controllers (the law's is gone from the
    tables after the block)."""
    path = tmp_path_factory.mktemp("replay") / "law.html"
    with laws_loaded_here():
        assert (
            cli(
                [
                    "--law",
                    str(EXAMPLES / "ismc.py"),
                    "--controllers",
                    ",".join(NAMES),
                    "--out",
                    str(path),
                ]
            )
            == 0
        )
        colours = {name: COLOURS[name] for name in NAMES}
    return path, colours


def joint_origins(q: np.ndarray) -> np.ndarray:
    """The base and the origins of DH frames 1-6 (shoulder, elbow, wrist, flange) for a
    trajectory of joint angles (N, 3), the wrist held at zero: (7 N, 3) points, m."""
    pose = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    origins = [np.zeros((len(q), 3))]
    for i in range(6):
        pose = pose @ dh_transform(q[:, i] if i < 3 else np.zeros(len(q)), *DH[i])
        origins.append(pose[:, :3, 3])
    return np.vstack(origins)


def camera_pose(record: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """The initial camera the recording gives the client: position, look-at point and
    vertical field of view (rad)."""
    found = {}
    for _, message in record["messages"]:
        if message["type"] == "SetCameraPositionMessage":
            found["position"] = np.asarray(message["position"])
        elif message["type"] == "SetCameraLookAtMessage":
            found["look_at"] = np.asarray(message["look_at"])
        elif message["type"] == "SetCameraFovMessage":
            found["fov"] = float(message["fov"])
    return found["position"], found["look_at"], found.get("fov", VISER_FOV)


def project(points: np.ndarray, camera: tuple, width: float, height: float) -> np.ndarray:
    """Pixel positions (N, 2) in a canvas of these CSS px of world points (N, 3), as
    three.js's perspective camera draws them, z up (viser's default)."""
    position, look_at, fov = camera
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    offset = points - position
    depth = offset @ forward
    assert np.all(depth > 0), "behind the camera"
    half_height = np.tan(fov / 2)
    half_width = half_height * width / height
    x = width / 2 * (1 + (offset @ right) / depth / half_width)
    y = height / 2 * (1 - (offset @ up) / depth / half_height)
    return np.column_stack([x, y])


@pytest.mark.browser
@pytest.mark.parametrize("width, height", [(1280, 720), (1600, 1000)])
def test_the_whole_arm_shows_beside_the_panel_as_the_replay_opens(law_replay, width, height):
    path, _ = law_replay
    record = recording(path.read_text(encoding="utf-8"))
    camera = camera_pose(record)
    run = simulate(SimulationConfig())  # the default config's proposed law, as the arm
    # Every pose of the playback, the arm's and the ghost's, every 10th sample.
    points = joint_origins(np.vstack([run.q[::10], run.q_des[::10]]))
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": width, "height": height})
        page.goto(path.as_uri())
        page.wait_for_selector("canvas", state="visible", timeout=30_000)
        page.wait_for_timeout(3000)  # the meshes drawn, for the screenshot
        OUTPUT.mkdir(exist_ok=True)
        page.screenshot(path=OUTPUT / f"replay_arm_{width}x{height}.png")
        # The player's Space pauses it: what follows reads the layout, not the playing
        # arm, which would keep software WebGL rendering (tests/chromium.py).
        page.keyboard.press("Space")
        left, top, canvas_width, canvas_height = page.evaluate(
            """() => { const r = document.querySelector('canvas').getBoundingClientRect();
                       return [r.left, r.top, r.width, r.height]; }"""
        )
        drawn = project(points, camera, canvas_width, canvas_height) + (left, top)
        assert drawn[:, 0].min() >= left + MARGIN_PX, drawn[:, 0].min()
        assert drawn[:, 0].max() <= left + canvas_width - MARGIN_PX, (drawn[:, 0].max(), left)
        assert drawn[:, 1].min() >= top + MARGIN_PX, drawn[:, 1].min()
        assert drawn[:, 1].max() <= top + canvas_height - MARGIN_PX, drawn[:, 1].max()
        # Nothing of the page lies over the arm: at every drawn point the topmost element
        # is the canvas (viser's notice of software WebGL, top left, aside).
        covered = page.evaluate(
            """points => points.filter(([x, y]) => {
                   const e = document.elementFromPoint(x, y);
                   return !(e instanceof HTMLCanvasElement) && !e.closest('[role=alert]');
               }).length""",
            drawn.tolist(),
        )
        assert covered == 0, f"{covered} of {len(drawn)} points of the arm are covered"
        panel = page.locator("#replay-panel").bounding_box()
        assert panel["x"] >= left + canvas_width - 1  # the panel beside the canvas, whole
        assert page.locator("#metrics").is_visible()
        page.click("#replay-toggle")  # folded, the canvas takes the whole width
        page.wait_for_function(
            "() => document.querySelector('canvas')"
            ".getBoundingClientRect().width > 0.95 * innerWidth"
        )
        assert page.locator("#metrics").is_hidden()


@pytest.mark.browser
def test_every_plot_of_the_replay_draws_every_controller_in_its_colour(law_replay):
    path, colours = law_replay
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": 1600, "height": 1000})
        page.goto(path.as_uri())
        page.wait_for_selector("canvas", state="visible", timeout=30_000)
        page.keyboard.press("Space")  # the player paused: these are the panel's plots
        page.wait_for_selector("#replay-panel .plot svg", timeout=30_000)
        # The stroke colours of each plot's vector lines: the legend's handles, and the
        # lines of the plots not drawn as a raster (angles).
        strokes = page.evaluate(
            """() => [...document.querySelectorAll('#replay-panel .plot svg')].map(svg =>
                   [...new Set([...svg.querySelectorAll('path')].map(
                       p => getComputedStyle(p).stroke))])"""
        )
        page.locator("#replay-panel .plot").last.screenshot(path=OUTPUT / "replay_law_plot.png")
    assert len(strokes) == 3
    for plot, found in enumerate(strokes):
        hexes = {
            to_hex(tuple(int(c) / 255 for c in s[4:-1].split(",")))
            for s in found
            if s.startswith("rgb(")
        }
        missing = {name for name, colour in colours.items() if to_hex(colour) not in hexes}
        assert not missing, f"plot {plot + 1} draws no {', '.join(sorted(missing))}"
