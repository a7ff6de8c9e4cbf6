"""The tuned-fronts figure (`sims.paper.tuned_report.draw_case`) draws every tuned
controller of the table, each in its colour and named in the legend, and a case with only
a rival tuned draws it without matplotlib's empty-legend warning."""

from __future__ import annotations

import warnings

import pandas as pd
import pytest
from matplotlib.colors import to_hex

from sims import SimulationConfig
from sims.controllers import ALL_CONTROLLERS, COLOURS, CONTROLLER_NAMES
from sims.paper.tuned_report import draw_case, write_report
from sims.study.sweep import run_row
from sims.study.tune import TuneSpec, build_space, evaluate_point, tune

SHORT = {"duration": 0.5, "window_start": 0.1}


def evaluate_in_process(configs):
    return pd.DataFrame([run_row(i, config) for i, config in enumerate(configs)])


def tuned(name: str):
    base = SimulationConfig(controller=name, case="sign").with_values(SHORT)
    spec = TuneSpec(base, build_space(name), population=2, max_torque=None)
    return tune(spec, trials=2, evaluate=evaluate_in_process)


@pytest.fixture(scope="module")
def every_controller_tuned():
    results = {name: tuned(name) for name in ALL_CONTROLLERS}
    references = {
        name: evaluate_point(r.spec, {}, evaluate_in_process) for name, r in results.items()
    }
    return results, references


def legend_colours(figure) -> dict[str, str]:
    """Legend label -> the colour of its line or marker."""
    (legend,) = figure.legends
    colours = {}
    for text, handle in zip(legend.get_texts(), legend.legend_handles):
        colour = (
            handle.get_color()
            if hasattr(handle, "get_color") and not hasattr(handle, "get_facecolor")
            else handle.get_facecolor()[0]
        )
        colours[text.get_text()] = to_hex(colour)
    return colours


def test_every_tuned_controller_is_drawn_in_its_colour_with_a_legend(every_controller_tuned):
    results, references = every_controller_tuned
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figure = draw_case("sign", results, references)
    colours = legend_colours(figure)
    for name in ALL_CONTROLLERS:
        title = CONTROLLER_NAMES[name]
        fronts = [label for label in colours if label.startswith(f"{title}: tuned")]
        stars = [label for label in colours if label.startswith(f"{title}: ")
                 and "gains" in label]  # fmt: skip
        assert len(fronts) == 1 and len(stars) == 1, (name, list(colours))
        assert colours[fronts[0]] == COLOURS[name] == colours[stars[0]]
    assert "Super-twisting: default gains" in " ".join(colours)  # not the paper's
    assert "Proposed ANTSMC: paper's gains" in " ".join(colours)


def test_a_case_with_only_a_rival_tuned_draws_it_without_a_legend_warning(tmp_path):
    result = tuned("ctpd")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "No artists with labels found to put in legend"
        report = write_report([result], tmp_path, evaluate=evaluate_in_process, formats=("png",))
    assert tmp_path / "tuned_sign.png" in report.paths
    reference = evaluate_point(result.spec, {}, evaluate_in_process)
    labels = list(legend_colours(draw_case("sign", {"ctpd": result}, {"ctpd": reference})))
    assert any(label.startswith("Computed-torque PD: tuned") for label in labels)
