"""The paper's Section IV claims, checked against runs, and the report that states them.

Each claim is data (`Claim`): what the paper says, the criterion that tests it, a
predicate over the results of both cases and a formatter of the measured values. The
verdicts in `report.md` / `report.html` are computed from the runs every time; nothing
in the table is written by hand.

What "on the order of 10^k rad" means is defined once, in `order_range`; the other
thresholds a criterion needs are the named constants below. The report states them.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from .parameters import PARAMETERS
from .presets import PRESET_TITLES
from .result import OK, SimulationResult

Results = dict[str, dict[str, SimulationResult]]  # case -> controller -> result
CASE_NAMES = {"sign": "Case 1 (sign)", "sat": "Case 2 (sat)", "both": "Cases 1 and 2"}
OTHERS = ("smc", "ntsmc")

# "On the order of 10^k" means within one decade either side of 10^k, upper end open:
# [10^(k-1), 10^(k+1)). A span "10^a ~ 10^b" is the union of its orders.
ORDER_HALF_WIDTH = 1  # decades
SIGNIFICANT_FACTOR = 10.0  # "significantly less": at most a tenth
SLIDING_TOLERANCE = 1e-2  # |s| below this counts as on the surface (rad/s; NTSMC: rad)
GAIN_LEVEL_SPAN = 0.25  # "reaches a constant": over the last quarter of the horizon...
GAIN_LEVEL_TOLERANCE = 0.01  # ...each gain grows by at most 1 % of its final value


def order_range(*exponents: int) -> tuple[float, float]:
    """The [low, high) range of "on the order of 10^k" for k in exponents (their union)."""
    return (10.0 ** (min(exponents) - ORDER_HALF_WIDTH),
            10.0 ** (max(exponents) + ORDER_HALF_WIDTH))


def order_text(*exponents: int) -> str:
    """`order_text(-4, -5)` -> "10^-4 ~ 10^-5", as the paper writes it."""
    return " ~ ".join(f"10^{k}" for k in sorted(set(exponents), reverse=True))


class MissingValueError(Exception):
    """A value a claim needs does not exist (the run diverged or never reached the window)."""


@dataclass(frozen=True)
class Claim:
    """One statement of the paper, testable on the runs.

    Attributes:
        id: short stable name, e.g. "c1-proposed-error-order".
        text: what the paper says (quoted or closely paraphrased).
        source: where it says it, e.g. "Sec. IV, Fig. 4".
        case: "sign", "sat" or "both".
        criterion: how the claim is tested, in words.
        holds: True when the results satisfy the criterion; may raise MissingValueError.
        measured: the numbers the verdict rests on, as text; may raise MissingValueError.
    """

    id: str
    text: str
    source: str
    case: str
    criterion: str
    holds: Callable[[Results], bool]
    measured: Callable[[Results], str]


@dataclass(frozen=True)
class ClaimOutcome:
    claim: Claim
    measured: str
    reproduced: bool

    @property
    def verdict(self) -> str:
        return "reproduced" if self.reproduced else "not reproduced"


def evaluate_claims(results: Results, claims: Sequence[Claim] | None = None) -> list[ClaimOutcome]:
    """Every claim's measured values and verdict. A claim whose values do not exist
    (a diverged run) is not reproduced, and its measured text says why."""
    outcomes = []
    for claim in CLAIMS if claims is None else claims:
        try:
            measured, holds = claim.measured(results), bool(claim.holds(results))
            outcomes.append(ClaimOutcome(claim, measured, holds))
        except MissingValueError as reason:
            outcomes.append(ClaimOutcome(claim, str(reason), False))
    return outcomes


# Measurements the claims use.
def _run(results: Results, case: str, name: str) -> SimulationResult:
    try:
        return results[case][name]
    except KeyError:
        raise MissingValueError(f"no {CONTROLLER_NAMES[name]} run for {CASE_NAMES[case]}") from None


def _metric(results: Results, case: str, name: str, field: str):
    run = _run(results, case, name)
    value = getattr(run.metrics, field)
    if value is None:
        raise MissingValueError(f"{CONTROLLER_NAMES[name]}, {CASE_NAMES[case]}: "
                                f"{run.status_text()}, no {field.replace('_', ' ')}")
    return value


def _max_error(results: Results, case: str, name: str) -> tuple[float, ...]:
    return _metric(results, case, name, "max_abs_error")


def _settle_time(results: Results, case: str, name: str) -> float:
    """Metrics' settle time; never settling (or diverging) counts as infinitely slow."""
    run = _run(results, case, name)
    return math.inf if run.metrics.settle_time is None else run.metrics.settle_time


def sliding_time(result: SimulationResult, tolerance: float = SLIDING_TOLERANCE
                 ) -> tuple[float, ...]:
    """Per joint, the first recorded time after which |s| stays below `tolerance`; inf
    ("never") if |s| reaches it inside the metric window or the run did not complete."""
    if result.status != OK:
        return (math.inf,) * 3
    above = np.abs(result.sliding_variable) >= tolerance
    window_start = result.config.window_start
    times = []
    for joint in range(3):
        indices = np.flatnonzero(above[:, joint])
        if indices.size == 0:
            times.append(0.0)
        elif result.time[indices[-1]] >= window_start:
            times.append(math.inf)
        else:
            times.append(float(result.time[indices[-1] + 1]))
    return tuple(times)


def gain_growth(result: SimulationResult, span: float = GAIN_LEVEL_SPAN) -> tuple[float, ...]:
    """Per joint, how much the adaptive gain grew over the last `span` of the horizon,
    as a fraction of its final value."""
    gain = result.adaptive_gain
    if gain is None or result.status != OK:
        raise MissingValueError(f"{CONTROLLER_NAMES[result.controller]}: "
                                f"{result.status_text()}, no adaptive gain")
    start = np.searchsorted(result.time, result.time[-1] * (1.0 - span))
    final = gain[-1]
    growth = (final - gain[start]) / np.where(final != 0.0, np.abs(final), 1.0)
    return tuple(float(g) for g in growth)


def _triple(values: Sequence[float], fmt: str = ".1e") -> str:
    return ", ".join("never" if math.isinf(v) else f"{v:{fmt}}" for v in values)


def _with_unit(values: Sequence[float], unit: str, fmt: str) -> str:
    """Values and their unit; no unit after values that are all "never"."""
    text = _triple(values, fmt)
    return text if not unit or all(math.isinf(v) for v in values) else f"{text} {unit}"


def _per_controller(results: Results, case: str, names: Sequence[str], value, unit: str,
                    fmt: str = ".1e") -> str:
    return "; ".join(f"{CONTROLLER_NAMES[name]} {_with_unit(value(results, case, name), unit, fmt)}"
                     for name in names)


# Claim builders: one per kind of statement.
def _error_order_claim(id: str, case: str, names: Sequence[str], exponents: tuple[int, ...],
                       text: str, source: str) -> Claim:
    low, high = order_range(*exponents)
    who = " and ".join(CONTROLLER_NAMES[name] for name in names)

    def holds(results: Results) -> bool:
        return all(low <= v < high for name in names for v in _max_error(results, case, name))

    return Claim(
        id, text, source, case,
        f"max |e| of every joint of {who} in [{low:.0e}, {high:.0e}) rad "
        f"(order {order_text(*exponents)})",
        holds,
        lambda results: _per_controller(results, case, names, _max_error, "rad"),
    )


def _smallest_error_claim(id: str, case: str, text: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _max_error(results, case, "antsmc")
        return all(proposed[j] < min(_max_error(results, case, name)[j] for name in OTHERS)
                   for j in range(3))

    return Claim(
        id, text, source, case,
        "on every joint, max |e| of the proposed law below both others'",
        holds,
        lambda results: _per_controller(results, case, CONTROLLERS, _max_error, "rad"),
    )


def _chattering(results: Results, case: str, name: str) -> float:
    return _metric(results, case, name, "chattering")


def _chattering_text(results: Results, case: str) -> str:
    return "; ".join(f"{CONTROLLER_NAMES[name]} {_chattering(results, case, name):.2g}"
                     for name in CONTROLLERS) + " N m/s"


def _chattering_claim(id: str, case: str, factor: float, text: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _chattering(results, case, "antsmc")
        return all(factor * proposed <= _chattering(results, case, name) for name in OTHERS)

    criterion = ("chattering index of the proposed law at most 1/"
                 f"{factor:g} of both others'" if factor != 1.0
                 else "chattering index of the proposed law the lowest of the three")
    return Claim(id, text, source, case, criterion, holds,
                 lambda results: _chattering_text(results, case))


def _worst_error(results: Results, case: str, name: str) -> float:
    return max(_max_error(results, case, name))


def _degradation(results: Results, name: str) -> float:
    return _worst_error(results, "sat", name) / _worst_error(results, "sign", name)


def _degradation_claim() -> Claim:
    def holds(results: Results) -> bool:
        proposed = _degradation(results, "antsmc")
        return all(proposed < _degradation(results, name) for name in OTHERS)

    return Claim(
        "c2-smallest-degradation",
        "The degradation of the tracking accuracy of the proposed method (sat vs sign) "
        "is the smallest among the three controllers.",
        "Sec. IV, Figs. 6-8", "both",
        "ratio of worst-joint max |e|, Case 2 over Case 1, smallest for the proposed law",
        holds,
        lambda results: "; ".join(f"{CONTROLLER_NAMES[name]} x{_degradation(results, name):.3g}"
                                  for name in CONTROLLERS),
    )


def _initial_torque(results: Results, case: str, name: str) -> tuple[float, ...]:
    return _metric(results, case, name, "peak_torque_initial")


def _initial_torque_claim(id: str, case: str, text: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _initial_torque(results, case, "antsmc")
        return all(proposed[j] < min(_initial_torque(results, case, name)[j] for name in OTHERS)
                   for j in range(3))

    return Claim(
        id, text, source, case,
        "on every joint, peak |τ| over the first 0.5 s of the proposed law below both others'",
        holds,
        lambda results: _per_controller(results, case, CONTROLLERS, _initial_torque, "N m",
                                        ".0f"),
    )


def _sliding(results: Results, case: str, name: str) -> tuple[float, ...]:
    return sliding_time(_run(results, case, name))


def _sliding_claim(id: str, case: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _sliding(results, case, "antsmc")
        return all(proposed[j] < min(_sliding(results, case, name)[j] for name in OTHERS)
                   for j in range(3))

    return Claim(
        id,
        "The proposed NTSM surface allows a faster finite-time convergence than the SMC and "
        "NTSM surfaces.",
        source, case,
        f"on every joint, |s| stays below {SLIDING_TOLERANCE:g} (each surface in its own "
        "unit) from an earlier time for the proposed law than for both others",
        holds,
        lambda results: _per_controller(results, case, CONTROLLERS, _sliding, "s", ".2f"),
    )


def _response_claim(id: str, case: str) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _settle_time(results, case, "antsmc")
        return all(proposed < _settle_time(results, case, name) for name in OTHERS)

    return Claim(
        id,
        "The proposed controller has the fastest response speed of the three.",
        "Sec. V", case,
        "time after which max |e| stays below 1e-3 rad shortest for the proposed law",
        holds,
        lambda results: "; ".join(
            f"{CONTROLLER_NAMES[name]} "
            f"{_with_unit([_settle_time(results, case, name)], 's', '.2f')}"
            for name in CONTROLLERS),
    )


def _final_gain(results: Results, case: str) -> tuple[float, ...]:
    return _metric(results, case, "antsmc", "final_adaptive_gain")


def _gain_finite_claim(id: str, case: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        gain = _run(results, case, "antsmc").adaptive_gain
        return (gain is not None and bool(np.all(np.isfinite(gain)))
                and all(math.isfinite(v) for v in _final_gain(results, case)))

    return Claim(
        id, "The estimated parameter Ψ̂ stays finite.", source, case,
        "every sample of the adaptive gain finite and the run complete",
        holds,
        lambda results: f"final Ψ̂ {_triple(_final_gain(results, case), '.3g')} rad/s²",
    )


def _gain_constant_claim(id: str, case: str, source: str) -> Claim:
    def growth(results: Results) -> tuple[float, ...]:
        return gain_growth(_run(results, case, "antsmc"))

    def measured(results: Results) -> str:
        run = _run(results, case, "antsmc")
        span = GAIN_LEVEL_SPAN * run.config.duration
        return (f"grew {_triple([100 * g for g in growth(results)], '.2g')} % over the last "
                f"{span:g} s")

    return Claim(
        id,
        "The estimated parameter will reach a constant when the states converge to the "
        "sliding surface.",
        source, case,
        f"each joint's Ψ̂ grows by at most {100 * GAIN_LEVEL_TOLERANCE:g} % of its final "
        f"value over the last {100 * GAIN_LEVEL_SPAN:g} % of the horizon",
        lambda results: all(g <= GAIN_LEVEL_TOLERANCE for g in growth(results)),
        measured,
    )


CLAIMS: tuple[Claim, ...] = (
    # Case 1.
    _error_order_claim(
        "c1-proposed-error-order", "sign", ("antsmc",), (-6,),
        "The tracking errors of the proposed controller are on the order of 10^-6 rad.",
        "Sec. IV, Fig. 4"),
    _error_order_claim(
        "c1-others-error-order", "sign", OTHERS, (-4, -5),
        "The tracking errors of the other control methods are on the order of "
        "10^-4 ~ 10^-5 rad.", "Sec. IV, Fig. 4"),
    _smallest_error_claim(
        "c1-proposed-error-smallest", "sign",
        "The tracking errors of the proposed controller are smaller than those of the "
        "other control methods.", "Sec. IV, Fig. 4"),
    _chattering_claim(
        "c1-chattering", "sign", SIGNIFICANT_FACTOR,
        "The chattering of the proposed NTSM surface and control law is significantly less "
        "than that of the other control methods.", "Sec. IV, Fig. 5"),
    _sliding_claim("c1-sliding-faster", "sign", "Sec. IV, Fig. 9"),
    _response_claim("c1-fastest-response", "sign"),
    _gain_finite_claim("c1-gain-finite", "sign", "Sec. IV, Fig. 11"),
    _gain_constant_claim("c1-gain-constant", "sign", "Sec. IV, Fig. 11"),
    # Case 2.
    _error_order_claim(
        "c2-proposed-error-order", "sat", ("antsmc",), (-6,),
        "The tracking errors of the proposed controller are on the order of 10^-6 rad.",
        "Sec. IV, Fig. 7"),
    _error_order_claim(
        "c2-others-error-order", "sat", OTHERS, (-3,),
        "The tracking errors of the other control methods are worse, on the order of "
        "10^-3 rad.", "Sec. IV, Fig. 7"),
    _smallest_error_claim(
        "c2-proposed-error-smallest", "sat",
        "The tracking errors of the proposed controller are smaller than those of the "
        "other control methods.", "Sec. IV, Fig. 7"),
    _degradation_claim(),
    _initial_torque_claim(
        "c2-initial-torque", "sat",
        "The initial control input of the proposed method is of an affordable magnitude, "
        "while those of the other methods are too high.", "Sec. IV, Fig. 8"),
    _chattering_claim(
        "c2-weakest-chattering", "sat", 1.0,
        "The proposed controller shows the weakest chattering behaviour of the three.",
        "Sec. V"),
    _sliding_claim("c2-sliding-faster", "sat", "Sec. IV, Fig. 10"),
    _response_claim("c2-fastest-response", "sat"),
    _gain_finite_claim("c2-gain-finite", "sat", "Sec. IV, Fig. 12"),
    _gain_constant_claim("c2-gain-constant", "sat", "Sec. IV, Fig. 12"),
)


# A tiny document model, rendered to both Markdown and HTML so the twins cannot drift.
@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Bullets:
    items: tuple[str, ...]


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class Image:
    path: str  # relative to the report
    alt: str


Block = Heading | Paragraph | Bullets | Table | Image
# Inline markup in block text: `code` and **bold**, nothing else.
_INLINE = re.compile(r"(`[^`]+`|\*\*[^*]+\*\*)")


def to_markdown(blocks: Sequence[Block]) -> str:
    parts = []
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"{'#' * block.level} {block.text}")
        elif isinstance(block, Paragraph):
            parts.append(block.text)
        elif isinstance(block, Bullets):
            parts.append("\n".join(f"- {item}" for item in block.items))
        elif isinstance(block, Table):
            def row(cells):
                return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

            lines = [row(block.header), "|" + "---|" * len(block.header)]
            lines += [row(r) for r in block.rows]
            parts.append("\n".join(lines))
        else:
            parts.append(f"![{block.alt}]({block.path})")
    return "\n\n".join(parts) + "\n"


def _inline_html(text: str) -> str:
    out = []
    for piece in _INLINE.split(text):
        if piece.startswith("`") and piece.endswith("`") and len(piece) > 1:
            out.append(f"<code>{html.escape(piece[1:-1])}</code>")
        elif piece.startswith("**") and piece.endswith("**") and len(piece) > 3:
            inner = piece[2:-2]
            css = {"reproduced": "yes", "not reproduced": "no"}.get(inner, "")
            out.append(f'<strong class="{css}">{html.escape(inner)}</strong>' if css
                       else f"<strong>{html.escape(inner)}</strong>")
        else:
            out.append(html.escape(piece))
    return "".join(out)


_STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}
th,td{border:1px solid #ccc;padding:0.3em 0.5em;text-align:left;vertical-align:top}
th{background:#f3f3f3}code{background:#f3f3f3;padding:0 0.2em}img{max-width:100%;
border:1px solid #eee}.yes{color:#1a7f37}.no{color:#c62828}"""


def to_html(blocks: Sequence[Block], title: str) -> str:
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
             f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>"]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{_inline_html(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append(f"<p>{_inline_html(block.text)}</p>")
        elif isinstance(block, Bullets):
            items = "".join(f"<li>{_inline_html(item)}</li>" for item in block.items)
            parts.append(f"<ul>{items}</ul>")
        elif isinstance(block, Table):
            head = "".join(f"<th>{_inline_html(c)}</th>" for c in block.header)
            body = "".join("<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in r) + "</tr>"
                           for r in block.rows)
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        else:
            parts.append(f'<figure><img src="{html.escape(block.path)}" '
                         f'alt="{html.escape(block.alt)}"></figure>')
    parts.append("</body>\n</html>\n")
    return "\n".join(parts)


# The report.
TITLE = "Vo & Kang (2018), Section IV: figures and claims reproduced"


def claims_table(outcomes: Sequence[ClaimOutcome]) -> Table:
    return Table(
        ("Claim", "Paper says", "Where", "Criterion", "Measured", "Verdict"),
        tuple((f"`{o.claim.id}`", o.claim.text, o.claim.source, o.claim.criterion,
               o.measured, f"**{o.verdict}**") for o in outcomes),
    )


def _definitions() -> Bullets:
    return Bullets((
        f"On the order of 10^k rad: max |e| over the metric window in [10^(k-{ORDER_HALF_WIDTH}), "
        f"10^(k+{ORDER_HALF_WIDTH})), e.g. 10^-6 is [{order_range(-6)[0]:.0e}, "
        f"{order_range(-6)[1]:.0e}); a span 10^-4 ~ 10^-5 is the union, "
        f"[{order_range(-4, -5)[0]:.0e}, {order_range(-4, -5)[1]:.0e}). The ranges of "
        "neighbouring orders overlap; that is what \"on the order of\" allows.",
        "max |e|: per joint, over the metric window [window_start, horizon], accumulated at "
        "every integration step (`sims.metrics`).",
        "Chattering index: mean over joints of the total variation of τ over the metric "
        f"window, divided by its length (N m/s). \"Significantly less\": at most "
        f"1/{SIGNIFICANT_FACTOR:g}.",
        "Peak initial torque: max |τ| over the first 0.5 s, per joint.",
        f"Sliding time: first recorded time after which |s| stays below {SLIDING_TOLERANCE:g}; "
        "the proposed and SMC surfaces are in rad/s, the NTSMC surface in rad, as the paper "
        "overlays them in one plot. \"never\": |s| reaches it inside the metric window.",
        "Settle time: first time after which max_i |e_i| stays below 1e-3 rad.",
        f"Constant adaptive gain: growth over the last {100 * GAIN_LEVEL_SPAN:g} % of the "
        f"horizon at most {100 * GAIN_LEVEL_TOLERANCE:g} % of the final value.",
    ))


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
    readings = {case: (f"tied to γ by Eq. (7), β = 2γ/(1+γ) = {c.antsmc.effective_beta:.4g}"
                       if c.antsmc.beta is None
                       else f"set freely (as printed in Sec. IV), β = {c.antsmc.beta:g}")
                for case, c in configs.items()}
    beta_lines = ([readings["sign"]] if readings["sign"] == readings["sat"]
                  else [f"{CASE_NAMES[case]}: {text}" for case, text in readings.items()])
    period = {case: ("every integration step (= dt)" if c.control_period is None
                     else f"{c.control_period:g} s, torque held between samples")
              for case, c in configs.items()}
    states = {case: ("stepped by forward Euler at the samples (digital)" if c.digital
                     else "integrated with the plant by RK4") for case, c in configs.items()}
    shared = [
        f"Presets: Case 1 `{presets['sign']}` ({PRESET_TITLES.get(presets['sign'], '')}), "
        f"Case 2 `{presets['sat']}` ({PRESET_TITLES.get(presets['sat'], '')}). `--preset` "
        "names either member of a pair and its partner runs the other case: paper_case_1 "
        "with paper_case_2, paper_case_1_as_printed with paper_case_2_as_printed.",
        "β reading: " + "; ".join(beta_lines) + ".",
        f"Integration: fixed-step RK4, dt = {sign.dt:g} s"
        + ("" if sat.dt == sign.dt else f" (Case 2: {sat.dt:g} s)") + ".",
        f"Control period: {period['sign']}"
        + ("" if period["sat"] == period["sign"] else f" (Case 2: {period['sat']})")
        + f"; the proposed law's states are {states['sign']}.",
        f"Horizon: {sign.duration:g} s; metric window [{sign.window_start:g}, "
        f"{sign.duration:g}] s; {sign.n_steps:,} steps per run; "
        + ("every step recorded for the figures (the metrics use every step regardless)."
           if sign.record_stride == 1 else
           f"every {sign.record_stride}th step recorded for the figures and the sliding "
           "times (the other metrics use every step)."),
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
        Table(("Parameter", "Meaning", "Symbol", "Case 1", "Case 2", "Unit", "Source"),
              tuple(rows)),
    ]


def errata_blocks(configs: dict[str, SimulationConfig]) -> list[Block]:
    """The choices of ERRATA.md that change the numbers, with the values in force."""
    config = configs["sign"]
    a = config.antsmc
    beta = (f"tied to γ (Eq. 7): β = {a.effective_beta:.4g} for γ = {a.gamma:g}"
            if a.beta is None
            else f"as printed: β = {a.beta:g}, which Eq. (7) does not give for γ = {a.gamma:g}")
    dead_zone = ("0, i.e. Eq. (31) without the dead zone of Eq. (43): Ψ̂ grows while s ≠ 0"
                 if a.dead_zone == 0 else f"{a.dead_zone:g} rad/s (Eq. 43)")
    qd0 = _value_text(config.initial_qd)
    return [Bullets((
        f"β: {beta}. The other reading is `--preset "
        f"{'paper_case_1_as_printed' if a.beta is None else 'paper_case_1'}`.",
        "Typos of Eq. (13), (15), (21) corrected: the proposed law cancels all four surface "
        "terms g0 sig(e)^γ + g1 e + g2 e³ + g3 sig(e')^β.",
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
        "1986 as in Corke's Robotics Toolbox). With sign() switching the error orders depend "
        "strongly on the step: rerun with `--dt` to see.",
    ))]


def metrics_table(results: Results) -> Table:
    rows = []
    for case, runs in results.items():
        for name, run in runs.items():
            m = run.metrics
            rows.append((
                CASE_NAMES[case], CONTROLLER_NAMES[name], run.status_text(),
                _triple(m.max_abs_error, ".2e") if m.max_abs_error else "-",
                _triple(m.rms_error, ".2e") if m.rms_error else "-",
                _triple(m.peak_torque_initial, ".1f"),
                _triple(m.peak_torque, ".1f"),
                f"{m.chattering:.3g}" if m.chattering is not None else "-",
                f"{m.settle_time:.3f}" if m.settle_time is not None else "never",
                _triple(sliding_time(run), ".2f"),
                _triple(m.final_adaptive_gain, ".3g") if m.final_adaptive_gain else "-",
            ))
    return Table(("Case", "Controller", "Status", "max |e| (rad)", "RMS e (rad)",
                  "peak |τ| 0-0.5 s (N m)", "peak |τ| (N m)", "Chattering (N m/s)",
                  "Settle (s)", "Sliding time (s)", "Final Ψ̂ (rad/s²)"), tuple(rows))


def build_report(results: Results, images: Sequence[tuple[str, str]], *,
                 presets: dict[str, str], command: str = "") -> list[Block]:
    """The report as blocks. `images` are (relative path, caption) pairs."""
    configs = {case: next(iter(runs.values())).config for case, runs in results.items()}
    outcomes = evaluate_claims(results)
    reproduced = sum(o.reproduced for o in outcomes)
    blocks: list[Block] = [Heading(1, TITLE)]
    if command:
        blocks.append(Paragraph(f"Made by `{command}`."))
    blocks += [
        Paragraph(f"**{reproduced} of {len(outcomes)}** claims of the paper reproduced at "
                  "these settings. Every verdict below is computed from the runs."),
        Heading(2, "Claims"),
        claims_table(outcomes),
        Heading(3, "Definitions"),
        _definitions(),
        Heading(2, "Measured"),
        Paragraph("Per joint 1, 2, 3 where three values are given."),
        metrics_table(results),
        Heading(2, "Settings"),
        *settings_blocks(configs, presets),
        Heading(2, "Choices from ERRATA.md that affect the result"),
        *errata_blocks(configs),
        Heading(2, "Figures"),
    ]
    for path, caption in images:
        blocks += [Heading(3, caption), Image(path, caption)]
    return blocks


def write_report(out: Path, results: Results, images: Sequence[tuple[str, str]], *,
                 presets: dict[str, str], command: str = "") -> list[Path]:
    """Write `report.md` and `report.html` into `out`. `images` are (path relative to
    `out`, caption) pairs, shown in order. Returns the two paths."""
    blocks = build_report(results, images, presets=presets, command=command)
    markdown, page = out / "report.md", out / "report.html"
    markdown.write_text(to_markdown(blocks), encoding="utf-8")
    page.write_text(to_html(blocks, TITLE), encoding="utf-8")
    return [markdown, page]
