"""`python -m sims figures`: every file written, images of the right size, and a claims
table computed from the runs rather than written by hand."""

from __future__ import annotations

import argparse
import dataclasses
import io
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from sims import claims, document, figures, preset, report
from sims.metrics import Metrics
from sims.result import DIVERGED

# Long enough for the 5 s metric window to start (the config requires window_start <
# duration) and for every controller to settle; short enough to keep the suite quick.
SHORT_HORIZON = 6.0
PNG_SIZE = tuple(round(inches * figures.DPI) for inches in figures.FIGURE_SIZE)  # (w, h)


def _run_command(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    figures.add_arguments(parser)
    return figures.main(parser.parse_args(list(argv)))


def _png_size(path: Path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    return struct.unpack(">II", header[16:24])


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("figures")
    assert _run_command("--out", str(directory), "--duration", str(SHORT_HORIZON)) == 0
    return directory


@pytest.fixture(scope="module")
def short_results() -> claims.Results:
    return figures.run_cases(figures.case_configs(duration=SHORT_HORIZON))


def test_command_writes_every_figure_in_both_formats_and_both_reports(out):
    expected = {f"{spec.stem}.{ext}" for spec in figures.FIGURES for ext in ("png", "svg")}
    expected |= {"report.md", "report.html"}
    assert {path.name for path in out.iterdir()} == expected
    for name in expected:
        assert (out / name).stat().st_size > 1000, f"{name} is (nearly) empty"


def test_figure_files_cover_the_papers_figures_3_to_12():
    numbers = {spec.number for spec in figures.FIGURES}
    assert numbers == set(range(3, 13))
    stems = {spec.stem for spec in figures.FIGURES}
    assert {"fig03_positions_sign", "fig04_errors_sign_log", "fig08_torques_sat",
            "fig12_adaptive_sat"} <= stems


def test_pngs_have_the_figure_size_and_are_not_blank(out):
    for spec in figures.FIGURES:
        path = out / f"{spec.stem}.png"
        assert _png_size(path) == PNG_SIZE, path.name
        pixels = np.round(imread(path)[..., :3] * 255).astype(np.int64)
        colours = pixels[..., 0] << 16 | pixels[..., 1] << 8 | pixels[..., 2]
        # A blank canvas is one colour; axes, lines and antialiased text give hundreds.
        assert len(np.unique(colours)) > 100, f"{path.name} looks blank"
        # Data, not just furniture: the controllers' colours are there.
        assert (colours == 0xD62728).any(), f"{path.name} has no tab:red (proposed) line"


def test_reports_show_every_png_and_state_the_settings(out):
    markdown = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    for spec in figures.FIGURES:
        assert f"]({spec.stem}.png)" in markdown
        assert f'src="{spec.stem}.png"' in page
    for text in ("dt = 0.001 s", f"Horizon: {SHORT_HORIZON:g} s", "β = 2γ/(1+γ) = 0.3333",
                 "`paper_case_1`", "`paper_case_2`", "`antsmc.g0`", "`record_every`",
                 "--duration 6"):
        assert text in markdown, text


def test_markdown_and_html_carry_the_same_claims_and_verdicts(out):
    markdown = (out / "report.md").read_text(encoding="utf-8")
    page = (out / "report.html").read_text(encoding="utf-8")
    for claim in claims.CLAIMS:
        assert f"`{claim.id}`" in markdown
        assert f"<code>{claim.id}</code>" in page
    md_verdicts = re.findall(r"\*\*(reproduced|not reproduced)\*\*", markdown)
    html_verdicts = re.findall(r'<strong class="(?:yes|no)">(reproduced|not reproduced)<', page)
    assert md_verdicts == html_verdicts
    assert len(md_verdicts) == len(claims.CLAIMS)


def test_claims_table_changes_when_a_gain_changes(short_results):
    baseline = {o.claim.id: o for o in claims.evaluate_claims(short_results)}
    assert baseline["c1-proposed-error-order"].reproduced
    assert not baseline["c1-gain-constant"].reproduced

    # g0 = 1 weakens the fractional-error term so much that the error stays near 0.3 rad.
    weak = figures.run_cases(figures.case_configs(duration=SHORT_HORIZON,
                                                  values={"antsmc.g0": 1.0}))
    changed = {o.claim.id: o for o in claims.evaluate_claims(weak)}
    assert not changed["c1-proposed-error-order"].reproduced
    assert changed["c1-proposed-error-order"].measured != baseline[
        "c1-proposed-error-order"].measured

    # A dead zone (Eq. 43) larger than the chattering of s stops the gain's growth.
    dead_zone = figures.run_cases(figures.case_configs(duration=SHORT_HORIZON,
                                                       values={"antsmc.dead_zone": 0.05}))
    levelled = {o.claim.id: o for o in claims.evaluate_claims(dead_zone)}
    assert levelled["c1-gain-constant"].reproduced

    table = document.to_markdown([report.claims_table(claims.evaluate_claims(short_results))])
    assert document.to_markdown([report.claims_table(list(changed.values()))]) != table


def test_measured_values_in_the_table_are_the_run_metrics(short_results):
    outcome = next(o for o in claims.evaluate_claims(short_results)
                   if o.claim.id == "c2-initial-torque")
    for run in short_results["sat"].values():
        for value in run.metrics.peak_torque_initial:
            assert f"{value:.0f}" in outcome.measured


def test_a_diverged_run_makes_its_claims_not_reproduced(short_results):
    run = short_results["sign"]["antsmc"]
    empty = Metrics(max_abs_error=None, rms_error=None, peak_torque=run.metrics.peak_torque,
                    peak_torque_initial=run.metrics.peak_torque_initial, chattering=None,
                    settle_time=None, final_adaptive_gain=None)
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


@pytest.mark.parametrize("pair", figures.PRESET_PAIRS)
def test_preset_pairs_differ_only_in_the_switching_function(pair):
    assert preset(pair["sign"]).case == "sign"
    assert preset(pair["sat"]).with_values({"case": "sign"}) == preset(pair["sign"])
    for name in pair.values():
        assert figures.preset_pair(name) == pair


def test_options_pass_through_to_both_cases():
    configs = figures.case_configs("paper_case_2_as_printed", dt=5e-4, duration=8.0,
                                   values={"antsmc.g0": 20.0})
    assert [c.case for c in configs.values()] == ["sign", "sat"]
    for config in configs.values():
        assert (config.dt, config.duration, config.antsmc.g0) == (5e-4, 8.0, 20.0)
        assert config.antsmc.beta == 0.6


@pytest.mark.parametrize("argv", [
    ("--duration", "3"),  # shorter than the 5 s metric window start
    ("--dt", "1"),
    ("--formats", "jpg"),
    ("--set", "case=sat"),
    ("--set", "antsmc.g0=-1"),
])
def test_bad_options_exit_with_2_and_write_nothing(tmp_path, capsys, argv):
    assert _run_command("--out", str(tmp_path / "never"), *argv) == 2
    assert not (tmp_path / "never").exists()
    assert capsys.readouterr().err.startswith("error: ")


def test_progress_bar_counts_up_to_100_percent():
    stream = io.StringIO()
    bar = figures.ProgressBar(stream)
    for fraction, label in ((0.0, "running"), (0.5, "running"), (0.5, "drawing"),
                            (1.0, "done")):
        bar.update(fraction, label)
    bar.close()
    lines = stream.getvalue().splitlines()
    # Not a terminal: one line per stage, not one per update.
    assert lines == ["figures   0%  running", "figures  50%  drawing", "figures 100%  done"]
