"""`report.md` and `report.html`: the settings, the claims table and the figures of a
`python -m sims figures` run (see `sims.paper.claims` for how each verdict is reached),
and the section "Beyond the paper": the same comparisons against the rivals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.controllers import RIVALS, controller
from sims.paper.claims import (
    CASE_NAMES,
    GAIN_LEVEL_SPAN,
    GAIN_LEVEL_TOLERANCE,
    ORDER_HALF_WIDTH,
    SIGNIFICANT_FACTOR,
    SLIDING_TOLERANCE,
    ClaimOutcome,
    ComparisonOutcome,
    Results,
    evaluate_claims,
    evaluate_comparisons,
    order_range,
    sliding_time,
    triple_text,
)
from sims.paper.document import (
    Block,
    Bullets,
    Heading,
    Image,
    Paragraph,
    Table,
    to_html,
    to_markdown,
)
from sims.parameters import PARAMETERS
from sims.presets import PRESET_TITLES

if TYPE_CHECKING:
    from sims.paper.robustness import Robustness

TITLE = "Vo & Kang (2018), Section IV: figures and claims reproduced"
# The robustness table's metrics, as `sims.study.sweep_table.SUMMARY_METRICS` (label, unit).
ROBUSTNESS_COLUMNS = (
    ("max_abs_error", "max |e|, worst joint", "rad"),
    ("rms_error", "RMS e, worst joint", "rad"),
    ("chattering", "chattering", "N m/s"),
    ("peak_torque_initial", "peak |τ| 0-0.5 s, worst joint", "N m"),
)


def claims_table(outcomes: Sequence[ClaimOutcome]) -> Table:
    return Table(
        ("Claim", "Paper says", "Where", "Criterion", "Measured", "Verdict"),
        tuple(
            (
                f"`{o.claim.id}`",
                o.claim.text,
                o.claim.source,
                o.claim.criterion,
                o.measured,
                f"**{o.verdict}**",
            )
            for o in outcomes
        ),
    )


def _definitions() -> Bullets:
    return Bullets(
        (
            "On the order of 10^k rad: max |e| over the metric window in "
            f"[10^(k-{ORDER_HALF_WIDTH}), "
            f"10^(k+{ORDER_HALF_WIDTH})), e.g. 10^-6 is [{order_range(-6)[0]:.0e}, "
            f"{order_range(-6)[1]:.0e}); a span 10^-4 ~ 10^-5 is the union, "
            f"[{order_range(-4, -5)[0]:.0e}, {order_range(-4, -5)[1]:.0e}). The ranges of "
            'neighbouring orders overlap; that is what "on the order of" allows.',
            "max |e|: per joint, over the metric window [window_start, horizon], accumulated at "
            "every integration step (`sims.metrics`).",
            "Chattering index: mean over joints of the total variation of τ over the metric "
            f'window, divided by its length (N m/s). "Significantly less": at most '
            f"1/{SIGNIFICANT_FACTOR:g}.",
            "Peak initial torque: max |τ| over the first 0.5 s, per joint.",
            f"Sliding time: first recorded time after which |s| stays below {SLIDING_TOLERANCE:g}; "
            "the proposed and SMC surfaces are in rad/s, the NTSMC surface in rad, as the paper "
            'overlays them in one plot. "never": |s| reaches it inside the metric window.',
            "Settle time: first time after which max_i |e_i| stays below 1e-3 rad.",
            f"Constant adaptive gain: growth over the last {100 * GAIN_LEVEL_SPAN:g} % of the "
            f"horizon at most {100 * GAIN_LEVEL_TOLERANCE:g} % of the final value.",
        )
    )


def _value_text(value, null_meaning: str = "") -> str:
    if value is None:
        return f"none ({null_meaning})" if null_meaning else "none"
    if isinstance(value, tuple):
        return ", ".join(_value_text(v) for v in value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def settings_blocks(configs: dict[str, SimulationConfig], presets: dict[str, str]) -> list[Block]:
    """The settings section: presets and their pairing, the step, the control period,
    the horizon, the beta reading, then every parameter of both runs."""
    sign, sat = configs["sign"], configs["sat"]
    readings = {
        case: (
            f"tied to γ by Eq. (7), β = 2γ/(1+γ) = {c.antsmc.effective_beta:.4g}"
            if c.antsmc.beta is None
            else f"set freely (as printed in Sec. IV), β = {c.antsmc.beta:g}"
        )
        for case, c in configs.items()
    }
    beta_lines = (
        [readings["sign"]]
        if readings["sign"] == readings["sat"]
        else [f"{CASE_NAMES[case]}: {text}" for case, text in readings.items()]
    )
    period = {
        case: (
            "every integration step (= dt)"
            if c.control_period is None
            else f"{c.control_period:g} s, torque held between samples"
        )
        for case, c in configs.items()
    }
    states = {
        case: (
            "stepped by forward Euler at the samples (digital)"
            if c.digital
            else "integrated with the plant by RK4"
        )
        for case, c in configs.items()
    }
    shared = [
        f"Presets: Case 1 `{presets['sign']}` ({PRESET_TITLES.get(presets['sign'], '')}), "
        f"Case 2 `{presets['sat']}` ({PRESET_TITLES.get(presets['sat'], '')}). `--preset` "
        "names either member of a pair and its partner runs the other case: paper_case_1 "
        "with paper_case_2, paper_case_1_as_printed with paper_case_2_as_printed.",
        "β reading: " + "; ".join(beta_lines) + ".",
        f"Integration: fixed-step RK4, dt = {sign.dt:g} s"
        + ("" if sat.dt == sign.dt else f" (Case 2: {sat.dt:g} s)")
        + ".",
        f"Control period: {period['sign']}"
        + ("" if period["sat"] == period["sign"] else f" (Case 2: {period['sat']})")
        + f"; the proposed law's states are {states['sign']}.",
        f"Horizon: {sign.duration:g} s; metric window [{sign.window_start:g}, "
        f"{sign.duration:g}] s; {sign.n_steps:,} steps per run; "
        + (
            "every step recorded for the figures (the metrics use every step regardless)."
            if sign.record_stride == 1
            else f"every {sign.record_stride}th step recorded for the figures and the sliding "
            "times (the other metrics use every step)."
        ),
    ]
    rows = []
    for p in PARAMETERS:
        if p.name == "controller":
            a = b = "each of " + ", ".join(CONTROLLERS)
        else:
            a = _value_text(sign.get(p.name), p.null_meaning)
            b = _value_text(sat.get(p.name), p.null_meaning)
        rows.append((f"`{p.name}`", p.label, p.symbol, a, b, p.unit, p.equation))
    return [
        Bullets(tuple(shared)),
        Table(
            ("Parameter", "Meaning", "Symbol", "Case 1", "Case 2", "Unit", "Source"), tuple(rows)
        ),
    ]


def choices_blocks(configs: dict[str, SimulationConfig]) -> list[Block]:
    """The choices of docs/equations.md that change the numbers, with the values in force."""
    config = configs["sign"]
    a = config.antsmc
    beta = (
        f"tied to γ (Eq. 7): β = {a.effective_beta:.4g} for γ = {a.gamma:g}"
        if a.beta is None
        else f"as printed: β = {a.beta:g}, which Eq. (7) does not give for γ = {a.gamma:g}"
    )
    dead_zone = (
        "0, i.e. Eq. (31) without the dead zone of Eq. (43): Ψ̂ grows while s ≠ 0"
        if a.dead_zone == 0
        else f"{a.dead_zone:g} rad/s (Eq. 43)"
    )
    qd0 = _value_text(config.initial_qd)
    return [
        Bullets(
            (
                f"β: {beta}. The other reading is `--preset "
                f"{'paper_case_1_as_printed' if a.beta is None else 'paper_case_1'}`.",
                "Typos of Eq. (13), (15), (21) corrected: the proposed law cancels all four "
                "surface terms g0 sig(e)^γ + g1 e + g2 e³ + g3 sig(e')^β.",
                "Q⁺ = M: every controller applies τ = C(q, q')q' + G(q) + M(q) v with the nominal "
                "model; the friction and disturbance of Eq. (45) are unknown to them "
                f"(scale {config.disturbance.scale:g}).",
                f"One adaptive gain per joint, Ψ̂' = |s|/κ (Eq. 31); dead zone v = {dead_zone}; "
                f"Ψ̂(0) = {a.initial_gain:g}.",
                f"Initial rates θ'(0) = ({qd0}) rad/s (not stated in the paper), θ(0) = "
                f"({_value_text(config.initial_q)}) rad: e(0) = -0.5 rad and the proposed surface "
                "starts at s(0) = 0, with no reaching phase.",
                "Eq. (46): every joint tracks cos(t/(5π)) - 1.",
                "NTSMC as Feng, Yu & Man (2002): s = e + sig(e')^(l/q)/μ, with the term "
                "μ (q/l) sig(e')^(2-l/q).",
                "Not stated in the paper and chosen here: the integration method and step, the "
                "control period, the horizon, and the PUMA560 numbers (Armstrong, Khatib & Burdick "
                "1986 as in Corke's Robotics Toolbox). With sign() switching the error orders "
                "depend strongly on the step: rerun with `--dt` to see.",
            )
        )
    ]


def metrics_table(results: Results) -> Table:
    rows = []
    for case, runs in results.items():
        for name, run in runs.items():
            m = run.metrics
            rows.append(
                (
                    CASE_NAMES[case],
                    CONTROLLER_NAMES[name],
                    run.status_text(),
                    triple_text(m.max_abs_error, ".2e") if m.max_abs_error else "-",
                    triple_text(m.rms_error, ".2e") if m.rms_error else "-",
                    triple_text(m.peak_torque_initial, ".1f"),
                    triple_text(m.peak_torque, ".1f"),
                    f"{m.chattering:.3g}" if m.chattering is not None else "-",
                    f"{m.settle_time:.3f}" if m.settle_time is not None else "never",
                    triple_text(sliding_time(run), ".2f"),
                    triple_text(m.final_adaptive_gain, ".3g") if m.final_adaptive_gain else "-",
                )
            )
    return Table(
        (
            "Case",
            "Controller",
            "Status",
            "max |e| (rad)",
            "RMS e (rad)",
            "peak |τ| 0-0.5 s (N m)",
            "peak |τ| (N m)",
            "Chattering (N m/s)",
            "Settle (s)",
            "Sliding time (s)",
            "Final Ψ̂ (rad/s²)",
        ),
        tuple(rows),
    )


def ranking_table(robustness: Robustness, nominal: Sequence[ClaimOutcome]) -> Table:
    """The ranking claims over the Monte Carlo, one row each, beside the nominal verdict."""
    on_nominal = {o.claim.id: o.verdict for o in nominal}
    return Table(
        ("Claim", "Paper says", "Where", "Criterion", "Measured", "Nominal plant", "Verdict"),
        tuple(
            (
                f"`{o.ranking.id}`",
                o.ranking.claim.text,
                o.ranking.claim.source,
                o.criterion,
                o.measured,
                on_nominal.get(o.ranking.claim_id, "-"),
                f"**{o.verdict}**",
            )
            for o in robustness.outcomes
        ),
    )


def spread_table(robustness: Robustness) -> Table:
    """Median, p95 and worst of each metric per case and controller, and the diverged
    share, over the runs of the Monte Carlo."""
    summary = robustness.summary
    groups = [
        match.iloc[0]
        for case in CASE_NAMES
        for name in CONTROLLERS
        if not (match := summary[(summary["case"] == case) & (summary["controller"] == name)]).empty
    ]
    rows = tuple(
        (
            f"{label} ({unit})",
            CASE_NAMES[row["case"]],
            CONTROLLER_NAMES[row["controller"]],
            f"{row['runs']}",
            f"{100 * row['diverged_share']:.1f} %",
            *(_statistic(row[f"{metric}_{stat}"]) for stat in ("median", "p95", "worst")),
        )
        for metric, label, unit in ROBUSTNESS_COLUMNS
        for row in groups
    )
    return Table(("Metric", "Case", "Controller", "Runs", "Diverged", "Median", "p95", "Worst"),
                 rows)  # fmt: skip


def _statistic(value: float) -> str:
    return f"{value:.3g}" if math.isfinite(value) else "-"  # NaN: no run completed


def robustness_blocks(
    robustness: Robustness,
    nominal: Sequence[ClaimOutcome],
    images: Sequence[tuple[str, str]] = (),
) -> list[Block]:
    """The Monte Carlo section: what it is, the ranking verdicts, the spread, the plots."""
    blocks: list[Block] = [
        Heading(2, "Robustness: the ranking over a Monte Carlo of the plant"),
        Paragraph(
            f"Every controller in both cases on the same {robustness.plants} plants "
            f"({robustness.runs:,} runs, seed {robustness.seed}): {robustness.spread}, drawn "
            "per plant by `sims.study.sweep.monte_carlo_plants`, unknown to the controllers. Each "
            "claim of the paper that ranks the controllers by their metrics is checked on "
            "every plant with the criterion of its nominal claim above; it is reproduced "
            f"over the Monte Carlo when it holds on every plant. **{robustness.reproduced} of "
            f"{len(robustness.outcomes)}** do. The sliding-time, adaptive-gain and "
            "error-order claims are checked on the nominal plant only (the first two need "
            "time series the Monte Carlo does not keep)."
        ),
        ranking_table(robustness, nominal),
        Heading(3, "Spread of the metrics over the plants"),
        Paragraph("Over the runs that completed; per-joint metrics by each run's worst joint."),
        spread_table(robustness),
    ]
    for path, caption in images:
        blocks += [Heading(3, caption), Image(path, caption)]
    return blocks


def comparisons_table(outcomes: Sequence[ComparisonOutcome]) -> Table:
    return Table(
        (
            "Comparison",
            "Rival",
            "Test of the paper's claim",
            "Case",
            "Criterion",
            "Measured",
            "Verdict",
        ),
        tuple(
            (
                f"`{o.comparison.id}`",
                CONTROLLER_NAMES[o.comparison.rival],
                f"`{o.comparison.paper_claim}`",
                CASE_NAMES[o.comparison.case],
                "-" if o.comparison.claim is None else o.comparison.claim.criterion,
                o.measured,
                f"**{o.verdict}**",
            )
            for o in outcomes
        ),
    )


def comparisons_over_plants_table(
    robustness: Robustness, nominal: Sequence[ComparisonOutcome]
) -> Table:
    """The comparisons over the Monte Carlo, one row each, beside the nominal verdict."""
    on_nominal = {o.comparison.id: o.verdict for o in nominal}
    return Table(
        ("Comparison", "Criterion", "Measured", "Nominal plant", "Verdict"),
        tuple(
            (
                f"`mc-{o.comparison.id}`",
                "-"
                if o.comparison.claim is None
                else f"{o.comparison.claim.criterion}, on every plant",
                o.measured,
                on_nominal.get(o.comparison.id, "-"),
                f"**{o.verdict}**",
            )
            for o in robustness.comparisons
        ),
    )


def beyond_blocks(
    results: Results, rivals: Results, robustness: Robustness | None = None
) -> list[Block]:
    """The section "Beyond the paper": the paper's comparisons applied to the proposed law
    against each rival, nominal and over the Monte Carlo, and the rivals' metrics."""
    both = {case: {**results.get(case, {}), **runs} for case, runs in rivals.items()}
    outcomes = evaluate_comparisons(both)
    applicable = [o for o in outcomes if o.holds is not None]
    holding = sum(bool(o.holds) for o in applicable)
    names = sorted({name for runs in rivals.values() for name in runs}, key=RIVALS.index)
    who = " and ".join(f"{CONTROLLER_NAMES[name]} (`{name}`)" for name in names)
    unswitched = [CONTROLLER_NAMES[name] for name in names if not controller(name).switching]
    no_switching = (
        f" {' and '.join(unswitched)} has no switching: the case does not change it, and the "
        "comparison of Case 1 with Case 2 does not apply to it."
        if unswitched
        else ""
    )
    over_plants = (
        ""
        if robustness is None or not robustness.comparisons
        else f" Over the {robustness.plants} plants of the Monte Carlo, "
        f"**{sum(bool(o.holds) for o in robustness.comparisons)} of "
        f"{sum(o.holds is not None for o in robustness.comparisons)}** hold on every plant."
    )
    blocks: list[Block] = [
        Heading(2, "Beyond the paper"),
        Paragraph(
            "The paper compares its law with SMC and NTSMC only. Here each of its claims that "
            "rank the controllers (tracking error, chattering, initial torque, degradation "
            "from sign to sat, response time) is applied, with the same measurement and "
            f"criterion, to the proposed law against {who}, on the same configs"
            + ("" if robustness is None else " and the same plants")
            + ". These are not claims of the paper: a verdict says whether the comparison "
            f"holds. **{holding} of {len(applicable)}** hold on the nominal plant."
            f"{over_plants}{no_switching} Every verdict is computed from the runs."
        ),
        comparisons_table(outcomes),
    ]
    if robustness is not None and robustness.comparisons:
        blocks += [
            Heading(3, "Over the Monte Carlo"),
            Paragraph(
                "Each comparison checked on every plant (a plant on which a compared run "
                "diverged counts against it); the spread is of its metric."
            ),
            comparisons_over_plants_table(robustness, outcomes),
        ]
    blocks += [
        Heading(3, "Measured (the rivals)"),
        Paragraph("Per joint 1, 2, 3 where three values are given."),
        metrics_table(rivals),
    ]
    return blocks


def build_report(
    results: Results,
    images: Sequence[tuple[str, str]],
    *,
    presets: dict[str, str],
    command: str = "",
    robustness: Robustness | None = None,
    robustness_images: Sequence[tuple[str, str]] = (),
    rivals: Results | None = None,
) -> list[Block]:
    """The report as blocks. `images` and `robustness_images` are (relative path,
    caption) pairs; the robustness section appears when a Monte Carlo is given, the
    section "Beyond the paper" when the rivals' runs (`rivals`, case -> rival -> run) are."""
    configs = {case: next(iter(runs.values())).config for case, runs in results.items()}
    outcomes = evaluate_claims(results)
    reproduced = sum(o.reproduced for o in outcomes)
    blocks: list[Block] = [Heading(1, TITLE)]
    if command:
        blocks.append(Paragraph(f"Made by `{command}`."))
    over_plants = (
        ""
        if robustness is None
        else f" Over a Monte Carlo of {robustness.plants} plants, "
        f"**{robustness.reproduced} of {len(robustness.outcomes)}** of the claims that rank "
        "the controllers hold on every plant (see Robustness)."
    )
    blocks += [
        Paragraph(
            f"**{reproduced} of {len(outcomes)}** claims of the paper reproduced at "
            f"these settings on the nominal plant.{over_plants} Every verdict below is "
            "computed from the runs."
        ),
        Heading(2, "Claims"),
        claims_table(outcomes),
        Heading(3, "Definitions"),
        _definitions(),
        Heading(2, "Measured"),
        Paragraph("Per joint 1, 2, 3 where three values are given."),
        metrics_table(results),
        *([] if robustness is None else robustness_blocks(robustness, outcomes, robustness_images)),
        *([] if rivals is None else beyond_blocks(results, rivals, robustness)),
        Heading(2, "Settings"),
        *settings_blocks(configs, presets),
        Heading(2, "Choices that affect the result (docs/equations.md)"),
        *choices_blocks(configs),
        Heading(2, "Figures"),
    ]
    for path, caption in images:
        blocks += [Heading(3, caption), Image(path, caption)]
    return blocks


def write_report(
    out: Path,
    results: Results,
    images: Sequence[tuple[str, str]],
    *,
    presets: dict[str, str],
    command: str = "",
    robustness: Robustness | None = None,
    robustness_images: Sequence[tuple[str, str]] = (),
    rivals: Results | None = None,
) -> list[Path]:
    """Write `report.md` and `report.html` into `out`. `images` are (path relative to
    `out`, caption) pairs, shown in order; see `build_report`. Returns the two paths."""
    blocks = build_report(results, images, presets=presets, command=command,
                          robustness=robustness, robustness_images=robustness_images,
                          rivals=rivals)  # fmt: skip
    markdown, page = out / "report.md", out / "report.html"
    markdown.write_text(to_markdown(blocks), encoding="utf-8")
    page.write_text(to_html(blocks, TITLE), encoding="utf-8")
    return [markdown, page]
