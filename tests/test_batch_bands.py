"""The batch kernel's per-bucket extremes (what the dashboard's robustness bands read): equal
to the scalar runs' samples bucketed by `app.views.envelope.envelope`, for every law and both
cases, a diverged run's buckets empty after its divergence; bad edges refused; a cancel
stops the batch; the bucket pass is vector code and leaves the metrics alone."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from numba import njit

import sims.laws
from app.views.envelope import envelope, time_edges
from sims.batch import kernel, runner, vector_laws
from sims.controllers import ALL_CONTROLLERS
from sims.result import SimulationResult
from sims.simulation import simulate
from tests.test_batch_kernel import _plants
from tests.user_laws import EXAMPLES, laws_loaded_here

# The largest relative difference of a bucket's extreme against the scalar run's: the
# batch kernel's stated accuracy (docs/batch.md, "Accuracy of the runs"): none with libm.
TOLERANCE = {"libm": 0.0, "vector": 1e-5}


def scalar_extremes(result: SimulationResult, edges: np.ndarray) -> dict[str, np.ndarray]:
    """The scalar run's error and torque per bucket, (3, B, [min, max]), in float64: what
    the panel drew from each plant before (its `bucket_extremes`, there cast to float32)."""
    out = {}
    for quantity, values in (("error", result.tracking_error), ("torque", result.torque)):
        pairs = np.stack(
            [envelope(result.time, values[:, j], edges).reshape(-1, 2) for j in range(3)]
        )
        out[quantity] = np.stack(
            [np.fmin(pairs[..., 0], pairs[..., 1]), np.fmax(pairs[..., 0], pairs[..., 1])], axis=-1
        )
    return out


def _largest_difference(runs, results, edges) -> float:
    """The largest relative difference of any bucket's extreme; the empty buckets must be
    the same ones."""
    worst = 0.0
    for run, result in zip(runs, results):
        assert run.status == result.status
        expected = scalar_extremes(result, edges)
        for quantity in ("error", "torque"):
            got, want = getattr(run.extremes, quantity), expected[quantity]
            assert got.shape == want.shape == (3, len(edges) - 1, 2)
            assert np.array_equal(np.isnan(got), np.isnan(want)), quantity
            filled = ~np.isnan(want)
            relative = np.abs(got[filled] - want[filled]) / np.maximum(np.abs(want[filled]), 1e-300)
            worst = max(worst, float(relative.max(initial=0.0)))
    return worst


def _edges(config) -> np.ndarray:
    """The nominal charts' edges (`app.panels.robustness.nominal_edges`): two samples a bucket,
    so edges fall on sample times."""
    return time_edges(config.duration, config.recorded_samples)


@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize("math", ["vector", "libm"])  # libm: one compile for every law
@pytest.mark.parametrize("controller", ALL_CONTROLLERS)
def test_batch_extremes_equal_the_scalar_runs_buckets(controller, case, math):
    plants = _plants(controller, case, 4)
    edges = _edges(plants[0])
    runs = runner.run_batch(plants, math, bucket_edges=edges)
    assert _largest_difference(runs, [simulate(c) for c in plants], edges) <= TOLERANCE[math]


def test_a_stride_and_edges_inside_the_horizon_bucket_as_the_envelope_does():
    # Every third step recorded (and the last, 0.3 s, off the stride); edges between sample
    # times and one on a sample time; samples before the first edge and after the last
    # are in no bucket; the last bucket holds its right edge.
    plants = [p.with_values({"record_every": 3}) for p in _plants("smc", "sat", 3)]
    edges = np.array([0.0105, 0.03, 0.1, 0.2, 0.2995])
    runs = runner.run_batch(plants, "libm", bucket_edges=edges)
    assert _largest_difference(runs, [simulate(c) for c in plants], edges) <= TOLERANCE["libm"]
    last = np.array([0.0, 0.1, 0.3])
    runs = runner.run_batch(plants, "libm", bucket_edges=last)
    assert _largest_difference(runs, [simulate(c) for c in plants], last) <= TOLERANCE["libm"]


@pytest.mark.parametrize("math", ["libm", "vector"])
def test_a_diverged_runs_buckets_are_empty_after_its_divergence(math):
    plants = [p.with_values({"dt": 0.01}) for p in _plants("ctpd", "sign", 5)]
    # RK4 at dt = 0.01 s is unstable for kd = 1000 1/s: the scalar kernel diverges too.
    wild = plants[2].with_values({"ctpd.kp": 10000.0, "ctpd.kd": 1000.0})
    mixed = [*plants[:2], wild, *plants[3:]]
    edges = _edges(wild)
    runs = runner.run_batch(mixed, math, bucket_edges=edges)
    results = [simulate(c) for c in mixed]
    assert results[2].status == runs[2].status == "diverged"
    assert _largest_difference(runs, results, edges) <= TOLERANCE[math]
    after = edges[:-1] > results[2].diverged_at
    assert after.any() and np.isnan(runs[2].extremes.error[:, after]).all()
    assert np.isfinite(runs[2].extremes.torque[:, 0]).all()
    # The lane swap that drops the diverged run keeps every other run's buckets.
    alone = runner.run_batch([*plants[:2], *plants[3:]], math, bucket_edges=edges)
    for run, reference in zip([*runs[:2], *runs[3:]], alone):
        assert np.array_equal(run.extremes.error, reference.extremes.error)
        assert np.array_equal(run.extremes.torque, reference.extremes.torque)


def test_the_buckets_leave_the_metrics_as_they_were():
    plants = _plants("antsmc", "sign", 3)
    plain = runner.run_batch(plants)
    bucketed = runner.run_batch(plants, bucket_edges=_edges(plants[0]))
    assert all(run.extremes is None for run in plain)
    for a, b in zip(plain, bucketed):
        assert dataclasses.asdict(a.metrics) == dataclasses.asdict(b.metrics)
        assert np.array_equal(a.state, b.state)


@pytest.mark.parametrize(("edges", "says"), [
    ([0.1], r"got \[0\.1\]"), ([[0.0, 0.1], [0.2, 0.3]], r"shape \(2, 2\)"),
    ([0.0, np.nan, 0.3], "nan"), ([0.0, 0.2, 0.2], "0.2, 0.2"), ([0.3, 0.0], r"\[0\.3, 0\. *\]"),
    ("soon", "'soon'"),
])  # fmt: skip
def test_bad_bucket_edges_are_refused_in_one_line(edges, says):
    with pytest.raises(
        ValueError, match="bucket_edges must be at least two finite, strictly ascending times"
    ) as raised:
        runner.run_batch(_plants("smc", "sign", 1), bucket_edges=edges)
    assert "\n" not in str(raised.value) and re.search(says, str(raised.value))


def test_a_cancel_stops_the_batch_between_chunks():
    plants = [p.with_values({"duration": 3.0}) for p in _plants("smc", "sign", 3)]
    checks = []

    def cancel() -> bool:
        checks.append(None)
        return len(checks) > 2

    runs = runner.run_batch(plants, bucket_edges=_edges(plants[0]), cancel=cancel)
    assert len(checks) == 3
    assert [run.status for run in runs] == ["cancelled"] * 3
    assert all(run.steps == 2 * runner.CHUNK_STEPS for run in runs)
    # The buckets of the steps run are kept, the others empty.
    reached = _edges(plants[0])[:-1] < 2 * runner.CHUNK_STEPS * plants[0].dt
    error = runs[0].extremes.error
    assert np.isfinite(error[:, reached]).all() and np.isnan(error[:, ~reached]).all()


def test_the_bucket_pass_is_vector_code():
    # Compiled here, uncached: numba shows no assembly of code loaded from its cache.
    bucket_pass = njit(error_model="numpy", fastmath=vector_laws.FLAGS)(kernel._bucket_pass.py_func)
    lanes = kernel.LANES
    bucket_pass(
        lanes,
        (0.0, 0.0, 0.0),
        np.zeros(12 * lanes),
        np.zeros(6 * lanes),
        np.zeros(kernel.EXTREMES_ROWS * lanes),
    )
    assembly = bucket_pass.inspect_asm(bucket_pass.signatures[0])
    # Packed compares (AVX-512: vcmpltpd into a mask, then masked moves) or minima /
    # maxima on ymm / zmm registers; with a run-time row offset the loop has only scalar
    # vminsd / vmaxsd.
    assert re.search(r"\bv(min|max|cmp[a-z]*)pd\s+[^\n]*%[yz]mm", assembly)


def test_a_user_laws_extremes_equal_its_scalar_runs():
    with laws_loaded_here():
        sims.laws.load_law(EXAMPLES / "ismc.py")
        plants = _plants("ismc", "sat", 3)
        edges = _edges(plants[0])
        runs = runner.run_batch(plants, bucket_edges=edges)
        results = [simulate(c) for c in plants]
    assert _largest_difference(runs, results, edges) <= TOLERANCE["libm"]


def test_the_panels_rows_have_the_scalar_rows_columns_and_count_a_divergence():
    from app.panels.robustness import plant_extremes, plant_row
    from sims.study.sweep import result_row

    plants = [p.with_values({"dt": 0.01}) for p in _plants("ctpd", "sign", 2)]
    wild = plants[1].with_values({"ctpd.kp": 10000.0, "ctpd.kd": 1000.0})
    configs = [plants[0], wild]
    runs = runner.run_batch(configs, bucket_edges=_edges(wild))
    for config, run in zip(configs, runs):
        row, expected = plant_row(config, run), result_row(config, simulate(config))
        assert list(row) == list(expected)
        assert row["status"] == expected["status"]
        np.testing.assert_equal(row["diverged_at"], expected["diverged_at"])  # NaN: not
        extremes = plant_extremes(run)
        assert extremes["Error"].dtype == np.float32 and extremes["Torque"].shape[0] == 3
    assert plant_row(wild, runs[1])["status"] == "diverged"
    with pytest.raises(ValueError, match="no bucket extremes"):
        plant_extremes(runner.run_batch(configs[:1])[0])


@pytest.mark.parametrize("n", [10, 50, 64, 70, 100, 200, 300, 500])
def test_the_panels_blocks_are_the_fewest_in_whole_vector_widths(n):
    from app.panels.robustness import block_size

    size = block_size(n)
    blocks = [min(size, n - start) for start in range(0, n, size)]
    assert len(blocks) == -(-n // kernel.LANES)  # the fewest blocks of at most LANES
    assert size <= kernel.LANES
    # Every block but the last is whole vector widths (200: 56, 56, 56, 32, not 4 x 50).
    assert all(block % runner.VECTOR_WIDTH == 0 for block in blocks[:-1]), blocks
