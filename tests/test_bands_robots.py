"""The robustness bands on every robot: the n-joint batch kernel's per-bucket extremes equal
the arm kernel's recorded samples bucketed (libm: bit for bit), for 2 and 6 joints, with a
stride, a divergence and a cancel; the buckets leave the runs alone; the Robustness tab of a
planar2 tab draws bands on both joints from the robot's own Monte Carlo (and a law the
batch kernel does not run gets them from the scalar kernel); the n-joint kernel's compile
is left to a child process."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest
from fakes import IDLE_TIMEOUT, fake_tab
from numba import njit

import sims
from app.panels import robustness
from app.panels.robustness import BAND_HIGH, nominal_edges, plant_extremes, result_extremes
from app.runtime import background
from app.views.envelope import envelope_columns, time_edges
from sims.batch import arm_kernel, kernel, runner, warm_up
from sims.config import SimulationConfig
from sims.simulation import simulate
from sims.study.sweep import monte_carlo_plants

SHORT = {"duration": 1.0, "window_start": 0.2, "mismatch.mass_error": 0.2,
         "mismatch.inertia_error": 0.2, "mismatch.payload": 1.0}  # fmt: skip


def _plants(robot: str, controller: str, case: str, n: int = 3) -> list[SimulationConfig]:
    base = SimulationConfig.for_robot(robot, controller=controller, case=case)
    return monte_carlo_plants(base.with_values(SHORT), n)


def _edges(config: SimulationConfig) -> np.ndarray:
    """The nominal charts' edges (`app.panels.robustness.nominal_edges`)."""
    return time_edges(config.duration, config.recorded_samples)


def _scalar_extremes(result, edges) -> dict[str, np.ndarray]:
    """The scalar run's error and torque per bucket, (n, B, [min, max]), float64."""
    out = {}
    for quantity, values in (("error", result.tracking_error), ("torque", result.torque)):
        pairs = envelope_columns(result.time, values, edges).reshape(len(edges) - 1, 2, -1)
        low, high = np.fmin(pairs[:, 0], pairs[:, 1]), np.fmax(pairs[:, 0], pairs[:, 1])
        out[quantity] = np.stack([low.T, high.T], axis=-1)
    return out


def _assert_equal_to_the_scalar_runs(runs, results, edges) -> None:
    for run, result in zip(runs, results, strict=True):
        assert run.status == result.status
        expected = _scalar_extremes(result, edges)
        for quantity in ("error", "torque"):
            got = getattr(run.extremes, quantity)
            assert got.shape == (result.config.dof, len(edges) - 1, 2)
            np.testing.assert_array_equal(got, expected[quantity])  # NaN where NaN


@pytest.mark.parametrize(
    ("robot", "controller", "case"),
    [("planar2", "antsmc", "sign"), ("planar2", "smc", "sat"), ("puma560_6dof", "ntsmc", "sat")],
)
def test_the_n_joint_extremes_equal_the_scalar_runs_buckets(robot, controller, case):
    plants = _plants(robot, controller, case)
    edges = _edges(plants[0])
    runs = runner.run_batch(plants, "libm", bucket_edges=edges)
    results = [simulate(config) for config in plants]
    _assert_equal_to_the_scalar_runs(runs, results, edges)
    assert np.isfinite(runs[0].extremes.error).all()  # every bucket holds samples
    # The panel's reduction of a scalar run (its fallback) is the batch kernel's, as float32.
    for run, result in zip(runs, results):
        for quantity, values in result_extremes(result, edges).items():
            np.testing.assert_array_equal(values, plant_extremes(run)[quantity])
    # The vector math: within its 2 ulp of libm's, the same buckets filled.
    vector = runner.run_batch(plants, "vector", bucket_edges=edges)
    for a, b in zip(vector, runs):
        np.testing.assert_allclose(a.extremes.torque, b.extremes.torque, rtol=1e-9)
        np.testing.assert_allclose(a.extremes.error, b.extremes.error, rtol=1e-6, atol=1e-12)


def test_a_stride_and_edges_inside_the_horizon_bucket_as_the_envelope_does():
    # Every third step recorded (and the last, 1 s, off the stride); edges between sample
    # times and one on a sample time; samples outside the edges in no bucket.
    plants = [p.with_values({"record_every": 3}) for p in _plants("planar2", "sta", "sat")]
    edges = np.array([0.0105, 0.03, 0.3, 0.6, 0.9995])
    runs = runner.run_batch(plants, "libm", bucket_edges=edges)
    _assert_equal_to_the_scalar_runs(runs, [simulate(c) for c in plants], edges)
    with pytest.raises(ValueError, match="must share record_every"):
        runner.run_batch([plants[0], plants[1].with_values({"record_every": 1})],
                         bucket_edges=edges)  # fmt: skip
    with pytest.raises(ValueError, match="bucket_edges must be at least two finite"):
        runner.run_batch(plants, bucket_edges=[0.5])


def test_a_diverged_runs_buckets_are_empty_after_it_and_the_others_keep_theirs():
    base = SimulationConfig.for_robot("planar2", controller="antsmc", case="sat", dt=1e-2,
                                      duration=1.0, window_start=0.5)  # fmt: skip
    stiff = base.with_values({"antsmc.upsilon": 1000.0})  # diverges within a few steps
    others = [base, base.with_values({"mismatch.payload": 1.0}),
              base.with_values({"disturbance.scale": 2.0})]  # fmt: skip
    mixed = [others[0], stiff, *others[1:]]
    edges = _edges(base)
    runs = runner.run_batch(mixed, "libm", bucket_edges=edges)
    results = [simulate(config) for config in mixed]
    assert results[1].status == runs[1].status == "diverged"
    _assert_equal_to_the_scalar_runs(runs, results, edges)
    after = edges[:-1] > results[1].diverged_at
    assert after.any() and np.isnan(runs[1].extremes.error[:, after]).all()
    assert np.isfinite(runs[1].extremes.torque[:, 0]).all()
    alone = runner.run_batch(others, "libm", bucket_edges=edges)  # the lane swap kept them
    for run, reference in zip([runs[0], *runs[2:]], alone):
        np.testing.assert_array_equal(run.extremes.error, reference.extremes.error)
        np.testing.assert_array_equal(run.extremes.torque, reference.extremes.torque)


def test_the_buckets_leave_the_runs_as_they_were_and_a_cancel_keeps_the_steps_run():
    plants = _plants("puma560_6dof", "smc", "sign")
    plain = runner.run_batch(plants)
    bucketed = runner.run_batch(plants, bucket_edges=_edges(plants[0]))
    assert all(run.extremes is None for run in plain)
    for a, b in zip(plain, bucketed):
        assert dataclasses.asdict(a.metrics) == dataclasses.asdict(b.metrics)
        np.testing.assert_array_equal(a.state, b.state)
    checks = []
    runs = runner.run_batch(plants, bucket_edges=_edges(plants[0]),
                            cancel=lambda: checks.append(None) or len(checks) > 2)  # fmt: skip
    assert [run.status for run in runs] == ["cancelled"] * 3
    reached = _edges(plants[0])[:-1] < 2 * runner.CHUNK_STEPS * plants[0].dt
    error = runs[0].extremes.error
    assert error.shape[0] == 6
    assert np.isfinite(error[:, reached]).all() and np.isnan(error[:, ~reached]).all()


def test_the_n_joint_bucket_pass_is_vector_code():
    # Compiled here, uncached: numba shows no assembly of code loaded from its cache.
    bucket_pass = njit(error_model="numpy")(arm_kernel._bucket_pass.py_func)
    lanes, n = arm_kernel.LANES, 2
    rows = arm_kernel.extremes_rows(n)
    bucket_pass(lanes, n, np.zeros(n), np.zeros(4 * n * lanes), np.zeros(2 * n * lanes),
                np.zeros(rows * lanes))  # fmt: skip
    assembly = bucket_pass.inspect_asm(bucket_pass.signatures[0])
    assert re.search(r"\bv(min|max|cmp[a-z]*)pd\s+[^\n]*%[yz]mm", assembly)
    assert arm_kernel.NOT_RECORDED == kernel.NOT_RECORDED  # runner.sample_buckets' marker


# --- The panel -----------------------------------------------------------------------------


@pytest.fixture
def planar_tab(server):
    with fake_tab(server, threads=8, autoplay=False) as tab:
        field = tab.robot_choice
        field.input.value = field._labels["planar2"]
        assert tab.worker.wait_idle(IDLE_TIMEOUT)
        assert tab.apply_config(tab.config.with_values({"duration": 1.0, "window_start": 0.2}))
        assert tab.worker.wait_idle(IDLE_TIMEOUT)
        assert next(iter(tab.results.values())).config.robot == "planar2"
        yield tab
        tab.robustness.enabled.value = False


def _monte_carlo(tab, plants: int = 6):
    tab.view_controls.set_view(quantity="Error", log_error=True)
    tab.robustness.plants.value = plants
    tab.robustness.enabled.value = True
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    band_set = tab.charts.bands_of(tab.results)
    assert band_set is not None, tab.robustness._status.content
    return band_set


def _scalar_peaks(tab, controller: str, plants: int, joint: int) -> np.ndarray:
    """Each plant's bucket max |e| of `joint`, the plants run one by one on the scalar kernel."""
    edges = nominal_edges(tab.results)
    base = tab.robustness.plant_base(tab.config).with_values({"controller": controller})
    peaks = []
    for plant in monte_carlo_plants(base, plants):
        pairs = _scalar_extremes(simulate(plant), edges)["error"][joint]
        peaks.append(np.fmax(np.abs(pairs[:, 0]), np.abs(pairs[:, 1])))
    return np.array(peaks)


def test_a_planar2_tab_draws_the_bands_of_its_own_monte_carlo_on_both_joints(planar_tab):
    tab = planar_tab
    band_set = _monte_carlo(tab)
    status = tab.robustness._status.content
    assert "done: 6 of 6" in status and "PUMA560" not in status
    assert band_set.plants == dict.fromkeys(sims.CONTROLLERS, 6)
    buckets = len(nominal_edges(tab.results)) - 1
    for (name, key), band in band_set.bands.items():
        assert band.high.shape == band.worst_high.shape == (2, buckets), (name, key)
        assert np.all(band.low <= band.high) and np.all(band.high <= band.worst_high)
    # The plants are planar2's own (its links scaled, the payload at its tip), and the
    # bands are theirs: the worst plant and the 95th percentile of joint 2.
    assert "payload 0-5 kg" in tab.robustness._spread_text.content
    peaks = _scalar_peaks(tab, "smc", 6, joint=1)
    band = band_set.bands[("smc", "Error log")]
    np.testing.assert_allclose(band.worst_high[1], np.nanmax(peaks, axis=0), rtol=1e-6)
    np.testing.assert_allclose(band.high[1], np.nanquantile(peaks, BAND_HIGH, axis=0), rtol=1e-6)
    # Drawn on both charts, a band per controller; the table counts every plant.
    assert [len(handle.bands or ()) for handle in tab.charts.handles] == [3, 3]
    assert "18 of 18 plant runs" in tab.robustness._table.content


def test_a_law_no_batch_kernel_runs_gets_its_bands_from_the_scalar_kernel(planar_tab, monkeypatch):
    # As a user law on planar2: `runs_on_batch` is False for SMC here.
    tab, blocks = planar_tab, []
    real_runs_on_batch, real_run_blocks = runner.runs_on_batch, robustness.run_blocks
    monkeypatch.setattr(
        runner,
        "runs_on_batch",
        lambda config: config.controller != "smc" and real_runs_on_batch(config),
    )
    monkeypatch.setattr(robustness, "run_blocks", lambda pool, turns, given, **options: (
        blocks.extend(given), real_run_blocks(pool, turns, given, **options))[1])  # fmt: skip
    band_set = _monte_carlo(tab, plants=4)
    assert band_set.plants == dict.fromkeys(sims.CONTROLLERS, 4)
    assert blocks and all(block[0].controller != "smc" for block in blocks)
    band = band_set.bands[("smc", "Error log")]
    peaks = _scalar_peaks(tab, "smc", 4, joint=0)
    np.testing.assert_allclose(band.worst_high[0], np.nanmax(peaks, axis=0), rtol=1e-6)


def test_the_n_joint_kernel_is_compiled_by_a_child_and_the_status_says_so(monkeypatch):
    config = SimulationConfig.for_robot("planar2", controller="sta")
    children = []
    monkeypatch.setattr(warm_up, "compile_in_child",
                        lambda names, math="vector", stop=None, robot="puma560":
                        children.append((tuple(names), robot)))  # fmt: skip
    monkeypatch.setattr(runner, "_loaded", set())
    monkeypatch.setattr(runner, "kernel_cached", lambda config, math="vector": False)
    assert robustness.kernels_text([[config]]) == (
        " · compiling the n-joint batch kernel (once per install, every law, 30-45 s)"
    )
    # Stopped once the child is done: the load in this process is left to the end.
    background.load_batch_kernel(config, stopped=lambda: True)
    assert children == [(("sta",), "planar2")]
    monkeypatch.setattr(runner, "kernel_cached", lambda config, math="vector": True)
    assert robustness.kernels_text([[config]]) == " · loading the n-joint batch kernel"
    background.load_batch_kernel(config, stopped=lambda: True)
    assert len(children) == 1  # cached: no child
    # Loaded once, for every law and robot but the PUMA560 (whose kernels are per law).
    runner.load_kernel(config.with_values({"controller": "smc"}))
    six_joints = SimulationConfig.for_robot("puma560_6dof", controller="antsmc")
    assert runner.kernel_loaded(config) and runner.kernel_loaded(six_joints)
    assert not runner.kernel_loaded(SimulationConfig(controller="sta"))
    assert robustness.kernels_text([[config]]) == ""


def test_the_warm_up_compiles_the_n_joint_kernel_for_another_robot(capsys):
    assert warm_up.main(["--robot", "planar2", "--laws", "smc,ctpd"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(": ")[0] for line in lines] == [
        "batch kernel smc (planar2, vector)",
        "batch kernel ctpd (planar2, vector)",
    ]
