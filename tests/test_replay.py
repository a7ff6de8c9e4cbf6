"""The replay page (`python -m sims replay`): one HTML file that opens from disk in a
browser with the arm's animation, the plots, the metrics and the config.

One replay of the paper's 20 s Case 1 run is written through the CLI; the checks read
its recording (meshes once, then only joint orientations, about 30 poses per second)
and open it in headless Chromium from file://, with no server running.
"""

from __future__ import annotations

import base64
import json
import re

import msgspec
import pytest
import zstandard
from chromium import chromium_browser

from sims import SimulationConfig
from sims.cli import main
from sims.presets import preset

MAX_BYTES = 5_000_000


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    config = preset("paper_case_1")
    path = tmp_path_factory.mktemp("replay") / "run.html"
    config_path = path.with_name("config.json")
    config_path.write_text(config.to_json())
    assert main(["replay", "--config", str(config_path), "--out", str(path)]) == 0
    return config, path


def recording(page: str) -> dict:
    """The viser recording embedded in the page, decoded (binary buffers left out)."""
    data = base64.b64decode(re.search(r'__VISER_EMBED_DATA__="([^"]+)"', page).group(1))
    inner = zstandard.ZstdDecompressor().decompress(
        data[8:], max_output_size=int.from_bytes(data[:8], "little"))
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + length])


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
        box = canvas.bounding_box()
        assert box["width"] > 300 and box["height"] > 300
        assert page.locator("#replay-panel .plot svg").count() == 3
        assert page.locator("#metrics tr").count() > 10
        shown = json.loads(page.locator("#config").inner_text())
        link = page.locator("#config-download").get_attribute("href")
    assert all(url.startswith(("file:", "data:", "blob:")) for url in requests)
    # What the dashboard's "Load config" reads back is the run's config.
    assert SimulationConfig.from_json(json.dumps(shown)) == config
    downloaded = base64.b64decode(link.split(",", 1)[1])
    assert SimulationConfig().with_json_overrides(downloaded)[0] == config


def test_downloads_carry_units_the_metrics_and_the_shown_overlays():
    import io

    import numpy as np

    from app import export
    from app.history import RunHistory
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
    assert {"antsmc.q1 (rad)", "smc.torque3 (N m)", "run2.antsmc.q1 (rad)",
            "run2.antsmc.adaptive_gain2 (rad/s^2)"} <= set(header)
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
