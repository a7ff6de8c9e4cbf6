"""The n-joint batch kernel in the tools: `run_batch` hands another robot's configs to it,
a sweep, a Monte Carlo and `tune` of the planar arm or the six-joint PUMA560 run on it
(`--kernel batch`, the default kernel of every built-in law), with libm math its rows are
the scalar kernel's bit for bit, and a user law on another robot, which it has no form of,
runs on the scalar kernel. The built-in laws on libm and vector math, as
tests/test_batch_arm.py compiles them (one compile of the n-joint kernel serves every law,
both maths); short horizons, on a real Dask cluster on 127.0.0.1 without a dashboard."""

from __future__ import annotations

import dataclasses

import numpy as np
import optuna
import pandas as pd
import pytest
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend

import sims.laws
from sims import SimulationConfig, simulate
from sims.batch.arm_runner import run_many_arm
from sims.batch.runner import run_batch, run_many
from sims.cli import main as cli
from sims.metric_table import columns, metric_values
from sims.study import sweep, sweep_table, tune
from tests.user_laws import EXAMPLES, laws_loaded_here

SHORT = {"duration": 0.5, "window_start": 0.2}  # s: every metric exists
SPREAD = {"mismatch.mass_error": 0.2, "mismatch.inertia_error": 0.2, "mismatch.payload": 1.0}
PLANTS = 8  # one vector width: a batch is then one task of the sweep engine, one block
# Largest relative difference of a metric of the vector math's runs against the scalar
# kernel's: measured 3.8e-13 (six-joint PUMA560, ANTSMC, sign switching, 0.5 s).
VECTOR_TOLERANCE = 1e-9


def _base(robot: str, **values) -> SimulationConfig:
    return SimulationConfig.for_robot(robot).with_values({**SHORT, **SPREAD, **values})


def _metrics(table: pd.DataFrame, joints: int) -> np.ndarray:
    return table[list(columns(joints))].to_numpy(dtype=float)


def _values(run) -> list[float]:
    """A run's (`BatchRun` or `SimulationResult`) metrics, NaN where one does not exist."""
    return list(metric_values(run).values())


def _largest_difference(batch: np.ndarray, scalar: np.ndarray) -> float:
    """The largest relative difference, NaN (a metric that does not exist) asserted to be
    where the scalar kernel's is."""
    np.testing.assert_array_equal(np.isnan(batch), np.isnan(scalar))
    finite = np.isfinite(scalar)
    return float(
        np.max(np.abs(batch - scalar)[finite] / np.maximum(np.abs(scalar[finite]), 1e-300))
    )


def _ran_in_batches(table: pd.DataFrame) -> bool:
    """Whether each batch of the table's runs shared one block of the batch kernel: its runs
    report the block's wall time over its runs (`BatchRun.wall_time_s`), the scalar kernel's
    runs each their own."""
    return bool((table.groupby(["controller", "case"])["wall_time_s"].nunique() == 1).all())


def test_run_batch_hands_another_robots_configs_to_the_n_joint_kernel():
    planar = [_base("planar2", controller="smc", case="sat").with_values({"mismatch.seed": seed})
              for seed in (1, 2)]  # fmt: skip
    runs = run_batch(planar, "libm")
    assert [run.state.size for run in runs] == [8, 8]  # the arm kernel's 4n values
    for run, config in zip(runs, planar, strict=True):
        np.testing.assert_array_equal(_values(run), _values(simulate(config)))
    six = SimulationConfig.for_robot("puma560_6dof").with_values({**SHORT, "controller": "smc"})
    mixed = run_many([planar[0], six, planar[1]], "libm")  # grouped by robot, in order
    assert [run.state.size for run in mixed] == [8, 24, 8]
    np.testing.assert_array_equal(_values(mixed[2]), _values(runs[1]))
    with pytest.raises(ValueError, match="configs of one batch must share robot"):
        run_batch([planar[0], six])
    # With bucket edges, the n-joint kernel's per-bucket extremes: 2 joints, 2 buckets.
    bucketed = run_batch(planar, "libm", bucket_edges=[0.0, 0.25, 0.5])
    assert [run.extremes.error.shape for run in bucketed] == [(2, 2, 2)] * 2
    np.testing.assert_array_equal(_values(bucketed[0]), _values(runs[0]))


def test_a_planar2_sweep_on_the_batch_kernel_with_libm_equals_the_scalar_sweep(client):
    spec = sweep.SweepSpec(base=_base("planar2"), controllers=("antsmc", "smc"),
                           cases=("sign", "sat"), monte_carlo=PLANTS)  # fmt: skip
    batch = sweep.run_sweep(spec, client=client, kernel="batch", math="libm")
    scalar = sweep.run_sweep(spec, client=client, kernel="scalar")
    assert len(batch) == 4 * PLANTS and (batch["status"] == "ok").all()
    np.testing.assert_array_equal(_metrics(batch, 2), _metrics(scalar, 2))  # NaN equal NaN
    same = [c for c in batch.columns if c not in (*columns(2), "wall_time_s")]
    pd.testing.assert_frame_equal(batch[same], scalar[same])  # plants, seeds, configs, steps
    assert _ran_in_batches(batch) and not _ran_in_batches(scalar)


def test_a_puma560_6dof_monte_carlo_on_the_batch_kernel_is_within_1e_9_of_the_scalar_one(client):
    spec = sweep.SweepSpec(base=_base("puma560_6dof"), controllers=("antsmc", "smc"),
                           cases=("sign",), monte_carlo=PLANTS)  # fmt: skip
    batch = sweep.run_sweep(spec, client=client, kernel="batch")
    scalar = sweep.run_sweep(spec, client=client, kernel="scalar")
    assert list(batch["status"]) == list(scalar["status"]) == ["ok"] * 2 * PLANTS
    assert _largest_difference(_metrics(batch, 6), _metrics(scalar, 6)) <= VECTOR_TOLERANCE
    assert batch["mass_scale_6"].nunique() == PLANTS  # its own six links vary
    pd.testing.assert_frame_equal(batch[list(sweep.monte_carlo_columns(6))],
                                  scalar[list(sweep.monte_carlo_columns(6))])  # fmt: skip
    assert _ran_in_batches(batch)


def test_the_sweep_command_runs_planar2_on_the_batch_kernel(client, tmp_path):
    out = tmp_path / "mc.parquet"
    argv = ["sweep", "--robot", "planar2", "--kernel", "batch", "--controllers", "smc",
            "--duration", "0.5", "--set", "window_start=0.2", "--set", "mismatch.mass_error=0.2",
            "--monte-carlo", str(PLANTS), "--quiet", "--scheduler", client.scheduler.address,
            "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    table = sweep_table.read_table(out)
    assert len(table) == PLANTS and _ran_in_batches(table)
    alone = pd.DataFrame([metric_values(simulate(sweep.config_of(row)))
                          for _, row in table.iterrows()])  # fmt: skip
    assert _largest_difference(_metrics(table, 2), _metrics(alone, 2)) <= VECTOR_TOLERANCE


def test_tune_kernel_batch_on_planar2_searches_on_it_and_reports_the_scalar_kernels_numbers(
    client, tmp_path
):
    out = tmp_path / "tuned"
    argv = ["tune", "--robot", "planar2", "--controller", "smc", "--kernel", "batch",
            "--duration", "0.5", "--set", "window_start=0.2", "--trials", "4",
            "--population", "2", "--max-torque", "none", "--quiet",
            "--scheduler", client.scheduler.address, "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    (result,) = tune.load_results(out / tune.STUDY_FILE)
    assert result.spec.base.robot == "planar2" and len(result.trials) == 4
    storage = JournalStorage(JournalFileBackend(str(out / tune.STUDY_FILE)))
    study = optuna.load_study(study_name=result.spec.study_name, storage=storage)
    reruns = study.user_attrs[tune.RERUNS_ATTR]  # only a search on the batch kernel reruns
    assert result.front and {str(trial.number) for trial in result.front} <= set(reruns)
    scalar = tune.default_evaluate(client=client, kernel="scalar")
    for trial in result.front:
        assert trial.values == tune.evaluate_point(result.spec, trial.params, scalar).values


def test_the_default_kernel_is_batch_for_every_built_in_law_and_scalar_for_a_user_law():
    for robot in ("puma560", "planar2", "puma560_6dof"):
        assert sweep.default_kernel(SimulationConfig.for_robot(robot, controller="sta")) == "batch"
    with laws_loaded_here():
        sims.laws.load_law(EXAMPLES / "ismc.py")
        planar = SimulationConfig.for_robot("planar2", controller="ismc")
        assert sweep.default_kernel(planar) == "scalar"
        assert sweep.default_kernel(SimulationConfig(controller="ismc")) == "batch"


def test_a_user_law_on_another_robot_runs_on_the_scalar_kernel_under_kernel_batch(client):
    """Last in the module: its laws stay loaded on the cluster's workers."""
    with laws_loaded_here():
        # Both examples, in this order: the law set tests/test_arm_kernel.py compiles.
        sims.laws.load_law(EXAMPLES / "ismc.py")
        sims.laws.load_law(EXAMPLES / "nftsmc.py")
        planar = _base("planar2", controller="smc", case="sat")
        configs = [dataclasses.replace(planar, controller="ismc"), planar]
        with pytest.raises(ValueError, match="user law 'ismc'"):
            run_many_arm(configs[:1])  # the n-joint kernel itself refuses it
        batch = sweep.run_configs(configs, client=client, kernel="batch", math="libm")
        scalar = sweep.run_configs(configs, client=client, kernel="scalar")
    assert list(batch["controller"]) == ["ismc", "smc"]
    np.testing.assert_array_equal(_metrics(batch, 2), _metrics(scalar, 2))
