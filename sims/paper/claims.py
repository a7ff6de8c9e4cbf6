"""The paper's Section IV claims, each checked against the runs of both cases.

Each claim is data (`Claim`): what the paper says, the criterion that tests it, a
predicate over the results of both cases and a formatter of the measured values. The
verdicts are computed from the runs every time; nothing is written by hand. Each claim
also names the plot and the span of time that show it (`series`, `log_scale`, `span`)
and, for the error orders, the orders stated (`orders`), so a UI can show the claim and
draw the paper's levels (`stated_error_orders`).

What "on the order of 10^k rad" means is defined once, in `order_range`; the other
thresholds a criterion needs are the named constants below. The report states them.

The results are `Results`, case -> controller -> run: `sims.paper.runs.run_cases` for the
report (`sims.paper.report`), a tab's runs of both cases for the dashboard's Paper tab
(`app.panels.paper`), each plant's runs of a Monte Carlo for the ranking verdicts
(`sims.paper.robustness`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from sims.config import CONTROLLER_NAMES, SimulationConfig
from sims.controllers import CASES, OTHERS, PROPOSED, RIVALS, controller
from sims.metrics import INITIAL_PERIOD
from sims.result import OK, SimulationResult

Results = dict[str, dict[str, SimulationResult]]  # case -> controller -> result
CASE_NAMES = {
    **{case.name: case.short_title for case in CASES},
    "both": "Cases " + " and ".join(str(case.number) for case in CASES),
}

# "On the order of 10^k" means within one decade either side of 10^k, upper end open:
# [10^(k-1), 10^(k+1)). A span "10^a ~ 10^b" is the union of its orders.
ORDER_HALF_WIDTH = 1  # decades
SIGNIFICANT_FACTOR = 10.0  # "significantly less": at most a tenth
SLIDING_TOLERANCE = 1e-2  # |s| below this counts as on the surface (rad/s; NTSMC: rad)
GAIN_LEVEL_SPAN = 0.25  # "reaches a constant": over the last quarter of the horizon...
GAIN_LEVEL_TOLERANCE = 0.01  # ...each gain grows by at most 1 % of its final value


def order_range(*exponents: int) -> tuple[float, float]:
    """The [low, high) range of "on the order of 10^k" for k in exponents (their union)."""
    return (
        10.0 ** (min(exponents) - ORDER_HALF_WIDTH),
        10.0 ** (max(exponents) + ORDER_HALF_WIDTH),
    )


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
        series: the `SimulationResult` series whose plot shows the claim ("tracking_error",
            "torque", "sliding_variable" or "adaptive_gain").
        log_scale: the plot is read as log10 |series| (the error orders).
        span: the stretch of time the claim is about (see `SPANS`, `span_range`).
        orders: the orders of magnitude 10^k the paper states for `orders_of` (error-order
            claims), e.g. (-4, -5); empty for the others.
        orders_of: the controllers those orders are stated for.
    """

    id: str
    text: str
    source: str
    case: str
    criterion: str
    holds: Callable[[Results], bool]
    measured: Callable[[Results], str]
    series: str = "tracking_error"
    log_scale: bool = False
    span: str = "run"
    orders: tuple[int, ...] = ()
    orders_of: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.span not in SPANS:
            raise ValueError(f"claim {self.id}: span {self.span!r} is not one of {SPANS}")


# What `Claim.span` names: the whole run, the metric window [window_start, T], the
# first INITIAL_PERIOD s (the initial torque), the approach before the window, and the
# last GAIN_LEVEL_SPAN of the horizon (where the adaptive gain should level off).
SPANS = ("run", "window", "initial", "approach", "end")


def span_range(span: str, config: SimulationConfig) -> tuple[float, float] | None:
    """The [start, end] time (s) of a claim's span under `config`; None for the whole run."""
    ranges = {
        "run": None,
        "window": (config.window_start, config.duration),
        "initial": (0.0, min(INITIAL_PERIOD, config.duration)),
        "approach": (0.0, config.window_start),
        "end": ((1.0 - GAIN_LEVEL_SPAN) * config.duration, config.duration),
    }
    return ranges[span]


def stated_error_orders(case: str) -> list[tuple[tuple[str, ...], int]]:
    """The error orders the paper states for a case: (controllers, exponent k of 10^k),
    one entry per order, in the order of `CLAIMS`."""
    return [(claim.orders_of, k) for claim in CLAIMS if claim.case == case for k in claim.orders]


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
        raise MissingValueError(
            f"{CONTROLLER_NAMES[name]}, {CASE_NAMES[case]}: "
            f"{run.status_text()}, no {field.replace('_', ' ')}"
        )
    return value


def _max_error(results: Results, case: str, name: str) -> tuple[float, ...]:
    return _metric(results, case, name, "max_abs_error")


def _settle_time(results: Results, case: str, name: str) -> float:
    """Metrics' settle time; never settling (or diverging) counts as infinitely slow."""
    run = _run(results, case, name)
    return math.inf if run.metrics.settle_time is None else run.metrics.settle_time


def sliding_time(
    result: SimulationResult, tolerance: float = SLIDING_TOLERANCE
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
        raise MissingValueError(
            f"{CONTROLLER_NAMES[result.controller]}: {result.status_text()}, no adaptive gain"
        )
    start = np.searchsorted(result.time, result.time[-1] * (1.0 - span))
    final = gain[-1]
    growth = (final - gain[start]) / np.where(final != 0.0, np.abs(final), 1.0)
    return tuple(float(g) for g in growth)


def triple_text(values: Sequence[float], fmt: str = ".1e") -> str:
    return ", ".join("never" if math.isinf(v) else f"{v:{fmt}}" for v in values)


def _with_unit(values: Sequence[float], unit: str, fmt: str) -> str:
    """Values and their unit; no unit after values that are all "never"."""
    text = triple_text(values, fmt)
    return text if not unit or all(math.isinf(v) for v in values) else f"{text} {unit}"


def _per_controller(
    results: Results, case: str, names: Sequence[str], value, unit: str, fmt: str = ".1e"
) -> str:
    return "; ".join(
        f"{CONTROLLER_NAMES[name]} {_with_unit(value(results, case, name), unit, fmt)}"
        for name in names
    )


# Claim builders: one per kind of statement.
def _error_order_claim(
    id: str, case: str, names: Sequence[str], exponents: tuple[int, ...], text: str, source: str
) -> Claim:
    low, high = order_range(*exponents)
    who = " and ".join(CONTROLLER_NAMES[name] for name in names)

    def holds(results: Results) -> bool:
        return all(low <= v < high for name in names for v in _max_error(results, case, name))

    return Claim(
        id,
        text,
        source,
        case,
        f"max |e| of every joint of {who} in [{low:.0e}, {high:.0e}) rad "
        f"(order {order_text(*exponents)})",
        holds,
        lambda results: _per_controller(results, case, names, _max_error, "rad"),
        log_scale=True,
        span="window",
        orders=exponents,
        orders_of=tuple(names),
    )


def _names(others: Sequence[str]) -> str:
    return " and ".join(CONTROLLER_NAMES[name] for name in others)


def _whose(others: Sequence[str]) -> str:
    """ "both others'" for the paper's two comparisons, else e.g. "Super-twisting's"."""
    return "both others'" if tuple(others) == OTHERS else f"{_names(others)}'s"


def _compared(others: Sequence[str]) -> tuple[str, ...]:
    """The proposed law and those it is compared with, in the order measured texts list them."""
    return (PROPOSED, *others)


def _lowest_on_every_joint_claim(
    id: str,
    case: str,
    text: str,
    source: str,
    criterion: str,
    measure,
    unit: str,
    fmt: str,
    others: Sequence[str] = OTHERS,
    **view,
) -> Claim:
    """The proposed law's `measure` (a per-joint triple) is below every one of `others`' on
    every joint."""

    def holds(results: Results) -> bool:
        proposed = measure(results, case, PROPOSED)
        return all(
            proposed[j] < min(measure(results, case, name)[j] for name in others) for j in range(3)
        )

    return Claim(
        id,
        text,
        source,
        case,
        criterion,
        holds,
        lambda results: _per_controller(results, case, _compared(others), measure, unit, fmt),
        **view,
    )


def _smallest_error_claim(
    id: str, case: str, text: str, source: str, others: Sequence[str] = OTHERS
) -> Claim:
    criterion = f"on every joint, max |e| of the proposed law below {_whose(others)}"
    return _lowest_on_every_joint_claim(id, case, text, source, criterion, _max_error, "rad",
                                        ".1e", others, log_scale=True, span="window")  # fmt: skip


def _chattering(results: Results, case: str, name: str) -> float:
    return _metric(results, case, name, "chattering")


def _chattering_text(results: Results, case: str, names: Sequence[str]) -> str:
    return (
        "; ".join(
            f"{CONTROLLER_NAMES[name]} {_chattering(results, case, name):.2g}" for name in names
        )
        + " N m/s"
    )


def _chattering_claim(
    id: str, case: str, factor: float, text: str, source: str, others: Sequence[str] = OTHERS
) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _chattering(results, case, PROPOSED)
        return all(factor * proposed <= _chattering(results, case, name) for name in others)

    if factor != 1.0:
        criterion = f"chattering index of the proposed law at most 1/{factor:g} of {_whose(others)}"
    elif tuple(others) == OTHERS:
        criterion = "chattering index of the proposed law the lowest of the three"
    else:
        criterion = f"chattering index of the proposed law at most {_whose(others)}"
    return Claim(
        id,
        text,
        source,
        case,
        criterion,
        holds,
        lambda results: _chattering_text(results, case, _compared(others)),
        series="torque",
        span="window",
    )


def _worst_error(results: Results, case: str, name: str) -> float:
    return max(_max_error(results, case, name))


def _degradation(results: Results, name: str) -> float:
    return _worst_error(results, "sat", name) / _worst_error(results, "sign", name)


def _degradation_claim(id: str, text: str, source: str, others: Sequence[str] = OTHERS) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _degradation(results, PROPOSED)
        return all(proposed < _degradation(results, name) for name in others)

    smallest = ("smallest for the proposed law" if tuple(others) == OTHERS
                else f"smaller for the proposed law than for {_names(others)}")  # fmt: skip
    return Claim(
        id,
        text,
        source,
        "both",
        f"ratio of worst-joint max |e|, Case 2 over Case 1, {smallest}",
        holds,
        lambda results: "; ".join(
            f"{CONTROLLER_NAMES[name]} x{_degradation(results, name):.3g}"
            for name in _compared(others)
        ),
        log_scale=True,
        span="window",
    )


def _initial_torque(results: Results, case: str, name: str) -> tuple[float, ...]:
    return _metric(results, case, name, "peak_torque_initial")


def _initial_torque_claim(
    id: str, case: str, text: str, source: str, others: Sequence[str] = OTHERS
) -> Claim:
    criterion = ("on every joint, peak |τ| over the first 0.5 s of the proposed law below "
                 f"{_whose(others)}")  # fmt: skip
    return _lowest_on_every_joint_claim(id, case, text, source, criterion, _initial_torque,
                                        "N m", ".0f", others, series="torque",
                                        span="initial")  # fmt: skip


def _sliding(results: Results, case: str, name: str) -> tuple[float, ...]:
    return sliding_time(_run(results, case, name))


def _sliding_claim(id: str, case: str, source: str) -> Claim:
    text = ("The proposed NTSM surface allows a faster finite-time convergence than the SMC "
            "and NTSM surfaces.")  # fmt: skip
    criterion = (f"on every joint, |s| stays below {SLIDING_TOLERANCE:g} (each surface in its "
                 "own unit) from an earlier time for the proposed law than for both "
                 "others")  # fmt: skip
    return _lowest_on_every_joint_claim(
        id,
        case,
        text,
        source,
        criterion,
        _sliding,
        "s",
        ".2f",
        series="sliding_variable",
        span="approach",
    )


def _response_claim(
    id: str, case: str, text: str, source: str, others: Sequence[str] = OTHERS
) -> Claim:
    def holds(results: Results) -> bool:
        proposed = _settle_time(results, case, PROPOSED)
        return all(proposed < _settle_time(results, case, name) for name in others)

    shortest = ("shortest for the proposed law" if tuple(others) == OTHERS
                else f"shorter for the proposed law than for {_names(others)}")  # fmt: skip
    return Claim(
        id,
        text,
        source,
        case,
        f"time after which max |e| stays below 1e-3 rad {shortest}",
        holds,
        lambda results: "; ".join(
            f"{CONTROLLER_NAMES[name]} "
            f"{_with_unit([_settle_time(results, case, name)], 's', '.2f')}"
            for name in _compared(others)
        ),
        log_scale=True,
        span="approach",
    )


def _final_gain(results: Results, case: str) -> tuple[float, ...]:
    return _metric(results, case, "antsmc", "final_adaptive_gain")


def _gain_finite_claim(id: str, case: str, source: str) -> Claim:
    def holds(results: Results) -> bool:
        gain = _run(results, case, "antsmc").adaptive_gain
        return (
            gain is not None
            and bool(np.all(np.isfinite(gain)))
            and all(math.isfinite(v) for v in _final_gain(results, case))
        )

    return Claim(
        id,
        "The estimated parameter Ψ̂ stays finite.",
        source,
        case,
        "every sample of the adaptive gain finite and the run complete",
        holds,
        lambda results: f"final Ψ̂ {triple_text(_final_gain(results, case), '.3g')} rad/s²",
        series="adaptive_gain",
    )


def _gain_constant_claim(id: str, case: str, source: str) -> Claim:
    def growth(results: Results) -> tuple[float, ...]:
        return gain_growth(_run(results, case, "antsmc"))

    def measured(results: Results) -> str:
        run = _run(results, case, "antsmc")
        span = GAIN_LEVEL_SPAN * run.config.duration
        return (
            f"grew {triple_text([100 * g for g in growth(results)], '.2g')} % over the last "
            f"{span:g} s"
        )

    return Claim(
        id,
        "The estimated parameter will reach a constant when the states converge to the "
        "sliding surface.",
        source,
        case,
        f"each joint's Ψ̂ grows by at most {100 * GAIN_LEVEL_TOLERANCE:g} % of its final "
        f"value over the last {100 * GAIN_LEVEL_SPAN:g} % of the horizon",
        lambda results: all(g <= GAIN_LEVEL_TOLERANCE for g in growth(results)),
        measured,
        series="adaptive_gain",
        span="end",
    )


# The paper's claims that rank the proposed law against the others, each as a builder of
# the same comparison against any others: the paper's claims apply them to OTHERS (in
# `CLAIMS`), "Beyond the paper" to each rival (`COMPARISONS`). Keyed by the paper's id.
_COMPARATIVE: dict[str, Callable[..., Claim]] = {
    "c1-proposed-error-smallest": partial(
        _smallest_error_claim,
        case="sign",
        text="The tracking errors of the proposed controller are smaller than those of the "
        "other control methods.",
        source="Sec. IV, Fig. 4",
    ),
    "c1-chattering": partial(
        _chattering_claim,
        case="sign",
        factor=SIGNIFICANT_FACTOR,
        text="The chattering of the proposed NTSM surface and control law is significantly less "
        "than that of the other control methods.",
        source="Sec. IV, Fig. 5",
    ),
    "c1-fastest-response": partial(
        _response_claim,
        case="sign",
        text="The proposed controller has the fastest response speed of the three.",
        source="Sec. V",
    ),
    "c2-proposed-error-smallest": partial(
        _smallest_error_claim,
        case="sat",
        text="The tracking errors of the proposed controller are smaller than those of the "
        "other control methods.",
        source="Sec. IV, Fig. 7",
    ),
    "c2-smallest-degradation": partial(
        _degradation_claim,
        text="The degradation of the tracking accuracy of the proposed method (sat vs sign) "
        "is the smallest among the three controllers.",
        source="Sec. IV, Figs. 6-8",
    ),
    "c2-initial-torque": partial(
        _initial_torque_claim,
        case="sat",
        text="The initial control input of the proposed method is of an affordable magnitude, "
        "while those of the other methods are too high.",
        source="Sec. IV, Fig. 8",
    ),
    "c2-weakest-chattering": partial(
        _chattering_claim,
        case="sat",
        factor=1.0,
        text="The proposed controller shows the weakest chattering behaviour of the three.",
        source="Sec. V",
    ),
    "c2-fastest-response": partial(
        _response_claim,
        case="sat",
        text="The proposed controller has the fastest response speed of the three.",
        source="Sec. V",
    ),
}


def _paper_comparison(id: str) -> Claim:
    return _COMPARATIVE[id](id)


CLAIMS: tuple[Claim, ...] = (
    # Case 1.
    _error_order_claim(
        "c1-proposed-error-order",
        "sign",
        ("antsmc",),
        (-6,),
        "The tracking errors of the proposed controller are on the order of 10^-6 rad.",
        "Sec. IV, Fig. 4",
    ),
    _error_order_claim(
        "c1-others-error-order",
        "sign",
        OTHERS,
        (-4, -5),
        "The tracking errors of the other control methods are on the order of 10^-4 ~ 10^-5 rad.",
        "Sec. IV, Fig. 4",
    ),
    _paper_comparison("c1-proposed-error-smallest"),
    _paper_comparison("c1-chattering"),
    _sliding_claim("c1-sliding-faster", "sign", "Sec. IV, Fig. 9"),
    _paper_comparison("c1-fastest-response"),
    _gain_finite_claim("c1-gain-finite", "sign", "Sec. IV, Fig. 11"),
    _gain_constant_claim("c1-gain-constant", "sign", "Sec. IV, Fig. 11"),
    # Case 2.
    _error_order_claim(
        "c2-proposed-error-order",
        "sat",
        ("antsmc",),
        (-6,),
        "The tracking errors of the proposed controller are on the order of 10^-6 rad.",
        "Sec. IV, Fig. 7",
    ),
    _error_order_claim(
        "c2-others-error-order",
        "sat",
        OTHERS,
        (-3,),
        "The tracking errors of the other control methods are worse, on the order of 10^-3 rad.",
        "Sec. IV, Fig. 7",
    ),
    _paper_comparison("c2-proposed-error-smallest"),
    _paper_comparison("c2-smallest-degradation"),
    _paper_comparison("c2-initial-torque"),
    _paper_comparison("c2-weakest-chattering"),
    _sliding_claim("c2-sliding-faster", "sat", "Sec. IV, Fig. 10"),
    _paper_comparison("c2-fastest-response"),
    _gain_finite_claim("c2-gain-finite", "sat", "Sec. IV, Fig. 12"),
    _gain_constant_claim("c2-gain-constant", "sat", "Sec. IV, Fig. 12"),
)


# Beyond the paper: the same comparisons, the proposed law against each rival.
@dataclass(frozen=True)
class Comparison:
    """One of the paper's comparisons (`paper_claim`) applied to the proposed law against
    one rival. `claim` is that comparison built for the rival; None when it does not apply
    (`reason` says why: a comparison of Case 1 with Case 2 needs a law that switches)."""

    id: str
    paper_claim: str
    rival: str
    claim: Claim | None
    reason: str = ""

    @property
    def case(self) -> str:
        return next(c.case for c in CLAIMS if c.id == self.paper_claim)

    def verdict(self, holds: bool | None) -> str:
        """The verdict's words: it holds, does not hold, or does not apply (None)."""
        if holds is None:
            return f"not applicable: {self.reason}"
        return "holds" if holds else "does not hold"


def _comparison(paper_id: str, rival: str) -> Comparison:
    id = f"{paper_id}-vs-{rival}"
    if (
        next(c.case for c in CLAIMS if c.id == paper_id) == "both"
        and not controller(rival).switching
    ):
        return Comparison(id, paper_id, rival, None, "no switching")
    return Comparison(id, paper_id, rival, _COMPARATIVE[paper_id](id, others=(rival,)))


COMPARED_CLAIMS: tuple[str, ...] = tuple(_COMPARATIVE)
COMPARISONS: tuple[Comparison, ...] = tuple(
    _comparison(paper_id, rival) for rival in RIVALS for paper_id in COMPARED_CLAIMS
)


@dataclass(frozen=True)
class ComparisonOutcome:
    """A comparison's measured values and verdict: it holds, does not hold, or does not
    apply (`holds` None)."""

    comparison: Comparison
    measured: str
    holds: bool | None

    @property
    def verdict(self) -> str:
        return self.comparison.verdict(self.holds)


def evaluate_comparisons(
    results: Results, comparisons: Sequence[Comparison] = COMPARISONS
) -> list[ComparisonOutcome]:
    """Every comparison's measured values and verdict, as `evaluate_claims` reaches them
    (a value that does not exist makes it not hold)."""
    outcomes = []
    for comparison in comparisons:
        if comparison.claim is None:
            outcomes.append(ComparisonOutcome(comparison, "-", None))
            continue
        (outcome,) = evaluate_claims(results, (comparison.claim,))
        outcomes.append(ComparisonOutcome(comparison, outcome.measured, outcome.reproduced))
    return outcomes
