"""Every controller of the table chosen at once (issue 17 item 3), on a fake tab: each
chart draws a line per controller in its colour (overlays of a run of five too), the
Monte Carlo bands and the metrics table have all five, the downloads hold a column per
controller, and the arms stand in a grid facing the camera, each the same size.
The Chromium checks of the same are in tests/test_side_by_side_browser.py."""

from __future__ import annotations

import csv
import io
import time

import numpy as np
import pytest
from fakes import IDLE_TIMEOUT, fake_tab

from app.views.plots import EVERY_CONTROLLER
from app.views.scene import SIDE_BY_SIDE, side_camera, side_grid, side_offset
from app.views.teach import LAYOUT_TITLES
from sims import CONTROLLER_NAMES
from sims.controllers import ALL_CONTROLLERS, COLOURS

SHORT = {"duration": 1.0, "window_start": 0.2}
FIVE = ALL_CONTROLLERS


@pytest.fixture
def tab(server):
    with fake_tab(server, threads=5, autoplay=False) as session:
        session.history.history.transient_s = 0.0  # every run is kept, however fast
        assert session.apply_config(session.config.with_values(SHORT))
        session.set_controllers(FIVE)
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        assert tuple(session.results) == FIVE
        yield session


def lines_by_controller(series: tuple[dict, ...], prefix: str = "") -> dict[str, str]:
    """Controller -> stroke of the series labelled "<prefix>NAME" (the current runs: no
    prefix; an overlay's: "<label> · ")."""
    found = {}
    for line in series:
        label = line.get("label", "")
        if label.startswith(prefix) and label.removeprefix(prefix).lower() in EVERY_CONTROLLER:
            found[label.removeprefix(prefix).lower()] = line["stroke"]
    return found


def test_every_chart_draws_each_of_five_in_its_colour_the_proposed_on_top(tab):
    for quantity in ("Angle", "Error", "Torque", "Sliding s"):
        tab.view_controls.set_view(quantity=quantity)
        for handle in tab.charts.handles:
            assert lines_by_controller(handle.series) == {n: COLOURS[n] for n in FIVE}, quantity
            assert len(handle.data) == len(handle.series)
            assert handle.series[-1]["label"] == "ANTSMC"  # drawn last, on top


def test_an_overlay_of_a_run_of_five_draws_five_dashed_lines(tab):
    first = tab.history.history.latest
    assert tuple(first.results) == FIVE
    assert tab.apply_config(tab.config.with_values({"antsmc.g0": 25.0}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    tab.history.run.value = first.name
    tab.history.shown.value = True
    (overlay,) = tab.history.history.overlays(tab.results)
    for handle in tab.charts.handles:
        dashed = lines_by_controller(handle.series, f"{overlay.label} · ")
        assert dashed == {n: COLOURS[n] for n in FIVE}
    table = tab.history._table.content
    assert all(f">{name.upper()}</span>" in table for name in FIVE)


def test_the_metrics_table_and_the_downloads_have_all_five(tab):
    head = tab.view_controls.metrics.content.split("</tr>", 1)[0]
    for name in FIVE:
        assert CONTROLLER_NAMES[name] in head
    tab.files.download("csv")
    tab.files.download("metrics")
    tab.files.download("npz")
    tab.files.download("json")
    downloads = tab.client.downloads
    assert all("_antsmc-smc-ntsmc-sta-ctpd_" in name for name in downloads)
    text = next(c.decode() for n, c in downloads.items() if "_runs_" in n and n.endswith("csv"))
    header = next(csv.reader(io.StringIO(text.split("\n", 1)[1])))
    for name in FIVE:
        assert f"{name}.q1 (rad)" in header and f"{name}.torque3 (N m)" in header
    assert "sta.integral_term1 (rad/s^2)" in header  # the super-twisting's own state
    metrics = next(c.decode() for n, c in downloads.items() if "_metrics_" in n)
    assert metrics.splitlines()[0] == "metric,joint,unit," + ",".join(FIVE)
    npz = next(c for n, c in downloads.items() if n.endswith(".npz"))
    with np.load(io.BytesIO(npz)) as arrays:
        assert {f"{name}/q" for name in FIVE} <= set(arrays.files)


def test_the_monte_carlo_bands_are_of_all_five(tab):
    tab.view_controls.set_view(quantity="Error", log_error=True)
    tab.robustness.plants.value = 2
    tab.robustness.enabled.value = True
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    band_set = tab.charts.bands_of(tab.results)
    assert band_set is not None and band_set.plants == dict.fromkeys(FIVE, 2)
    handle = tab.charts.handles[0]
    assert [fill["fill"] for fill in handle.bands] == [
        COLOURS[n] + "2e" for n in ("smc", "ntsmc", "sta", "ctpd", "antsmc")
    ]


def test_five_arms_stand_in_a_grid_facing_the_camera(tab):
    assert "Three" not in LAYOUT_TITLES[SIDE_BY_SIDE]  # the set may have one to five
    tab.arm_view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
    scene = tab.scene
    assert scene.side_names == FIVE
    assert side_grid(len(FIVE)) == (2, 3)
    bases = []
    for index, name in enumerate(FIVE):
        side = scene.side[name]
        assert side.root.visible and side.track is not None
        assert tuple(side.root.position) == side_offset(index, len(FIVE))
        assert side.label.text.startswith(CONTROLLER_NAMES[name])
        bases.append(side.root.position)
    bases = np.array(bases)
    assert len({tuple(b) for b in bases}) == len(FIVE)  # none in front of another
    assert np.all(bases[:, 1] == 0.0)  # all at the same depth...
    assert bases[:, 0].min() < 0 < bases[:, 0].max()  # ...side by side, across the view
    position, look_at = side_camera(len(FIVE), tab.client.camera.fov)
    assert np.allclose(tab.client.camera.position, position)
    assert np.allclose(tab.client.camera.look_at, look_at)
    assert position[1] < 0 and look_at[1] == 0.0  # in front of the grid, facing it
    distances = np.linalg.norm(bases + (0, 0, 0.7) - position, axis=1)
    assert distances.min() >= 0.85 * distances.max()  # so each is drawn about the same size


@pytest.mark.parametrize(
    "count, grid", [(1, (1, 1)), (2, (1, 2)), (3, (1, 3)), (4, (2, 2)), (5, (2, 3))]
)
def test_the_grid_has_one_column_of_up_to_three_and_two_of_more(count, grid):
    assert side_grid(count) == grid
    columns, rows = grid
    cells = {side_offset(i, count) for i in range(count)}
    assert len(cells) == count
    assert min(z for _, _, z in cells) == 0.0  # the bottom row on the ground
