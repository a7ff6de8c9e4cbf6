""" "Beyond the paper": the paper's comparisons applied to the proposed law against each
rival, every verdict what the measured numbers say; the report's section, with the
paper's own sections unchanged by it."""

from __future__ import annotations

import math

import pytest

from sims.controllers import ALL_CONTROLLERS, PROPOSED, RIVALS, controller
from sims.paper import claims, document, report, runs

SHORT_HORIZON = 6.0  # as tests/test_figures.py: the 5 s window starts, every law settles


@pytest.fixture(scope="module")
def configs():
    return runs.case_configs(duration=SHORT_HORIZON)


@pytest.fixture(scope="module")
def paper_results(configs) -> claims.Results:
    return runs.run_cases(configs)


@pytest.fixture(scope="module")
def rival_results(configs) -> claims.Results:
    return runs.run_cases(configs, controllers=RIVALS)


@pytest.fixture(scope="module")
def outcomes(paper_results, rival_results) -> dict[str, claims.ComparisonOutcome]:
    both = {case: {**paper_results[case], **rival_results[case]} for case in paper_results}
    return {o.comparison.id: o for o in claims.evaluate_comparisons(both)}


def _settle(metrics) -> float:
    return math.inf if metrics.settle_time is None else metrics.settle_time


def _expected(paper_claim: str, results: claims.Results, rival: str) -> bool:
    """What the paper's comparison says of the proposed law and `rival`, read straight off
    the run metrics."""
    case = {"c1": "sign", "c2": "sat"}[paper_claim[:2]]
    mine, theirs = results[case][PROPOSED].metrics, results[case][rival].metrics
    if paper_claim.endswith("error-smallest"):
        return all(a < b for a, b in zip(mine.max_abs_error, theirs.max_abs_error))
    if paper_claim == "c1-chattering":
        return claims.SIGNIFICANT_FACTOR * mine.chattering <= theirs.chattering
    if paper_claim == "c2-weakest-chattering":
        return mine.chattering <= theirs.chattering
    if paper_claim.endswith("fastest-response"):
        return _settle(mine) < _settle(theirs)
    if paper_claim == "c2-initial-torque":
        return all(a < b for a, b in zip(mine.peak_torque_initial, theirs.peak_torque_initial))
    if paper_claim == "c2-smallest-degradation":

        def ratio(name: str) -> float:
            return (max(results["sat"][name].metrics.max_abs_error)
                    / max(results["sign"][name].metrics.max_abs_error))  # fmt: skip

        return ratio(PROPOSED) < ratio(rival)
    raise AssertionError(f"no expectation for {paper_claim}")


def test_every_rival_gets_every_ranking_comparison_of_the_paper():
    ids = {(c.paper_claim, c.rival) for c in claims.COMPARISONS}
    assert ids == {(p, r) for p in claims.COMPARED_CLAIMS for r in RIVALS}
    paper_ids = {claim.id for claim in claims.CLAIMS}
    assert set(claims.COMPARED_CLAIMS) <= paper_ids
    # The five comparisons: error, chattering, initial torque, degradation, response.
    for word in ("error-smallest", "chattering", "initial-torque", "degradation", "response"):
        assert any(word in paper_id for paper_id in claims.COMPARED_CLAIMS), word


def test_each_verdict_is_what_the_measured_numbers_say(outcomes, paper_results, rival_results):
    both = {case: {**paper_results[case], **rival_results[case]} for case in paper_results}
    for outcome in outcomes.values():
        comparison = outcome.comparison
        if outcome.holds is None:
            continue
        expected = _expected(comparison.paper_claim, both, comparison.rival)
        assert outcome.holds == expected, comparison.id
        assert outcome.verdict == ("holds" if expected else "does not hold"), comparison.id
        assert claims.CONTROLLER_NAMES[comparison.rival] in outcome.measured, comparison.id


def test_lower_rival_error_makes_the_lowest_error_comparison_not_hold(
    outcomes, rival_results, paper_results
):
    # The measurement: super-twisting with sign reaches a lower max |e| than ANTSMC.
    proposed = paper_results["sign"][PROPOSED].metrics.max_abs_error
    sta = rival_results["sign"]["sta"].metrics.max_abs_error
    outcome = outcomes["c1-proposed-error-smallest-vs-sta"]
    if any(s <= p for s, p in zip(sta, proposed)):
        assert outcome.verdict == "does not hold"
    else:
        assert outcome.verdict == "holds"
    assert f"{sta[0]:.1e}" in outcome.measured and f"{proposed[0]:.1e}" in outcome.measured


def test_the_same_comparison_follows_a_changed_run(outcomes, paper_results, rival_results):
    # Swapping the proposed law's Case 2 runs with super-twisting's flips the error verdict.
    swapped = {case: {**paper_results[case], **rival_results[case]} for case in paper_results}
    swapped["sat"] = {**swapped["sat"], PROPOSED: rival_results["sat"]["sta"],
                      "sta": paper_results["sat"][PROPOSED]}  # fmt: skip
    before = outcomes["c2-proposed-error-smallest-vs-sta"]
    (after,) = claims.evaluate_comparisons(
        swapped, [c for c in claims.COMPARISONS if c.id == before.comparison.id]
    )
    mine = paper_results["sat"][PROPOSED].metrics.max_abs_error
    theirs = rival_results["sat"]["sta"].metrics.max_abs_error
    assert before.holds == all(a < b for a, b in zip(mine, theirs))
    assert after.holds == all(b < a for a, b in zip(mine, theirs))


def test_sign_to_sat_does_not_apply_to_a_law_without_switching(outcomes):
    for rival in RIVALS:
        outcome = outcomes[f"c2-smallest-degradation-vs-{rival}"]
        if controller(rival).switching:
            assert outcome.holds is not None, rival
        else:
            assert outcome.holds is None and outcome.comparison.claim is None, rival
            assert outcome.verdict == "not applicable: no switching", rival
    assert not controller("ctpd").switching
    assert outcomes["c2-smallest-degradation-vs-ctpd"].verdict == "not applicable: no switching"


def test_a_missing_rival_run_makes_its_comparisons_not_hold(paper_results):
    outcomes = claims.evaluate_comparisons(paper_results)
    applicable = [o for o in outcomes if o.comparison.claim is not None]
    assert applicable and all(o.holds is False for o in applicable)
    assert all("no " in o.measured and " run for " in o.measured for o in applicable)


def _markdown(paper_results, **kwargs) -> str:
    return document.to_markdown(report.build_report(paper_results, [], presets=runs.PRESET_PAIRS[0],
                                                    **kwargs))  # fmt: skip


def test_report_has_the_section_after_the_claims_and_leaves_the_papers_as_they_are(
    paper_results, rival_results, outcomes
):
    without = _markdown(paper_results)
    with_rivals = _markdown(paper_results, rivals=rival_results)
    assert "## Beyond the paper" not in without
    start = with_rivals.index("## Beyond the paper")
    assert with_rivals.index("## Claims") < start < with_rivals.index("## Settings")
    end = with_rivals.index("## Settings")
    # The rest of the report, the paper's 18 claims among it, is byte-for-byte the same.
    assert with_rivals[:start] + with_rivals[end:] == without
    section = with_rivals[start:end]
    for outcome in outcomes.values():
        assert f"`{outcome.comparison.id}`" in section
        assert outcome.measured.replace("|", "\\|") in section
        assert f"**{outcome.verdict}**" in section
    applicable = [o for o in outcomes.values() if o.holds is not None]
    held = sum(bool(o.holds) for o in applicable)
    assert f"**{held} of {len(applicable)}** hold on the nominal plant" in section
    assert "Computed-torque PD has no switching" in section
    for name in RIVALS:
        assert f"| {claims.CONTROLLER_NAMES[name]} | ok |" in section


def test_run_cases_runs_the_controllers_it_is_given(configs, rival_results):
    assert {case: set(runs_) for case, runs_ in rival_results.items()} == {
        case: set(RIVALS) for case in configs
    }
    assert set(RIVALS) < set(ALL_CONTROLLERS)
