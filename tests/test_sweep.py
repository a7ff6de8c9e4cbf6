"""Sweeps on a real Dask cluster: every run exactly once with the metrics of a run made
alone, through worker loss, Ctrl-C and resume; bad specs refused before anything runs."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sims import preset, simulate
from sims.cli import main as cli
from sims.metric_table import COLUMNS, metric_values
from sims.study import engine, sweep, sweep_table

ROOT = Path(__file__).resolve().parents[1]
# Just past the 5 s metric window start: every metric exists, a run takes ~10-20 ms.
SHORT = 5.2


def _base(case: str = "sign"):
    return preset("paper_case_1" if case == "sign" else "paper_case_2").with_values(
        {
            "duration": SHORT,
            "mismatch.mass_error": 0.2,
            "mismatch.inertia_error": 0.2,
            "mismatch.payload": 5.0,
        }  # fmt: skip
    )


def _small_monte_carlo(n: int = 6) -> list:
    configs = []
    for controller in ("antsmc", "smc", "ntsmc"):
        configs += sweep.monte_carlo_plants(_base().with_values({"controller": controller}), n)
    return configs


def _assert_rows_equal_runs(table: pd.DataFrame, configs: list) -> None:
    """Every metric column of each row equals a run made here, bit for bit."""
    assert list(table["index"]) == list(range(len(configs)))
    for index, config in enumerate(configs):
        alone = metric_values(simulate(config))
        row = table.iloc[index]
        assert row["controller"] == config.controller
        np.testing.assert_array_equal(
            np.array([alone[c] for c in COLUMNS]), row[list(COLUMNS)].to_numpy(dtype=float),
            err_msg=f"run {index}",
        )  # fmt: skip
        assert sweep.config_of(row) == config


def _http_sockets(server) -> list[tuple[str, int]]:
    return [socket.getsockname()[:2] for socket in server._sockets.values()]


def test_no_dashboard_and_nothing_listens_beyond_loopback(client):
    # dashboard_address=None leaves out the dashboard (no /status page) but not the
    # scheduler's small HTTP server (health, metrics): it must be on loopback.
    scheduler = client.cluster.scheduler
    sockets = _http_sockets(scheduler.http_server)
    assert sockets and all(host == "127.0.0.1" for host, _ in sockets)
    with pytest.raises(urllib.error.HTTPError, match="404"):
        urllib.request.urlopen(f"http://127.0.0.1:{sockets[0][1]}/status", timeout=5)
    worker_sockets = client.run(lambda dask_worker: _http_sockets(dask_worker.http_server))
    assert all(host == "127.0.0.1" for s in worker_sockets.values() for host, _ in s)
    # The engine's own local cluster: no dashboard either, HTTP health only, loopback.
    own = engine.local_client().cluster.scheduler
    own_sockets = _http_sockets(own.http_server)
    assert all(host == "127.0.0.1" for host, _ in own_sockets)
    base = f"http://127.0.0.1:{own_sockets[0][1]}"
    assert urllib.request.urlopen(f"{base}/health", timeout=5).status == 200
    for path in ("/status", "/json/identity.json"):
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(base + path, timeout=5)


def test_the_cluster_is_on_loopback_with_two_worker_processes(client):
    workers = client.scheduler_info(n_workers=-1)["workers"]
    assert len(workers) == 2
    assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    pids = client.run(os.getpid)
    assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()


@pytest.mark.parametrize("granule, first", [(1, 100), (8, 96)])
def test_chunks_hold_whole_granules_and_the_first_are_sized_by_the_guess(client, granule, first):
    # `sorted` returns its chunk: each result list is one chunk. The guess of 0.01 s per
    # item makes a first chunk of 100 items a second, cut down to whole granules.
    sizes: list[int] = []
    engine.run_chunks(sorted, list(range(1000)), [1.0] * 1000,
                      lambda chunk: sizes.append(len(chunk)), client=client, granule=granule,
                      task_seconds=1.0, initial_seconds_per_weight=0.01)  # fmt: skip
    assert sum(sizes) == 1000
    assert sizes.count(first) >= engine.IN_FLIGHT_PER_THREAD * engine.worker_threads(client)
    assert all(size % granule == 0 for size in sizes), sizes


def test_metrics_are_bit_identical_alone_in_a_local_sweep_and_on_a_cluster(client, tmp_path):
    configs = _small_monte_carlo(3)
    on_cluster = sweep.run_configs(configs, client=client)
    by_address = sweep.run_configs(configs, scheduler=client.scheduler.address)
    local = sweep.run_configs(configs)  # the shared local cluster, started here
    _assert_rows_equal_runs(on_cluster, configs)
    metric_columns = [*COLUMNS, "status", "mismatch.seed", "noise.seed", "config"]
    pd.testing.assert_frame_equal(on_cluster[metric_columns], local[metric_columns])
    pd.testing.assert_frame_equal(on_cluster[metric_columns], by_address[metric_columns])
    # `python -m sims run` writes the same numbers.
    config = configs[4]
    argv = ["run", "--controller", config.controller, "--duration", str(SHORT),
            "--json", str(tmp_path / "alone.json")]  # fmt: skip
    for name, value in sweep.overrides(config).items():
        if name not in ("controller", "duration"):
            argv += ["--set", f"{name}={value}"]
    assert cli.main(argv) == 0
    alone = json.loads((tmp_path / "alone.json").read_text())
    row = local.iloc[4]
    for name in ("max_abs_error", "rms_error", "peak_torque_initial"):
        assert [row[f"{name}_{j}"] for j in (1, 2, 3)] == alone[name]
    assert row["chattering"] == alone["chattering"]


def test_monte_carlo_statistics_equal_those_of_runs_made_one_by_one(client):
    configs = _small_monte_carlo(8)
    table = sweep.run_configs(configs, client=client)
    summary = sweep_table.summary_table(table).set_index("controller")
    for controller in ("antsmc", "smc", "ntsmc"):
        runs = [simulate(c) for c in configs if c.controller == controller]
        worst = np.array([max(r.metrics.max_abs_error) for r in runs])
        chattering = np.array([r.metrics.chattering for r in runs])
        line = summary.loc[controller]
        assert line["runs"] == 8 and line["diverged_share"] == 0.0
        assert line["max_abs_error_median"] == np.median(worst)
        assert line["max_abs_error_p95"] == np.percentile(worst, 95)
        assert line["max_abs_error_worst"] == worst.max()
        assert line["chattering_median"] == np.median(chattering)


def test_every_controller_meets_the_same_plants():
    antsmc = sweep.monte_carlo_plants(_base().with_values({"controller": "antsmc"}), 5, seed=3)
    smc = sweep.monte_carlo_plants(_base().with_values({"controller": "smc"}), 8, seed=3)
    for a, s in zip(antsmc, smc[:5]):
        assert (a.mismatch, a.noise, a.disturbance) == (s.mismatch, s.noise, s.disturbance)
    assert len({p.mismatch.seed for p in smc}) == 8
    assert all(0.0 <= p.mismatch.payload <= 5.0 for p in smc)
    assert all(0.0 <= p.disturbance.scale <= 2.0 for p in smc)
    assert all(p.mismatch.mass_error == 0.2 for p in smc)
    other_seed = sweep.monte_carlo_plants(_base(), 5, seed=4)
    assert [p.mismatch.seed for p in other_seed] != [p.mismatch.seed for p in antsmc]


def test_grids_samples_and_product_axes_build_the_configs():
    spec = sweep.SweepSpec(
        base=_base(),
        grids=(sweep.parse_grid("antsmc.g0=5:50:10"), sweep.parse_grid("antsmc.gamma=0.1,0.2")),
        controllers=("antsmc", "smc"),
        cases=("sign", "sat"),
    )
    configs, design = sweep.build_sweep(spec)
    assert len(configs) == 2 * 2 * 10 * 2
    assert sorted(set(design["antsmc.g0"])) == pytest.approx(np.linspace(5, 50, 10).tolist())
    assert {c.case for c in configs} == {"sign", "sat"}
    assert all(c.antsmc.g0 == g for c, g in zip(configs, design["antsmc.g0"]))
    sampled = sweep.SweepSpec(
        base=_base(), samples=(sweep.parse_sample("antsmc.g0=5:50"),
                               sweep.parse_sample("antsmc.kappa=0.01:1:log")),
        n_samples=64, design="sobol", seed=1, monte_carlo=3,
    )  # fmt: skip
    configs, design = sweep.build_sweep(sampled)
    assert len(configs) == 64 * 3
    kappa = design["antsmc.kappa"].to_numpy()
    assert kappa.min() >= 0.01 and kappa.max() <= 1.0
    # Log-uniform: about half the points below the geometric midpoint 0.1.
    assert 0.35 < np.mean(kappa < 0.1) < 0.65
    assert list(design["plant"][:6]) == [0, 1, 2, 0, 1, 2]
    again, _ = sweep.build_sweep(sampled)
    assert again == configs
    for name in ("lhs", "uniform"):
        points = sweep.design_points(sweep.SweepSpec(base=_base(), samples=sampled.samples,
                                                     n_samples=16, design=name))  # fmt: skip
        assert len(points) == 16 and all(5 <= p["antsmc.g0"] <= 50 for p in points)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_a_saved_table_reloads_with_its_metadata_and_rows_become_configs(client, tmp_path,
                                                                         suffix):  # fmt: skip
    spec = sweep.SweepSpec(base=_base(), grids=(sweep.parse_grid("antsmc.g0=10,20"),),
                           monte_carlo=2)  # fmt: skip
    configs, _ = sweep.build_sweep(spec)
    table = sweep.run_sweep(spec, client=client)
    path = tmp_path / f"table{suffix}"
    sweep_table.write_table(table, path, base=spec.base, spec=spec.to_dict())
    loaded = sweep_table.read_table(path)
    assert loaded.attrs["base_config"] == spec.base
    assert sweep.SweepSpec.from_dict(loaded.attrs["sweep_spec"], spec.base) == spec
    pd.testing.assert_frame_equal(loaded, table, check_dtype=False, check_exact=True)
    assert [sweep.config_of(row) for _, row in loaded.iterrows()] == configs


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--grid", "antsmc.nope=1,2"], "--grid antsmc.nope=1,2"),
        (["--grid", "antsmc.g0=0:50:10"], "--grid antsmc.g0=0:50:10"),
        (["--grid", "antsmc.g0=5:50:0"], "--grid antsmc.g0=5:50:0"),
        (["--grid", "antsmc.g0="], "--grid antsmc.g0="),
        (["--grid", "antsmc.g0=1,,2"], "--grid antsmc.g0=1,,2"),
        (["--sample", "antsmc.g0=50:5", "--samples", "8"], "--sample antsmc.g0=50:5"),
        (["--sample", "antsmc.g0=5:5000", "--samples", "8"], "--sample antsmc.g0=5:5000"),
        (["--sample", "antsmc.g0=5:50"], "--samples"),
        (["--sample", "antsmc.g0=5:50", "--samples", "8", "--design", "halton"], "--design"),
        (
            [
                "--monte-carlo",
                "300",
                "--grid",
                "antsmc.g0=1:100:100",
                "--grid",
                "antsmc.g1=1:100:10",
            ],
            "300,000 runs exceed",
        ),  # fmt: skip
        (["--controllers", "antsmc,pid"], "--controllers"),
        (["--cases", "sign,tanh"], "--cases"),
        (["--out", "table.xlsx"], "--out"),
        (["--resume"], "--resume"),
        (["--set", "antsmc.g0=-1"], "antsmc.g0"),
    ],
)
def test_a_bad_spec_exits_2_with_one_line_before_anything_runs(argv, names, monkeypatch,
                                                                capsys):  # fmt: skip
    def refuse(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(engine, "run_chunks", refuse)
    assert cli.main(["sweep", "--preset", "paper_case_1", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and names in err, err


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_writes_the_finished_rows_exits_130_and_resume_completes(tmp_path):
    RUNS = 1200  # noqa: N806
    out = tmp_path / "mc.parquet"
    # The signal must come while the sweep runs. Rows come back a chunk at a time and the
    # first progress line past 0 is at a tenth: the first chunks hold 125 four-second runs
    # (the engine's first guess of their cost makes them about a second long), so that
    # line leaves nine tenths, ~4 CPU-s here, still to run. (With 600 one-second runs,
    # chunks of 150 and all of them in flight at once, a fresh CI run finished every run
    # before the signal.) Every run beyond that margin would cost the resume its time too.
    argv = ["sweep", "--preset", "paper_case_1", "--duration", "4", "--set", "window_start=2",
            "--set", "mismatch.mass_error=0.2", "--controllers", "antsmc,smc",
            "--monte-carlo", str(RUNS // 2), "--out", str(out)]  # fmt: skip
    # A new session, signalled as a whole: what Ctrl-C at a terminal does (the local
    # workers get the SIGINT too).
    # SIGINT is reset to its default in the child: a command started in the background of
    # a non-interactive shell (how a CI script may run this suite) inherits it ignored,
    # and Python then leaves it ignored (seen here: the sweep ran to its end).
    process = subprocess.Popen([sys.executable, "-m", "sims", *argv], cwd=ROOT, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True,
                               preexec_fn=_default_sigint)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = process.stderr.readline()
            assert line, "the sweep ended before any progress"
            if "runs/s" in line and not line.split("]")[1].strip().startswith("0/"):
                break
        os.killpg(process.pid, signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    partial = sweep_table.read_table(out)
    assert 0 < len(partial) < RUNS and partial["index"].is_unique
    assert (partial["status"] == "ok").all()

    assert cli.main([*argv, "--resume", "--quiet"]) == 0
    full = sweep_table.read_table(out)
    assert list(full["index"]) == list(range(RUNS))
    kept = full.set_index("index").loc[partial["index"]].reset_index()
    pd.testing.assert_frame_equal(kept, partial)
    spec = sweep.SweepSpec.from_dict(full.attrs["sweep_spec"], full.attrs["base_config"])
    configs, _ = sweep.build_sweep(spec)
    resumed = sorted(set(range(RUNS)) - set(partial["index"]))[:3]
    rows = full.iloc[resumed].assign(index=range(3))
    _assert_rows_equal_runs(rows, [configs[i] for i in resumed])


def test_resume_refuses_a_table_of_another_sweep(tmp_path, capsys):
    out = tmp_path / "one.csv"
    sweep_table.write_table(pd.DataFrame({"index": []}), out, base=_base(), spec={})
    assert cli.main(["sweep", "--preset", "paper_case_1", "--out", str(out), "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_no_row(client):
    configs = _small_monte_carlo(60)
    killed: list[int] = []

    def kill_a_busy_worker(rows: pd.DataFrame) -> None:
        if killed:
            return
        busy = [address for address, keys in client.processing().items() if keys]
        pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    table = sweep.run_configs(configs, client=client, on_rows=kill_a_busy_worker)
    assert killed and killed[0] not in client.run(os.getpid).values()
    assert list(table["index"]) == list(range(len(configs)))
    assert (table["status"] == "ok").all()
    reference = sweep.run_configs(configs, client=client)
    columns = [*COLUMNS, "config"]
    pd.testing.assert_frame_equal(table[columns], reference[columns])
    assert not math.isnan(table["max_abs_error_1"].max())


@pytest.mark.slow
def test_the_bench_sweep_section_reports_its_figures():
    from sims.benchmarks import sweep as bench_sweep

    figures = bench_sweep.measure(runs=24, scaling_runs=8)
    assert figures["runs"] == 24 and figures["wall_s"] > 0 and figures["runs_per_s"] > 0
    assert figures["overhead"] > -1.0  # wall x workers over kernel time, minus one
    assert "1" in figures["scaling"]["runs_per_s"] and figures["scaling"]["ratio_2_over_1"] > 0
    assert "runs/s" in bench_sweep.report(figures)


def test_a_closed_stdout_does_not_cost_the_sweep_its_table(tmp_path, monkeypatch):
    def finished_rows(spec, *, built, **kwargs):
        configs, design = built
        return design.assign(controller=[c.controller for c in configs], status="ok")

    monkeypatch.setattr(sweep, "run_sweep", finished_rows)
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader of `sims sweep ... | head` is gone
    with open(write_end, "w", buffering=1) as closed_stdout:  # each line written at once
        monkeypatch.setattr(sys, "stdout", closed_stdout)
        code = cli.main(["sweep", "--preset", "paper_case_1", "--monte-carlo", "3", "--quiet",
                         "--out", str(tmp_path / "mc.csv")])  # fmt: skip
        monkeypatch.undo()
    assert code == cli.EXIT_BROKEN_PIPE
    assert list(sweep_table.read_table(tmp_path / "mc.csv")["plant"]) == [0, 1, 2]


def test_monte_carlo_rows_carry_what_the_plant_they_ran_drew(client, tmp_path):
    from sims.robots.puma560 import parameters as puma560
    from sims.simulation import plant_model

    spec = sweep.SweepSpec(base=_base(), monte_carlo=4, seed=7, controllers=("antsmc", "smc"))
    path = tmp_path / "mc.parquet"
    sweep_table.write_table(sweep.run_sweep(spec, client=client), path)
    table = sweep_table.read_table(path)
    assert set(sweep.MONTE_CARLO_COLUMNS) <= set(table.columns)
    mass = table[[f"mass_scale_{i}" for i in range(1, 7)]].to_numpy()
    inertia = table[[f"inertia_scale_{i}" for i in range(1, 7)]].to_numpy()
    for scales in (mass, inertia):  # +-20 %; 4 plants x 6 links drawn, each run twice
        assert ((scales >= 0.8) & (scales <= 1.2)).all()
        assert len(np.unique(scales)) == scales.size // 2
    for (_, row), mass_scale, inertia_scale in zip(table.iterrows(), mass, inertia):
        config = sweep.config_of(row)  # the config this row ran
        model = plant_model(config)
        assert row["mismatch.payload"] == config.mismatch.payload
        assert row["disturbance.scale"] == config.disturbance.scale
        link_mass = puma560.LINK_MASS * mass_scale
        assert model[1, puma560.MASS] == link_mass[1]
        wrist = link_mass[2:].sum() + row["mismatch.payload"]  # links 3-6 and the payload
        assert model[2, puma560.MASS] == pytest.approx(wrist, rel=1e-14)
        np.testing.assert_array_equal(
            model[:2, puma560.I_XX : puma560.I_ZZ + 1],
            puma560.LINK_INERTIA[:2] * inertia_scale[:2, None],
        )
    # Common random numbers: plant i drew the same for both controllers.
    assert (table.groupby("plant")[list(sweep.MONTE_CARLO_COLUMNS[1:])].nunique() == 1).all().all()


def test_the_sweep_command_runs_a_monte_carlo_on_the_batch_kernel(client, tmp_path):
    tables = {}
    for kernel in ("scalar", "batch"):
        out = tmp_path / f"mc_{kernel}.csv"
        code = cli.main(
            [
                "sweep",
                "--preset",
                "paper_case_2",
                "--duration",
                str(SHORT),
                "--set",
                "mismatch.mass_error=0.2",
                "--monte-carlo",
                "4",
                "--controllers",
                "smc,antsmc",
                "--kernel",
                kernel,
                "--quiet",
                "--scheduler",
                client.scheduler.address,
                "--out",
                str(out),
            ]
        )
        assert code == 0
        tables[kernel] = sweep_table.read_table(out)
    scalar, batch = tables["scalar"], tables["batch"]
    assert list(batch.columns) == list(scalar.columns)
    assert (batch["status"] == "ok").all() and len(batch) == 8
    metrics = [c for c in scalar.columns if c in COLUMNS]
    np.testing.assert_allclose(
        batch[metrics].to_numpy(float), scalar[metrics].to_numpy(float), rtol=1e-8, atol=0
    )  # docs/batch.md: saturation within 1e-8
