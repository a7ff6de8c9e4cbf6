"""What a tuning run shows: the Pareto fronts as a table with a loadable config per point,
the reference gains (the paper's) scored on the same objectives, a figure per case, and
the comparison on equal terms, every verdict computed from the saved studies.

The comparison, for each case, between the tuned ANTSMC front and the tuned front of
every other controller tuned (SMC, NTSMC, and the rivals of `sims.controllers.RIVALS`), in
the study's objectives: "dominates" when every point of the other's front is dominated by
an ANTSMC point, "partly" when some are, "not at all" when none are. Then, in the
error-chattering plane, whether one ANTSMC gain set beats both of the paper's others on
error and chattering: against the others' reference gains (the paper's comparison),
and against their tuned fronts, where "beats" means it dominates at least one point of
each other's front in that plane and no point of theirs dominates it. Chosen front
points are rerun with `sims.simulate` and must give the very same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from sims.config import CONTROLLER_NAMES, CONTROLLERS
from sims.controllers import ALL_CONTROLLERS, OTHERS, PROPOSED, controller
from sims.controllers import CASE_NAMES as CASES
from sims.paper.claims import CASE_NAMES
from sims.paper.figures import CONTROLLER_COLORS, DPI, _metadata
from sims.study import pareto
from sims.study.sweep import run_row
from sims.study.tune import (
    OBJECTIVE_LABELS,
    Evaluate,
    Score,
    TrialRecord,
    TuneResult,
    candidate_configs,
    evaluate_point,
    score,
)

PLANE = ("max_abs_error", "chattering")  # the figure's and the Case 2 question's axes
LOG_FLOOR = 1e-12  # a zero on a log axis is drawn here
FIGURE_SIZE = (7.0, 5.2)
# The axes' top (figure fraction) under a legend of one controller per column, and what
# each further legend row takes from it.
LEGEND_TOP, LEGEND_ROW = 0.83, 0.027
# The fronts the tuned ANTSMC front is compared with: the paper's others, then the rivals.
COMPARED = tuple(name for name in ALL_CONTROLLERS if name != PROPOSED)


@dataclass(frozen=True)
class Dominance:
    """How the tuned ANTSMC front and another controller's front dominate each other.

    Attributes:
        case: "sign" or "sat".
        other: the other controller (one of `COMPARED`).
        other_dominated: share of the other's front dominated by an ANTSMC point.
        antsmc_dominated: share of ANTSMC's front dominated by a point of the other's.
        sizes: the two fronts' sizes (ANTSMC, other).
    """

    case: str
    other: str
    other_dominated: float
    antsmc_dominated: float
    sizes: tuple[int, int]

    @property
    def verdict(self) -> str:
        if self.other_dominated == 1.0:
            return "dominates"
        return "partly" if self.other_dominated > 0.0 else "not at all"


@dataclass(frozen=True)
class Witness:
    """An ANTSMC trial that beats the others in the error-chattering plane.

    Attributes:
        trial: the ANTSMC trial.
        point: its (max |e|, chattering).
        beaten: other controller -> (points of its plane front this one dominates, size).
    """

    trial: TrialRecord
    point: tuple[float, float]
    beaten: dict[str, tuple[int, int]]


@dataclass(frozen=True)
class RerunCheck:
    """A front point rerun with `sims.simulate`.

    Attributes:
        study: "controller-case".
        trial: the trial number.
        stored: the objectives the study holds.
        rerun: the objectives of the rerun.
    """

    study: str
    trial: int
    stored: tuple[float, ...]
    rerun: tuple[float, ...]

    @property
    def agrees(self) -> bool:
        return self.stored == self.rerun


@dataclass(frozen=True)
class CaseVerdict:
    """The comparison on equal terms for one case (None where a study is missing or the
    objectives do not include the plane)."""

    case: str
    dominance: tuple[Dominance, ...]
    reference_beats_both: bool | None
    tuned_beats_references: Witness | None
    tuned_beats_fronts: Witness | None
    plane_asked: bool


# Points and planes.
def plane_points(result: TuneResult, trials: Sequence[TrialRecord]) -> np.ndarray:
    """(n, 2) max |e| and chattering of `trials`; needs both objectives in the study."""
    columns = [result.spec.objectives.index(name) for name in PLANE]
    return np.array([[t.values[c] for c in columns] for t in trials], dtype=float).reshape(-1, 2)


def has_plane(result: TuneResult) -> bool:
    return all(name in result.spec.objectives for name in PLANE)


def plane_front(result: TuneResult) -> tuple[list[TrialRecord], np.ndarray]:
    """The feasible trials non-dominated in the error-chattering plane, by error."""
    feasible = [t for t in result.trials if t.feasible]
    if not feasible:
        return [], np.zeros((0, 2))
    points = plane_points(result, feasible)
    keep = pareto.non_dominated(points)
    chosen = sorted((p[0], p[1], i) for i, p in enumerate(points) if keep[i])
    return [feasible[i] for _, _, i in chosen], np.array([p[:2] for p in chosen])


def reference_plane(result: TuneResult, reference: Score) -> np.ndarray | None:
    """The reference gains' point in the plane; None when they did not run (diverged). A
    run past the torque bound keeps its point: the paper's gains are the paper's."""
    if not all(math.isfinite(value) for value in reference.values):
        return None
    return np.array([reference.values[result.spec.objectives.index(name)] for name in PLANE])


# The verdict.
def case_verdict(
    case: str, results: dict[str, TuneResult], references: dict[str, Score]
) -> CaseVerdict:
    """The comparison on equal terms for one case, from its studies (controller -> result)
    and the reference gains' scores."""
    antsmc = results.get("antsmc")
    dominance = []
    if antsmc is not None and antsmc.front:
        front = np.array([t.values for t in antsmc.front])
        for other in COMPARED:
            result = results.get(other)
            comparable = result is not None and result.spec.objectives == antsmc.spec.objectives
            if not comparable or not result.front:
                continue
            others = np.array([t.values for t in result.front])
            dominance.append(Dominance(case, other, pareto.dominated_share(front, others),
                                       pareto.dominated_share(others, front),
                                       (len(front), len(others))))  # fmt: skip
    present = [name for name in CONTROLLERS if name in results]
    plane_asked = len(present) == len(CONTROLLERS) and all(has_plane(results[n]) for n in present)
    if not plane_asked:
        return CaseVerdict(case, tuple(dominance), None, None, None, False)
    planes = {name: reference_plane(results[name], references[name]) for name in CONTROLLERS}
    reference_beats = None
    if all(p is not None for p in planes.values()):
        reference_beats = all(bool(np.all(planes["antsmc"] < planes[o])) for o in OTHERS)
    antsmc_trials, antsmc_points = plane_front(antsmc)
    beats_references = None
    if all(planes[o] is not None for o in OTHERS):
        bound = np.min([planes[o] for o in OTHERS], axis=0)
        below = [i for i, p in enumerate(antsmc_points) if np.all(p < bound)]
        if below:
            i = below[0]
            beats_references = Witness(antsmc_trials[i], tuple(antsmc_points[i]), {})
    fronts = {o: plane_front(results[o])[1] for o in OTHERS}
    beats_fronts = _best_witness(antsmc_trials, antsmc_points, fronts)
    return CaseVerdict(case, tuple(dominance), reference_beats, beats_references, beats_fronts,
                       True)  # fmt: skip


def _best_witness(
    trials: list[TrialRecord], points: np.ndarray, fronts: dict[str, np.ndarray]
) -> Witness | None:
    """The ANTSMC plane-front point dominating the most points of the others' plane
    fronts, at least one of each, while none of theirs dominates it."""
    best: Witness | None = None
    for trial, point in zip(trials, points):
        beaten = {}
        for other, front in fronts.items():
            if len(front) == 0 or any(pareto.dominates(q, point) for q in front):
                break
            count = sum(pareto.dominates(point, q) for q in front)
            if count == 0:
                break
            beaten[other] = (count, len(front))
        else:
            total = sum(count for count, _ in beaten.values())
            if best is None or total > sum(count for count, _ in best.beaten.values()):
                best = Witness(trial, (float(point[0]), float(point[1])), beaten)
    return best


# Reruns.
def rerun(result: TuneResult, trial: TrialRecord) -> RerunCheck:
    """Rerun a trial's configs one by one with `sims.simulate` and score them alike."""
    configs = candidate_configs(result.spec, trial.params)
    rows = pd.DataFrame([run_row(i, config) for i, config in enumerate(configs)])
    again = score(result.spec, rows)
    return RerunCheck(result.spec.study_name, trial.number, trial.values, again.values)


def chosen_points(result: TuneResult, verdicts: Sequence[CaseVerdict]) -> list[TrialRecord]:
    """The front points a reader is most likely to pick: the lowest value of each
    objective, and any ANTSMC trial a verdict rests on."""
    front = result.front
    chosen = {min(front, key=lambda t: t.values[i]).number: None
              for i in range(len(result.spec.objectives))} if front else {}  # fmt: skip
    by_number = {t.number: t for t in result.trials}
    if result.spec.controller == "antsmc":
        for verdict in verdicts:
            if verdict.case != result.spec.case:
                continue
            for witness in (verdict.tuned_beats_references, verdict.tuned_beats_fronts):
                if witness is not None:
                    chosen[witness.trial.number] = None
    return [by_number[number] for number in chosen]


# Outputs.
def front_table(results: Sequence[TuneResult], configs_dir: Path | None = None) -> pd.DataFrame:
    """One row per front point of every study: controller, case, trial, the tuned gains,
    the objectives, and (with `configs_dir`) the path of its config JSON, which
    `SimulationConfig.from_json` and the dashboard's config upload load."""
    rows = []
    for result in results:
        for trial in result.front:
            row = {"controller": result.spec.controller, "case": result.spec.case,
                   "trial": trial.number, **trial.params,
                   **dict(zip(result.spec.objectives, trial.values))}  # fmt: skip
            if configs_dir is not None:
                path = configs_dir / f"{result.spec.study_name}-{trial.number:04d}.json"
                path.write_text(result.config_of(trial).to_json() + "\n")
                row["config_file"] = str(path)
            rows.append(row)
    return pd.DataFrame(rows)


def reference_table(results: Sequence[TuneResult], references: dict[str, Score]) -> pd.DataFrame:
    """The reference gains of every study, scored on its objectives."""
    rows = []
    for result in results:
        ref = references[result.spec.study_name]
        rows.append({"controller": result.spec.controller, "case": result.spec.case,
                     **{d.name: result.spec.base.get(d.name) for d in result.spec.space},
                     **dict(zip(result.spec.objectives, ref.values)),
                     "feasible": ref.feasible})  # fmt: skip
    return pd.DataFrame(rows)


def reference_label(name: str) -> str:
    """What a controller's reference gains are: the paper's for its three, else the
    defaults its module justifies."""
    return "paper's gains" if controller(name).paper else "default gains"


def legend_layout(drawn: int) -> tuple[int, int, float]:
    """The legend of `drawn` controllers: its columns, the controllers in each (a
    controller's two entries, its front and its reference, stay in one column; at most
    three columns) and the axes' top under it."""
    columns = min(3, max(1, drawn))
    per_column = max(1, math.ceil(drawn / columns))
    return columns, per_column, LEGEND_TOP - LEGEND_ROW * 2 * (per_column - 1)


def draw_case(case: str, results: dict[str, TuneResult], references: dict[str, Score]) -> Figure:
    """The tuned fronts of one case in the error-chattering plane, log axes: every
    feasible trial faint, the plane front as a line, the reference gains as stars; every
    tuned controller of the table, in its colour and in the table's order."""
    figure = Figure(figsize=FIGURE_SIZE, dpi=DPI)
    ax = figure.add_subplot(1, 1, 1)
    drawn = [name for name in ALL_CONTROLLERS if name in results]
    handles = []
    for name in drawn:
        result = results[name]
        color, label = CONTROLLER_COLORS[name], CONTROLLER_NAMES[name]
        feasible = [t for t in result.trials if t.feasible]
        points = np.maximum(plane_points(result, feasible), LOG_FLOOR)
        ax.scatter(points[:, 0], points[:, 1], s=6, color=color, alpha=0.2, linewidths=0)
        _, front = plane_front(result)
        front_label = f"{label}: tuned, {len(result.trials)} trials"
        if len(front):
            front = np.maximum(front, LOG_FLOOR)
            (line,) = ax.plot(
                front[:, 0],
                front[:, 1],
                color=color,
                marker="o",
                markersize=3.5,
                linewidth=1.2,
                drawstyle="steps-post",
                label=front_label,
            )
        else:  # still named, so the legend says it was tuned and found nothing
            (line,) = ax.plot(
                [],
                [],
                color=color,
                marker="o",
                markersize=3.5,
                linewidth=1.2,
                label=front_label + ", none feasible",
            )
        handles.append(line)
        ref = reference_plane(result, references[name])
        star = {"marker": "*", "color": color, "edgecolors": "black", "linewidths": 0.8}
        reference = f"{label}: {reference_label(name)}"
        if ref is not None:
            handles.append(
                ax.scatter(*np.maximum(ref, LOG_FLOOR), s=160, zorder=5, **star, label=reference)
            )
        else:
            handles.append(ax.scatter([], [], s=160, **star, label=reference + " (diverged)"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    error_label, error_unit = OBJECTIVE_LABELS["max_abs_error"]
    chatter_label, chatter_unit = OBJECTIVE_LABELS["chattering"]
    ax.set_xlabel(f"{error_label} over the metric window, worst joint ({error_unit})")
    ax.set_ylabel(f"{chatter_label} ({chatter_unit})")
    ax.grid(True, which="both", linewidth=0.4, alpha=0.4)
    # Above the plot (the fronts fill every corner of the plane), centred on the figure
    # to leave the long titles room; a controller's two entries one above the other, blank
    # entries at the end so that the columns split between controllers.
    columns, per_column, top = legend_layout(len(drawn))
    blank = Line2D([], [], linestyle="none", label=" ")
    handles += [blank] * (2 * per_column * columns - len(handles))
    figure.legend(
        handles=handles,
        fontsize=7,
        loc="lower center",
        bbox_to_anchor=(0.5, top + 0.005),
        ncols=columns,
        frameon=False,
        borderaxespad=0.0,
        columnspacing=1.2,
        handlelength=1.6,
    )
    spec = results[drawn[0]].spec
    robust = "nominal plant" if spec.robust == 0 else f"{spec.robust_stat} of {spec.robust} plants"
    figure.suptitle(f"{CASE_NAMES[case]}: tuned Pareto fronts, {robust}", fontsize=11, y=0.985)
    figure.text(
        0.99,
        0.005,
        f"objectives: {', '.join(spec.objectives)}; front drawn in the error-chattering plane",
        ha="right",
        va="bottom",
        fontsize=6.5,
        color="0.35",
    )
    figure.subplots_adjust(left=0.12, right=0.97, top=top, bottom=0.14)
    return figure


@dataclass(frozen=True)
class Report:
    """What `write_report` wrote and found."""

    paths: tuple[Path, ...]
    verdicts: tuple[CaseVerdict, ...]
    checks: tuple[RerunCheck, ...]
    markdown: str


def write_report(
    results: Sequence[TuneResult],
    out: Path,
    *,
    evaluate: Evaluate | None = None,
    formats: tuple[str, ...] = ("png", "svg"),
) -> Report:
    """Write front.csv, configs/, reference.csv, tuned_<case>.<format> and verdict.md.

    Args:
        results: the studies (any controllers and cases).
        out: the output directory.
        evaluate: scores the reference gains (default: the sweep engine).
        formats: image formats of the figures.

    Returns:
        The paths, the verdicts, the rerun checks and the Markdown text.
    """
    out.mkdir(parents=True, exist_ok=True)
    configs_dir = out / "configs"
    configs_dir.mkdir(exist_ok=True)
    references = {r.spec.study_name: evaluate_point(r.spec, {}, evaluate) for r in results}
    by_case: dict[str, dict[str, TuneResult]] = {}
    for result in results:
        by_case.setdefault(result.spec.case, {})[result.spec.controller] = result
    verdicts = tuple(
        case_verdict(case, by_case[case],
                     {n: references[r.spec.study_name] for n, r in by_case[case].items()})
        for case in CASES if case in by_case
    )  # fmt: skip
    checks = tuple(rerun(result, trial) for result in results
                   for trial in chosen_points(result, verdicts))  # fmt: skip
    paths = [out / "front.csv", out / "reference.csv"]
    front_table(results, configs_dir).to_csv(paths[0], index=False)
    reference_table(results, references).to_csv(paths[1], index=False)
    for case, case_results in by_case.items():
        if not all(has_plane(r) for r in case_results.values()):
            continue
        figure = draw_case(
            case, case_results, {n: references[r.spec.study_name] for n, r in case_results.items()}
        )
        for extension in formats:
            path = out / f"tuned_{case}.{extension}"
            with matplotlib.rc_context({"svg.hashsalt": "tuned"}):
                figure.savefig(path, dpi=DPI, metadata=_metadata(extension))
            paths.append(path)
    markdown = verdict_markdown(results, references, verdicts, checks)
    paths.append(out / "verdict.md")
    paths[-1].write_text(markdown)
    return Report(tuple(paths), verdicts, checks, markdown)


# Text.
def _g(value: float) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:.3g}"


def _point(point) -> str:
    return f"max |e| {point[0]:.3g} rad, chattering {point[1]:.3g} N m/s"


def verdict_markdown(
    results: Sequence[TuneResult],
    references: dict[str, Score],
    verdicts: Sequence[CaseVerdict],
    checks: Sequence[RerunCheck],
) -> str:
    """The comparison on equal terms as Markdown: per case a table of the fronts and the
    reference gains, the dominance verdicts, the Case 2 question, then the rerun check
    and the optimiser's timing."""
    lines = ["# Gain tuning: the comparison on equal terms", ""]
    commands = dict.fromkeys(
        session["command"]
        for result in results
        for session in result.sessions
        if session.get("command")
    )
    lines += [f"`{command}`" for command in commands] + ([""] if commands else [])
    spec = results[0].spec
    robust = ("the nominal plant" if spec.robust == 0
              else f"the {spec.robust_stat} over {spec.robust} Monte Carlo plants")  # fmt: skip
    lines += [f"Objectives (minimised): {', '.join(spec.objectives)}, on {robust}; "
              f"NSGA-II, population {spec.population}. Diverged runs are infeasible"
              + ("" if spec.max_torque is None else
                 f"; so is peak |τ| over the run above {spec.torque_bound_text()} on any "
                 "joint") + ".", ""]  # fmt: skip
    for verdict in verdicts:
        case_results = {r.spec.controller: r for r in results if r.spec.case == verdict.case}
        lines += [f"## {CASE_NAMES[verdict.case]}", ""]
        names = [OBJECTIVE_LABELS[o][0] for o in spec.objectives]
        header = ["controller", "trials", "feasible", "front"]
        header += [f"lowest {n}" for n in names] + [f"paper's gains: {n}" for n in names]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for name in ALL_CONTROLLERS:
            result = case_results.get(name)
            if result is None:
                continue
            front = result.front
            lowest = [min(t.values[i] for t in front) if front else math.nan
                      for i in range(len(result.spec.objectives))]  # fmt: skip
            ref = references[result.spec.study_name]
            ref_values = list(ref.values) if ref.feasible else [math.nan] * len(lowest)
            cells = [
                CONTROLLER_NAMES[name],
                str(len(result.trials)),
                str(sum(t.feasible for t in result.trials)),
                str(len(front)),
            ]
            cells += [_g(v) for v in lowest] + [_g(v) for v in ref_values]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        for d in verdict.dominance:
            lines.append(
                f"- Tuned ANTSMC front vs tuned {CONTROLLER_NAMES[d.other]} front: "
                f"**{d.verdict}**. {d.other_dominated:.0%} of the {d.sizes[1]} "
                f"{CONTROLLER_NAMES[d.other]} front points are dominated by an ANTSMC point; "
                f"{d.antsmc_dominated:.0%} of the {d.sizes[0]} ANTSMC points by a "
                f"{CONTROLLER_NAMES[d.other]} point."
            )
        lines += _plane_lines(verdict, case_results, references)
        lines.append("")
    lines += _check_lines(checks) + [""] + _timing_lines(results)
    return "\n".join(lines) + "\n"


def _plane_lines(verdict: CaseVerdict, case_results, references) -> list[str]:
    if not verdict.plane_asked:
        return [
            "- An ANTSMC gain set beating both others on error and chattering: not "
            "asked (this case lacks a study of every controller minimising both)."
        ]
    refs = {n: reference_plane(r, references[r.spec.study_name]) for n, r in case_results.items()}
    ref_text = "; ".join(f"{CONTROLLER_NAMES[n]} " + ("diverged" if p is None else _point(p))
                         + ("" if references[case_results[n].spec.study_name].feasible or p is None
                            else " (past the torque bound)")
                         for n, p in refs.items())  # fmt: skip
    yes_no = {True: "**yes**", False: "**no**", None: "undecided (a reference run diverged)"}
    lines = [
        f"- ANTSMC beats both others on error *and* chattering at the paper's gains: "
        f"{yes_no[verdict.reference_beats_both]} ({ref_text})."
    ]
    witness = verdict.tuned_beats_references
    if all(refs[o] is not None for o in OTHERS):
        text = "**no** ANTSMC front point has both below the others' paper-gain points"
        if witness is not None:
            text = (
                f"**yes**: trial {witness.trial.number} ({_point(witness.point)}), "
                "below both on both"
            )
        lines.append(f"- A tuned ANTSMC gain set against the others' paper gains: {text}.")
    witness = verdict.tuned_beats_fronts
    if witness is None:
        rivals = " or ".join(CONTROLLER_NAMES[o] for o in OTHERS)
        text = (
            "**no**: every ANTSMC point of the error-chattering front is dominated by a "
            f"tuned {rivals} point, or dominates none of one of their fronts"
        )
    else:
        beaten = ", ".join(
            f"{count} of the {size} {CONTROLLER_NAMES[o]} points"
            for o, (count, size) in witness.beaten.items()
        )
        text = (
            f"**yes**: trial {witness.trial.number} ({_point(witness.point)}) dominates "
            f"{beaten} of their error-chattering fronts, and none of theirs dominates it"
        )
    lines.append(f"- A tuned ANTSMC gain set against the others' tuned fronts: {text}.")
    return lines


def _check_lines(checks: Sequence[RerunCheck]) -> list[str]:
    agree = sum(check.agrees for check in checks)
    lines = ["## Rerun check", "",
             f"{len(checks)} chosen front points (the lowest of each objective, and the trials "
             f"the verdicts name) rerun one by one with `sims.simulate`: {agree} of "
             f"{len(checks)} give exactly the stored numbers."]  # fmt: skip
    for check in checks:
        if not check.agrees:
            lines.append(
                f"- {check.study} trial {check.trial}: stored {check.stored}, rerun {check.rerun}"
            )
    return lines


def _timing_lines(results: Sequence[TuneResult]) -> list[str]:
    lines = [
        "## Timing",
        "",
        "| study | trials run | wall time (s) | evaluation (s) | "
        "optimiser overhead per trial (ms) | overhead share |",
        "|---|---|---|---|---|---|",
    ]
    for result in results:
        for session in result.sessions:
            n, wall, evaluation = (session["trials_run"], session["wall_time_s"],
                                   session["evaluation_time_s"])  # fmt: skip
            if n == 0:
                continue
            overhead = wall - evaluation
            lines.append(
                f"| {result.spec.study_name} | {n} | {wall:.1f} | {evaluation:.1f} | "
                f"{1e3 * overhead / n:.2f} | {overhead / wall:.1%} |"
            )
    return lines
