"""The batch kernel (`sims.batch`): its generated files are current, its runs agree with the
scalar kernel's, and a diverged run is reported with its step and leaves the others alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from sims.batch import generate, runner
from sims.controllers import ALL_CONTROLLERS
from sims.metric_table import COLUMNS
from sims.presets import paper_case_1
from sims.simulation import simulate
from sims.study.sweep import monte_carlo_plants

# Largest relative difference of any metric of any run against the scalar kernel, over a
# short horizon of a Monte Carlo with mismatch. With libm the batch kernel computes what
# the scalar kernel does, operation for operation: none. With the vector math below 1e-6
# (measured; docs/batch.md). Sign switching amplifies a last-bit difference, so the horizon
# is kept short: over 20 s the error metrics differ by as much as two scalar runs whose
# initial angle differs by one ulp.
TOLERANCE = {"libm": 0.0, "vector": 1e-5}


def _plants(controller: str, case: str, n: int = 6):
    base = dataclasses.replace(paper_case_1(), controller=controller, case=case)
    base = base.with_values({"duration": 0.3, "window_start": 0.1, "mismatch.mass_error": 0.2,
                             "mismatch.inertia_error": 0.2, "mismatch.payload": 1.0})  # fmt: skip
    return monte_carlo_plants(base, n)


def _largest_difference(runs, results) -> float:
    worst = 0.0
    for run, result in zip(runs, results):
        assert run.status == result.status
        for name, value in dataclasses.asdict(run.metrics).items():
            expected = dataclasses.asdict(result.metrics)[name]
            assert (value is None) == (expected is None), name
            if value is not None:
                a, b = np.atleast_1d(value), np.atleast_1d(expected)
                worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))
    return worst


def test_generated_files_are_current():
    assert (generate.HERE / "kernel_libm.py").read_text() == generate.kernel_text(
        "sims.batch.libm_laws")
    assert (generate.HERE / "vector_laws.py").read_text() == generate.vector_laws_text()


# Every law on the vector math; the libm twin (the batch loop apart from the math) on the
# laws with states and on the CT-PD its divergence test compiles anyway: each law's kernel
# is a compile of 20-45 s on a fresh clone.
LIBM_TWIN = ("antsmc", "sta", "ctpd")


@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize(("controller", "math"), [
    *((name, "vector") for name in ALL_CONTROLLERS), *((name, "libm") for name in LIBM_TWIN)])
def test_batch_runs_agree_with_the_scalar_kernel(controller, case, math):
    plants = _plants(controller, case)
    runs = runner.run_batch(plants, math)
    results = [simulate(c) for c in plants]
    assert _largest_difference(runs, results) <= TOLERANCE[math]
    if math == "libm":  # bit for bit: the final angles and rates too
        for run, result in zip(runs, results):
            assert result.time[-1] == pytest.approx(run.steps * result.config.dt)
            assert np.array_equal(run.state[:6], np.concatenate([result.q[-1], result.qd[-1]]))


@pytest.mark.parametrize("math", ["libm", "vector"])
def test_a_diverged_run_is_reported_and_leaves_the_others_as_they_were(math):
    plants = [p.with_values({"dt": 0.01}) for p in _plants("ctpd", "sign", 5)]
    # RK4 at dt = 0.01 s is unstable for kd = 1000 1/s: the scalar kernel diverges too.
    wild = plants[2].with_values({"ctpd.kp": 10000.0, "ctpd.kd": 1000.0})
    expected = simulate(wild)
    assert expected.status == "diverged"
    runs = runner.run_batch([*plants[:2], wild, *plants[3:]], math)
    alone = runner.run_batch([*plants[:2], *plants[3:]], math)
    assert runs[2].status == "diverged"
    assert runs[2].diverged_at == expected.diverged_at and runs[2].steps == expected.steps
    # The lane swap that drops the diverged run keeps every other run's numbers.
    for run, reference in zip([*runs[:2], *runs[3:]], alone):
        assert run.status == reference.status == "ok"
        assert dataclasses.asdict(run.metrics) == dataclasses.asdict(reference.metrics)
        assert np.array_equal(run.state, reference.state)


def test_configs_that_cannot_step_together_are_refused():
    plants = _plants("smc", "sign", 2)
    with pytest.raises(ValueError, match="must share"):
        runner.run_batch([plants[0], plants[1].with_values({"case": "sat"})])
    with pytest.raises(ValueError, match="math must be one of"):
        runner.run_batch(plants, "fast")


def test_many_configs_are_grouped_and_returned_in_order():
    plants = [*_plants("smc", "sign", 2), *_plants("ctpd", "sign", 2)]
    mixed = [plants[0], plants[2], plants[1], plants[3]]
    runs = runner.run_many(mixed)
    assert [r.metrics.peak_torque for r in runs] == [
        r.metrics.peak_torque for r in runner.run_many(mixed[:1]) + runner.run_many(mixed[1:2])
        + runner.run_many(mixed[2:3]) + runner.run_many(mixed[3:])]


def assert_sweep_rows_agree(configs, rtol: float) -> None:
    """A sweep task's rows on the batch kernel against the scalar kernel's: every column
    but the metrics and the wall time equal, the metrics within `rtol`."""
    from sims.study import sweep

    items = list(enumerate(configs))
    batch = pd.DataFrame(sweep.run_batch_chunk(items), columns=sweep.RUN_COLUMNS)
    scalar = pd.DataFrame(sweep.run_chunk(items), columns=sweep.RUN_COLUMNS)
    exact = [c for c in sweep.RUN_COLUMNS if c not in COLUMNS and c != "wall_time_s"]
    pd.testing.assert_frame_equal(batch[exact], scalar[exact])
    np.testing.assert_allclose(batch[list(COLUMNS)], scalar[list(COLUMNS)], rtol=rtol, atol=0.0)


def test_a_sweep_on_the_batch_kernel_keeps_the_rows_columns_and_numbers():
    from sims.parameters import ConfigError
    from sims.study import sweep

    configs = [*_plants("antsmc", "sign", 3), *_plants("smc", "sat", 2)]
    assert_sweep_rows_agree(configs, TOLERANCE["vector"])
    with pytest.raises(ConfigError, match="kernel"):
        sweep.run_configs(configs, kernel="fast")
