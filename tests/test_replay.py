"""The replay page (`python -m app.replay`): one HTML file that opens from disk in a
browser with the arm's animation, the plots, the metrics and the config.

One replay of the paper's 20 s Case 1 run is written through the CLI; the checks read
its recording (meshes once, then only joint orientations, about 30 poses per second),
pose the arm from it as viser's client would, and open it in headless Chromium from
file://, with no server running.
"""

from __future__ import annotations

import base64
import json
import re

import msgspec
import numpy as np
import pytest
import viser.transforms
import zstandard
from chromium import OUTPUT, chromium_browser

from app.replay import cli
from app.sharing.replay_page import replay_figures
from sims import SimulationConfig, simulate_all
from sims.config import CONTROLLER_NAMES, CONTROLLERS
from sims.controllers import ALL_CONTROLLERS, COLOURS
from sims.paper import figures
from sims.presets import preset
from sims.robots.puma560.parameters import tool_positions
from sims.simulation import simulate

MAX_BYTES = 5_000_000


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    config = preset("paper_case_1")
    path = tmp_path_factory.mktemp("replay") / "run.html"
    config_path = path.with_name("config.json")
    config_path.write_text(config.to_json())
    assert cli(["--config", str(config_path), "--out", str(path)]) == 0
    return config, path


def recording(page: str) -> dict:
    """The viser recording embedded in the page, decoded (binary buffers left out)."""
    data = base64.b64decode(re.search(r'__VISER_EMBED_DATA__="([^"]+)"', page).group(1))
    inner = zstandard.ZstdDecompressor().decompress(
        data[8:], max_output_size=int.from_bytes(data[:8], "little")
    )
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + length])


def drawn_tool(record: dict, root: str, t: float) -> np.ndarray:
    """The flange of the arm under `root` as viser's client draws it at playback time t.

    The client applies every message stamped at or before t in order; a node's pose is
    its last position and orientation (zero and identity until set), relative to its
    parent in the name tree. The flange is the origin of the URDF's last link frame,
    link6, composed from the arm's root down (the world root's y-up turn left out:
    `tool_positions` is in the robot's base frame).
    """
    positions: dict[str, list[float]] = {}
    orientations: dict[str, list[float]] = {}
    for stamp, message in record["messages"]:
        if stamp > t:
            break
        if message["type"] == "SetPositionMessage":
            positions[message["name"]] = message["position"]
        elif message["type"] == "SetOrientationMessage":
            orientations[message["name"]] = message["wxyz"]
    names = {m["name"] for _, m in record["messages"] if m["type"] == "FrameMessage"}
    (tool,) = [n for n in names if n.startswith(root + "/") and n.endswith("/link6")]
    parts = tool.split("/")
    pose = np.eye(4)
    for depth in range(2, len(parts) + 1):  # "/arm", "/arm/visual", ..., the flange
        node = "/".join(parts[:depth])
        step = np.eye(4)
        step[:3, :3] = viser.transforms.SO3(
            np.asarray(orientations.get(node, (1.0, 0.0, 0.0, 0.0)))
        ).as_matrix()
        step[:3, 3] = positions.get(node, (0.0, 0.0, 0.0))
        pose = pose @ step
    return pose[:3, 3]


def test_the_replay_draws_the_arm_at_the_simulated_and_the_ghost_at_the_reference_pose(replay):
    config, path = replay
    record = recording(path.read_text(encoding="utf-8"))
    run = simulate(config.with_values({"controller": "antsmc"}))
    frames = sorted({t for t, _ in record["messages"]})
    for root, angles in (("/arm", run.q), ("/ghost", run.q_des)):
        expected = tool_positions(angles)
        # A frame shows the sample at or just after its time; the recording's clock sums
        # the frame intervals, so round-off can move it one sample on: the flange moves
        # at most this far between samples (about a millimetre; a dropped link offset
        # is tens of centimetres).
        tolerance = np.max(np.linalg.norm(np.diff(expected, axis=0), axis=1)) + 1e-9
        for fraction in (0.0, 0.1, 0.37, 0.5, 0.8, 1.0):
            t = frames[round(fraction * (len(frames) - 1))]
            sample = min(int(np.searchsorted(run.time, t)), len(run.time) - 1)
            np.testing.assert_allclose(
                drawn_tool(record, root, t),
                expected[sample],
                rtol=0,
                atol=tolerance,
                err_msg=f"{root} at {t} s",
            )


def test_the_paper_run_replay_is_under_5_mb_and_sends_meshes_once(replay):
    config, path = replay
    page = path.read_text(encoding="utf-8")
    assert len(page.encode()) < MAX_BYTES
    record = recording(page)
    assert record["durationSeconds"] == pytest.approx(config.duration)
    times = [t for t, _ in record["messages"]]
    kinds = [m["type"] for _, m in record["messages"]]
    meshes = [k for k in kinds if "Mesh" in k]
    assert meshes and all(t == 0.0 for t, m in record["messages"] if "Mesh" in m["type"])
    later = {m["type"] for t, m in record["messages"] if t > 0.0}
    assert later == {"SetOrientationMessage"}
    frames = sorted(set(times))
    assert len(frames) == pytest.approx(30 * config.duration, rel=0.05)


def test_the_replay_opens_from_disk_with_the_arm_the_plots_and_the_config(replay):
    config, path = replay
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": 1100, "height": 700})
        requests = []
        page.on("request", lambda request: requests.append(request.url))
        page.goto(path.as_uri())
        canvas = page.wait_for_selector("canvas", state="visible", timeout=30_000)
        title = page.title()
        box = canvas.bounding_box()
        OUTPUT.mkdir(exist_ok=True)
        page.wait_for_timeout(3000)  # for the screenshot only: the meshes drawn, some play
        page.screenshot(path=OUTPUT / "replay_01_arm.png")
        page.keyboard.press("Space")  # the player paused: the rest reads the page (chromium.py)
        assert box["width"] > 300 and box["height"] > 300
        assert page.locator("#replay-panel .plot svg").count() == 3
        assert page.locator("#metrics tr").count() > 10
        shown = json.loads(page.locator("#config").inner_text())
        link = page.locator("#config-download").get_attribute("href")
        page.click("#replay-toggle")  # the panel folds away and shows the whole arm
        assert page.locator("#metrics").is_hidden()
        page.screenshot(path=OUTPUT / "replay_02_panel_closed.png")
    assert all(url.startswith(("file:", "data:", "blob:")) for url in requests)
    # The tab says which comparison it is, not "Viser".
    assert figures.CASE_TITLES[config.case] in title
    assert title.endswith(": " + ", ".join(CONTROLLER_NAMES[name] for name in CONTROLLERS))
    # What the dashboard's "Load config" reads back is the run's config.
    assert SimulationConfig.from_json(json.dumps(shown)) == config
    downloaded = base64.b64decode(link.split(",", 1)[1])
    assert SimulationConfig().with_json_overrides(downloaded)[0] == config


def test_every_panel_of_the_replays_figures_draws_every_controller_in_its_colour():
    config = preset("paper_case_2").with_values({"duration": 3.0, "window_start": 1.0})
    results = simulate_all(config, ALL_CONTROLLERS)
    figures_drawn = replay_figures(results)
    assert len(figures_drawn) == 3
    for figure in figures_drawn:
        for ax in figure.axes:
            drawn = {line.get_label(): line for line in ax.get_lines()}
            for name, result in results.items():
                line = drawn.get(CONTROLLER_NAMES[name])
                where = (figure.texts[0].get_text(), ax.get_title(loc="left"), name)
                assert line is not None, where
                assert line.get_color() == COLOURS[name]
                assert len(line.get_xdata()) == len(result.time)


def test_downloads_carry_units_the_metrics_and_the_shown_overlays():
    import io

    import numpy as np

    from app.panels.history import RunHistory
    from app.sharing import export
    from sims import simulate_all

    short = preset("paper_case_1").with_values({"duration": 6.0})
    results = simulate_all(short)
    kept_config = short.with_values({"antsmc.g0": 25.0})
    kept = simulate_all(kept_config)
    history = RunHistory()
    history.add(short, results, now=0.0)
    second, _ = history.add(kept_config, kept, now=10.0)
    history.add(short, results, now=20.0)  # the current run
    history.set_shown(second.number, True)
    overlays = history.overlays(results)
    assert [o.key for o in overlays] == ["run2"]
    lines = export.results_csv(results, overlays).decode().splitlines()
    assert lines[0].startswith("# config: ")
    assert lines[1].startswith("# run2 config (Run 2: g₀ 25): ")
    assert SimulationConfig.from_json(lines[1].split("): ", 1)[1]) == kept["antsmc"].config
    header = lines[2].split(",")
    assert header[0] == "time (s)"
    assert {
        "antsmc.q1 (rad)",
        "smc.torque3 (N m)",
        "run2.antsmc.q1 (rad)",
        "run2.antsmc.adaptive_gain2 (rad/s^2)",
    } <= set(header)
    assert len(lines) - 3 == len(results["antsmc"].time)
    table = np.loadtxt(io.StringIO("\n".join(lines[3:])), delimiter=",")
    column = header.index("run2.antsmc.q1 (rad)")
    # Written with 9 significant digits.
    np.testing.assert_allclose(table[:, column], kept["antsmc"].q[:, 0], rtol=1e-8)
    metrics = export.metrics_csv(results, overlays).decode().splitlines()
    assert metrics[0] == "metric,joint,unit,antsmc,smc,ntsmc,run2.antsmc,run2.smc,run2.ntsmc"
    assert any(line.startswith("max_abs_error,1,rad,") for line in metrics)
    archive = np.load(io.BytesIO(export.results_npz(results, overlays)))
    assert SimulationConfig.from_json(str(archive["run2/config"])) == kept["antsmc"].config
    assert str(archive["run2/name"]) == "Run 2: g₀ 25"
    np.testing.assert_array_equal(archive["run2.smc/torque"], kept["smc"].torque)
    name = export.file_name("sat", ("antsmc", "smc"), "runs", "csv")
    assert re.fullmatch(r"vo_kang_case2-sat_antsmc-smc_runs_\d{8}T\d{6}Z\.csv", name)
