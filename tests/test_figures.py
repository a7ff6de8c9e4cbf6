"""`python -m sims figures`: every file written, images of the right size, and a claims
table computed from the runs rather than written by hand; the Monte Carlo's box plots,
table and ranking verdicts (counted plant by plant); heat maps of a saved grid."""

from __future__ import annotations

import argparse
import dataclasses
import io
import re
import struct
from pathlib import Path

import distributed
import numpy as np
import pandas as pd
import pytest
from fakes import local_cluster
from matplotlib.image import imread

from sims import preset
from sims.cli import figures as figures_cli
from sims.controllers import ALL_CONTROLLERS, CONTROLLERS
from sims.metrics import Metrics

# Long enough for the 5 s metric window to start (the config requires window_start <
from sims.paper import claims, document, figures, report, robustness, runs
from sims.result import DIVERGED
from sims.study import engine, sweep, sweep_table

# duration) and for every controller to settle; short enough to keep the suite quick.
SHORT_HORIZON = 6.0
PNG_SIZE = tuple(round(inches * figures.DPI) for inches in figures.FIGURE_SIZE)  # (w, h)
BOX_PNG_SIZE = tuple(round(inches * figures.DPI) for inches in figures.ROBUSTNESS_SIZE)
PLANTS = 4  # the Monte Carlo of the tests: 24 runs, a few seconds on two workers
ROBUSTNESS_STEMS = [figures.robustness_stem(m) for m in figures.ROBUSTNESS_METRICS]
HEAT_MAP_STEMS = [figures.heat_map_stem(m) for m in figures.ROBUSTNESS_METRICS]


def _run_command(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    figures_cli.add_arguments(parser)
    return figures_cli.main(parser.parse_args(list(argv)))


def _png_size(path: Path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    return struct.unpack(">II", header[16:24])


def _colours(path: Path) -> np.ndarray:
    pixels = np.round(imread(path)[..., :3] * 255).astype(np.int64)
    return pixels[..., 0] << 16 | pixels[..., 1] << 8 | pixels[..., 2]


def _assert_not_blank(path: Path) -> None:
    colours = _colours(path)
    # A blank canvas is one colour; axes, lines and antialiased text give hundreds.
    assert len(np.unique(colours)) > 100, f"{path.name} looks blank"


@pytest.fixture(scope="module")
def cluster():
    with local_cluster() as made:
        yield made
        engine.close_clients()  # the client the command made for the --scheduler address


@pytest.fixture(scope="module")
def out(tmp_path_factory, cluster) -> Path:
    directory = tmp_path_factory.mktemp("figures")
    assert (
        _run_command(
            "--out",
            str(directory),
            "--duration",
            str(SHORT_HORIZON),
            "--monte-carlo",
            str(PLANTS),
            "--scheduler",
            cluster.scheduler_address,
        )
        == 0
    )
    return directory


@pytest.fixture(scope="module")
def nominal_out(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("nominal")
    assert (
        _run_command(
            "--out",
            str(directory),
            "--duration",
            str(SHORT_HORIZON),
            "--monte-carlo",
            "0",
            "--formats",
            "png",
        )
        == 0
    )
    return directory


@pytest.fixture(scope="module")
def monte_carlo(out) -> pd.DataFrame:
    return sweep_table.read_table(out / figures_cli.MONTE_CARLO_TABLE)


@pytest.fixture(scope="module")
def short_results() -> claims.Results:
    return runs.run_cases(runs.case_configs(duration=SHORT_HORIZON))


def test_command_writes_every_figure_in_both_formats_and_both_reports(out):
    stems = [spec.stem for spec in figures.FIGURES] + ROBUSTNESS_STEMS
    expected = {f"{stem}.{ext}" for stem in stems for ext in ("png", "svg")}
    expected |= {"report.md", "report.html", figures_cli.MONTE_CARLO_TABLE}
    assert {path.name for path in out.iterdir()} == expected
    for name in expected:
        assert (out / name).stat().st_size > 1000, f"{name} is (nearly) empty"


def test_without_the_monte_carlo_there_is_no_robustness_section(nominal_out):
    expected = {f"{spec.stem}.png" for spec in figures.FIGURES} | {"report.md", "report.html"}
    assert {path.name for path in nominal_out.iterdir()} == expected
    markdown = (nominal_out / "report.md").read_text(encoding="utf-8")
    assert "Robustness" not in markdown and "`mc-" not in markdown
    assert len(re.findall(r"\*\*(?:reproduced|not reproduced)\*\*", markdown)) == len(claims.CLAIMS)


def test_figure_files_cover_the_papers_figures_3_to_12():
    numbers = {spec.number for spec in figures.FIGURES}
    assert numbers == set(range(3, 13))
    stems = {spec.stem for spec in figures.FIGURES}
    assert {
        "fig03_positions_sign",
        "fig04_errors_sign_log",
        "fig08_torques_sat",
        "fig12_adaptive_sat",
    } <= stems


def test_robustness_metrics_are_those_of_the_sweep_summary():
    assert figures.ROBUSTNESS_METRICS == sweep_table.SUMMARY_METRICS
    assert runs.DEFAULT_PLANTS == robustness.DEFAULT_PLANTS == 200


def test_pngs_have_the_figure_size_and_are_not_blank(out):
    sizes = {spec.stem: PNG_SIZE for spec in figures.FIGURES}
    sizes |= dict.fromkeys(ROBUSTNESS_STEMS, BOX_PNG_SIZE)
    for stem, size in sizes.items():
        path = out / f"{stem}.png"
        assert _png_size(path) == size, path.name
        _assert_not_blank(path)
        # Data, not just furniture: the controllers' colours are there.
        assert (_colours(path) == 0xD62728).any(), f"{path.name} has no tab:red (proposed) data"


def test_reports_show_every_png_and_state_the_settings(out):
    markdown = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    for stem in [spec.stem for spec in figures.FIGURES] + ROBUSTNESS_STEMS:
        assert f"]({stem}.png)" in markdown
        assert f'src="{stem}.png"' in page
    for text in (
        "dt = 0.001 s",
        f"Horizon: {SHORT_HORIZON:g} s",
        "β = 2γ/(1+γ) = 0.3333",
        "`paper_case_1`",
        "`paper_case_2`",
        "`antsmc.g0`",
        "`record_every`",
        "--duration 6",
        f"--monte-carlo {PLANTS}",
        f"same {PLANTS} plants",
        "link masses ±20 %, inertias ±20 %, payload 0-5 kg",
    ):
        assert text in markdown, text


def test_report_cites_the_projects_own_equations_page(nominal_out):
    # A clone has docs/equations.md, not the paper folder's ERRATA.md.
    markdown = (nominal_out / "report.md").read_text(encoding="utf-8")
    assert "## Choices that affect the result (docs/equations.md)" in markdown
    assert "ERRATA" not in markdown
    assert (Path(__file__).parents[1] / "docs" / "equations.md").is_file()


def test_markdown_and_html_carry_the_same_claims_and_verdicts(out):
    markdown = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    ids = [claim.id for claim in claims.CLAIMS] + [r.id for r in robustness.RANKING_CLAIMS]
    for claim_id in ids:
        assert f"`{claim_id}`" in markdown
        assert f"<code>{claim_id}</code>" in page
    md_verdicts = re.findall(r"\*\*(reproduced|not reproduced)\*\*", markdown)
    html_verdicts = re.findall(r'<strong class="(?:yes|no)">(reproduced|not reproduced)<', page)
    assert md_verdicts == html_verdicts
    assert len(md_verdicts) == len(claims.CLAIMS) + len(robustness.RANKING_CLAIMS)


def test_monte_carlo_meets_every_controller_and_case_on_the_same_spread_plants(monte_carlo):
    assert len(monte_carlo) == PLANTS * len(ALL_CONTROLLERS) * 2  # the rivals on the same plants
    base = runs.case_configs(duration=SHORT_HORIZON,
                             values=robustness.PLANT_SPREAD)["sign"]  # fmt: skip
    plants = sweep.monte_carlo_plants(base, PLANTS)
    for _, row in monte_carlo.iterrows():
        config = sweep.config_of(row)
        expected = plants[row["plant"]].with_values({"controller": row["controller"],
                                                     "case": row["case"]})  # fmt: skip
        assert config == expected
        assert (config.mismatch.mass_error, config.mismatch.inertia_error) == (0.2, 0.2)
        assert 0.0 <= config.mismatch.payload <= 5.0
    seeds = monte_carlo.groupby("plant")["mismatch.seed"].nunique()
    assert (seeds == 1).all() and monte_carlo["mismatch.seed"].nunique() == PLANTS


def _holds_smallest_error(table: pd.DataFrame, case: str) -> np.ndarray:
    """Per plant, whether the proposed law's max |e| is below both others' on every joint."""
    columns = [f"max_abs_error_{j}" for j in (1, 2, 3)]
    runs = table[table["case"] == case].set_index(["controller", "plant"]).sort_index()
    proposed = runs.loc["antsmc", columns].to_numpy()
    others = np.minimum(runs.loc["smc", columns].to_numpy(), runs.loc["ntsmc", columns].to_numpy())
    return (proposed < others).all(axis=1)


def test_ranking_verdicts_count_the_plants_on_which_the_claim_holds(monte_carlo):
    outcomes = {o.ranking.id: o for o in robustness.evaluate_ranking(monte_carlo)}
    outcome = outcomes["mc-c1-proposed-error-smallest"]
    holding = _holds_smallest_error(monte_carlo, "sign")
    assert (outcome.plants, outcome.holding) == (PLANTS, int(holding.sum()))
    assert outcome.reproduced == bool(holding.all())
    assert f"holds on {outcome.holding} of {PLANTS} plants" in outcome.measured

    # The proposed law losing on one joint of one plant takes that plant away.
    plant = int(np.flatnonzero(holding)[0])
    worse = monte_carlo.copy()
    at = (worse["case"] == "sign") & (worse["controller"] == "antsmc") & (worse["plant"] == plant)
    worse.loc[at, "max_abs_error_2"] = 1.0
    changed = {o.ranking.id: o for o in robustness.evaluate_ranking(worse)}
    assert changed["mc-c1-proposed-error-smallest"].holding == outcome.holding - 1
    assert not changed["mc-c1-proposed-error-smallest"].reproduced
    assert (
        changed["mc-c2-proposed-error-smallest"].holding
        == outcomes["mc-c2-proposed-error-smallest"].holding
    )  # the other case is untouched

    # A diverged run counts against the claim on its plant, as on the nominal plant.
    diverged = monte_carlo.copy()
    at = (diverged["case"] == "sat") & (diverged["controller"] == "smc") & (diverged["plant"] == 0)
    diverged.loc[at, "status"] = DIVERGED
    diverged.loc[at, "diverged_at"] = 2.5
    diverged.loc[at, [f"max_abs_error_{j}" for j in (1, 2, 3)]] = np.nan
    after = {o.ranking.id: o for o in robustness.evaluate_ranking(diverged)}
    before = outcomes["mc-c2-proposed-error-smallest"]
    assert after["mc-c2-proposed-error-smallest"].holding == before.holding - int(
        _holds_smallest_error(monte_carlo, "sat")[0]
    )


def test_report_states_the_ranking_verdicts_computed_from_the_table(
    out, monte_carlo, short_results
):
    markdown = (out / "report.md").read_text(encoding="utf-8")
    outcomes = robustness.evaluate_ranking(monte_carlo)
    for outcome in outcomes:
        assert outcome.measured.replace("|", "\\|") in markdown, outcome.ranking.id
    held = sum(outcome.reproduced for outcome in outcomes)
    assert f"**{held} of {len(outcomes)}** of the claims that rank" in markdown
    # Each row ends with the nominal plant's verdict beside the Monte Carlo's.
    nominal = {o.claim.id: o.verdict for o in claims.evaluate_claims(short_results)}
    rows = {line.split(" | ")[0][3:-1]: line for line in markdown.splitlines()
            if line.startswith("| `mc-")}  # fmt: skip
    for outcome in outcomes:
        expected = f" | {nominal[outcome.ranking.claim_id]} | **{outcome.verdict}** |"
        assert rows[outcome.ranking.id].endswith(expected), outcome.ranking.id


def test_comparisons_with_the_rivals_count_the_plants_on_which_they_hold(out, monte_carlo):
    outcomes = {o.comparison.id: o for o in robustness.evaluate_comparisons(monte_carlo)}
    assert set(outcomes) == {c.id for c in claims.COMPARISONS}
    columns = [f"max_abs_error_{j}" for j in (1, 2, 3)]
    runs_ = monte_carlo[monte_carlo["case"] == "sign"].set_index(["controller", "plant"])
    holding = (runs_.sort_index().loc["antsmc", columns].to_numpy()
               < runs_.sort_index().loc["sta", columns].to_numpy()).all(axis=1)  # fmt: skip
    outcome = outcomes["c1-proposed-error-smallest-vs-sta"]
    assert (outcome.plants, outcome.holding) == (PLANTS, int(holding.sum()))
    assert outcome.verdict == ("holds" if holding.all() else "does not hold")
    assert outcomes["c2-smallest-degradation-vs-ctpd"].verdict == "not applicable: no switching"

    markdown = (out / "report.md").read_text(encoding="utf-8")
    for o in outcomes.values():
        row = next(line for line in markdown.splitlines()
                   if line.startswith(f"| `mc-{o.comparison.id}` |"))  # fmt: skip
        assert o.measured.replace("|", "\\|") in row and row.endswith(f" | **{o.verdict}** |")
    # The paper's Monte Carlo section counts the paper's three controllers' runs only.
    assert f"({PLANTS * len(CONTROLLERS) * 2} runs, seed 0)" in markdown


@pytest.fixture(scope="module")
def grid_table(tmp_path_factory, cluster) -> tuple[Path, pd.DataFrame]:
    spec = sweep.SweepSpec(
        base=preset("paper_case_1").with_values({"duration": 5.2}),
        grids=(sweep.parse_grid("antsmc.g0=5:50:3"), sweep.parse_grid("antsmc.gamma=0.1,0.5")),
    )
    with distributed.Client(cluster, set_as_default=False) as client:
        table = sweep.run_sweep(spec, client=client)
    path = tmp_path_factory.mktemp("grid") / "g.parquet"
    sweep_table.write_table(table, path, base=spec.base, spec=spec.to_dict())
    return path, sweep_table.read_table(path)


def test_sweep_option_draws_a_heat_map_per_metric_of_a_saved_grid(tmp_path, grid_table):
    path, _ = grid_table
    assert _run_command("--out", str(tmp_path / "maps"), "--sweep", str(path)) == 0
    expected = {f"{stem}.{ext}" for stem in HEAT_MAP_STEMS for ext in ("png", "svg")}
    assert {p.name for p in (tmp_path / "maps").iterdir()} == expected
    for stem in HEAT_MAP_STEMS:
        _assert_not_blank(tmp_path / "maps" / f"{stem}.png")


def test_sweep_option_draws_the_box_plots_of_a_saved_monte_carlo(tmp_path, out):
    table = out / figures_cli.MONTE_CARLO_TABLE
    assert _run_command("--out", str(tmp_path / "boxes"), "--sweep", str(table),
                        "--formats", "png") == 0  # fmt: skip
    assert {p.name for p in (tmp_path / "boxes").iterdir()} == {
        f"{stem}.png" for stem in ROBUSTNESS_STEMS
    }
    for stem in ROBUSTNESS_STEMS:
        assert _png_size(tmp_path / "boxes" / f"{stem}.png") == BOX_PNG_SIZE


def test_heat_map_cells_are_the_runs_of_the_grid(grid_table):
    _, table = grid_table
    cells = robustness.grid_cells(table, "max_abs_error", "antsmc.g0", "antsmc.gamma")
    assert cells.x_values == (5.0, 27.5, 50.0) and cells.y_values == (0.1, 0.5)
    values = cells.values[("antsmc", "sign")]
    for _, row in table.iterrows():
        i, j = cells.y_values.index(row["antsmc.gamma"]), cells.x_values.index(row["antsmc.g0"])
        worst = max(row[f"max_abs_error_{k}"] for k in (1, 2, 3))
        assert values[i, j] == worst
    figure = figures.draw_heat_map(table, "max_abs_error")
    assert len(figure.axes) == 2  # one panel (one controller, one case) and its colour bar


def test_sweep_option_refuses_a_table_without_a_two_parameter_grid(tmp_path, capsys, grid_table):
    _, table = grid_table
    one_axis = tmp_path / "one.parquet"
    spec = table.attrs["sweep_spec"]
    spec = {**spec, "grids": spec["grids"][:1]}
    plain = table.copy()
    plain.attrs = {}  # pyarrow would try to store them
    sweep_table.write_table(plain, one_axis, base=table.attrs["base_config"], spec=spec)
    for bad in (one_axis, tmp_path / "missing.parquet", tmp_path / "table.txt"):
        assert _run_command("--out", str(tmp_path / "never"), "--sweep", str(bad)) == 2
        assert capsys.readouterr().err.startswith("error: --sweep")
    assert not (tmp_path / "never").exists()


def test_claims_table_changes_when_a_gain_changes(short_results):
    baseline = {o.claim.id: o for o in claims.evaluate_claims(short_results)}
    assert baseline["c1-proposed-error-order"].reproduced
    assert not baseline["c1-gain-constant"].reproduced

    # g0 = 1 weakens the fractional-error term so much that the error stays near 0.3 rad.
    weak = runs.run_cases(runs.case_configs(duration=SHORT_HORIZON, values={"antsmc.g0": 1.0}))
    changed = {o.claim.id: o for o in claims.evaluate_claims(weak)}
    assert not changed["c1-proposed-error-order"].reproduced
    assert (
        changed["c1-proposed-error-order"].measured != baseline["c1-proposed-error-order"].measured
    )

    # A dead zone (Eq. 43) larger than the chattering of s stops the gain's growth.
    dead_zone = runs.run_cases(
        runs.case_configs(duration=SHORT_HORIZON, values={"antsmc.dead_zone": 0.05})
    )
    levelled = {o.claim.id: o for o in claims.evaluate_claims(dead_zone)}
    assert levelled["c1-gain-constant"].reproduced

    table = document.to_markdown([report.claims_table(claims.evaluate_claims(short_results))])
    assert document.to_markdown([report.claims_table(list(changed.values()))]) != table


def test_measured_values_in_the_table_are_the_run_metrics(short_results):
    outcome = next(
        o for o in claims.evaluate_claims(short_results) if o.claim.id == "c2-initial-torque"
    )
    for run in short_results["sat"].values():
        for value in run.metrics.peak_torque_initial:
            assert f"{value:.0f}" in outcome.measured


def test_a_diverged_run_makes_its_claims_not_reproduced(short_results):
    run = short_results["sign"]["antsmc"]
    empty = Metrics(
        max_abs_error=None,
        rms_error=None,
        peak_torque=run.metrics.peak_torque,
        peak_torque_initial=run.metrics.peak_torque_initial,
        chattering=None,
        settle_time=None,
        final_adaptive_gain=None,
    )
    broken = dataclasses.replace(run, status=DIVERGED, diverged_at=1.234, metrics=empty)
    results = {**short_results, "sign": {**short_results["sign"], "antsmc": broken}}
    outcomes = {o.claim.id: o for o in claims.evaluate_claims(results)}
    assert not outcomes["c1-proposed-error-order"].reproduced
    assert "diverged at t = 1.234 s" in outcomes["c1-proposed-error-order"].measured
    assert not outcomes["c1-gain-finite"].reproduced
    assert outcomes["c2-proposed-error-order"].reproduced  # the other case is untouched


def test_order_of_magnitude_ranges():
    # "On the order of 10^k": one decade either side, upper end open.
    np.testing.assert_allclose(claims.order_range(-6), (1e-7, 1e-5), rtol=1e-12)
    np.testing.assert_allclose(claims.order_range(-4, -5), (1e-6, 1e-3), rtol=1e-12)
    np.testing.assert_allclose(claims.order_range(-3), (1e-4, 1e-2), rtol=1e-12)
    assert claims.order_text(-5, -4) == "10^-4 ~ 10^-5"


@pytest.mark.parametrize("pair", runs.PRESET_PAIRS)
def test_preset_pairs_differ_only_in_the_switching_function(pair):
    assert preset(pair["sign"]).case == "sign"
    assert preset(pair["sat"]).with_values({"case": "sign"}) == preset(pair["sign"])
    for name in pair.values():
        assert runs.preset_pair(name) == pair


def test_options_pass_through_to_both_cases():
    configs = runs.case_configs(
        "paper_case_2_as_printed", dt=5e-4, duration=8.0, values={"antsmc.g0": 20.0}
    )
    assert [c.case for c in configs.values()] == ["sign", "sat"]
    for config in configs.values():
        assert (config.dt, config.duration, config.antsmc.g0) == (5e-4, 8.0, 20.0)
        assert config.antsmc.beta == 0.6


@pytest.mark.parametrize(
    "argv",
    [
        ("--duration", "3"),  # shorter than the 5 s metric window start
        ("--dt", "1"),
        ("--formats", "jpg"),
        ("--set", "case=sat"),
        ("--set", "antsmc.g0=-1"),
        ("--monte-carlo", "-1"),
        ("--monte-carlo", "20000"),  # 120,000 runs: over the sweep limit
        ("--seed", "-1"),
        ("--sweep", "table.json"),
    ],
)
def test_bad_options_exit_with_2_and_write_nothing(tmp_path, capsys, argv):
    assert _run_command("--out", str(tmp_path / "never"), *argv) == 2
    assert not (tmp_path / "never").exists()
    assert capsys.readouterr().err.startswith("error: ")


def test_progress_bar_counts_up_to_100_percent():
    stream = io.StringIO()
    bar = figures_cli.ProgressBar(stream)
    for fraction, label in ((0.0, "running"), (0.5, "running"), (0.5, "drawing"), (1.0, "done")):
        bar.update(fraction, label)
    bar.close()
    lines = stream.getvalue().splitlines()
    # Not a terminal: one line per stage, not one per update.
    assert lines == ["figures   0%  running", "figures  50%  drawing", "figures 100%  done"]


OUTPUT = Path(__file__).resolve().parent.parent / "test-output"


def _grid_of_small_errors(columns: int, rows: int, controllers=("antsmc",)) -> pd.DataFrame:
    """A sweep table over a columns x rows grid of gains whose errors print as "3.8e-06"
    (the issue's labels), one run diverged in each controller's first cell."""
    runs = []
    for controller in controllers:
        for i, gamma in enumerate(np.linspace(0.1, 0.9, rows)):
            for j, g0 in enumerate(np.linspace(5.0, 50.0, columns)):
                error = 1e-6 * (1.0 + 8.0 * (i * columns + j) / (rows * columns))
                runs.append(
                    {
                        "controller": controller,
                        "case": "sign",
                        "antsmc.g0": g0,
                        "antsmc.gamma": gamma,
                        "status": DIVERGED if i == j == 0 else "ok",
                        **{f"max_abs_error_{k}": error * (1 + k / 10) for k in (1, 2, 3)},
                    }
                )
    return pd.DataFrame(runs)


def _overlapping_pairs(boxes: list) -> list[tuple[int, int]]:
    return [
        (a, b)
        for a in range(len(boxes))
        for b in range(a + 1, len(boxes))
        if boxes[a].overlaps(boxes[b])
    ]


def test_heat_map_labels_of_a_ten_column_grid_do_not_overlap():
    table = _grid_of_small_errors(10, 10)
    figure = figures.draw_heat_map(table, "max_abs_error", x="antsmc.g0", y="antsmc.gamma")
    figure.draw_without_rendering()  # the layout the saved file gets
    panel = figure.axes[0]
    assert len(panel.texts) == 100  # every cell labelled
    assert "3.8e-6" in [label.get_text() for label in panel.texts]
    assert panel.texts[0].get_text() == "-\n1 div."  # its only run diverged
    boxes = [label.get_window_extent() for label in panel.texts]
    assert _overlapping_pairs(boxes) == []
    area = panel.get_window_extent()
    assert all(area.x0 <= b.x0 and b.x1 <= area.x1 and area.y0 <= b.y0 and b.y1 <= area.y1
               for b in boxes)  # fmt: skip
    OUTPUT.mkdir(exist_ok=True)
    figure.savefig(OUTPUT / "heat_map_10x10.png", dpi=figures.DPI)


def test_heat_map_leaves_out_labels_too_small_to_read():
    table = _grid_of_small_errors(40, 3, controllers=("antsmc", "smc"))
    figure = figures.draw_heat_map(table, "max_abs_error", x="antsmc.g0", y="antsmc.gamma")
    assert [len(panel.texts) for panel in figure.axes[:2]] == [0, 0]


@pytest.mark.parametrize("value, text", [(3.8e-6, "3.8e-6"), (0.25, "0.25"), (1234.0, "1.2e3"),
                                         (1.0, "1"), (-4.2e-12, "-4.2e-12")])  # fmt: skip
def test_heat_map_cell_text_is_short(value, text):
    assert figures.cell_text(value) == text
