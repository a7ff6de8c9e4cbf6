"""The commands on every built-in law's batch kernel: the bench's kernel rows of each
controller, and a sweep and a tuning study of the rivals.

A file of their own, apart from tests/test_cli.py: on a fresh clone every batch kernel is
cold (8-22 s of a core each; 20-45 s when each law's passes held the dynamics) and CI's
warm-up (`.ci/run`) compiles them beside the first tests. pytest-xdist (`--dist loadfile`)
hands out the files with the most tests first, so test_cli.py starts the run, where these
two waited for those compiles (70-145 s of a test process); a file of two starts near the
end, and finds them done."""

import json

import pytest

from sims.cli.main import main
from sims.controllers import ALL_CONTROLLERS, CONTROLLERS, RIVALS


def test_sweep_and_tune_take_the_rivals(tmp_path, capsys):
    table = tmp_path / "sweep.csv"
    assert main(["sweep", "--controllers", "sta,ctpd", "--duration", "0.5", "--set",
                 "window_start=0.1", "--out", str(table), "--quiet"]) == 0  # fmt: skip
    rows = [line.split(",") for line in table.read_text().splitlines()]
    assert rows[0][1] == "controller" and [row[1] for row in rows[1:]] == ["sta", "ctpd"]
    out = tmp_path / "tune"
    assert main(["tune", "--controller", "ctpd", "--trials", "2", "--population", "2",
                 "--duration", "0.5", "--set", "window_start=0.1", "--max-torque", "none",
                 "--out", str(out), "--quiet"]) == 0  # fmt: skip
    front = (out / "front.csv").read_text().splitlines()
    assert front[0].startswith("controller,case,trial,ctpd.kp,ctpd.kd,")
    assert all(line.startswith("ctpd,sign,") for line in front[1:]) and len(front) > 1


def test_bench_writes_its_figures(tmp_path):
    path = tmp_path / "bench.json"
    # The sweep section has its own test (tests/test_sweep.py): here the kernel figures,
    # and the batch section's kernel rows on a few plants (its Monte Carlo and tuning
    # figures are the sweep's and the tuner's code, tested there).
    assert (
        main(
            [
                "bench",
                "--repeats",
                "5",
                "--numpy-steps",
                "20",
                "--sweep-runs",
                "0",
                "--batch-plants",
                "4",
                "--batch-monte-carlo",
                "0",
                "--batch-trials",
                "0",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    data = json.loads(path.read_text())
    # A row per controller of the table, the paper's three first.
    assert list(data["steps_per_second"]) == [*CONTROLLERS, *RIVALS]
    assert set(data["steps_per_second"]) == set(ALL_CONTROLLERS)
    assert data["speedup_vs_numpy"] > 1.0  # the compiled kernel beats the NumPy loop
    assert data["compare_wall_s"] > 0 and data["numpy_steps_per_second"] > 0
    kernel_rows = data["batch"]["kernel"]
    assert list(kernel_rows) == list(ALL_CONTROLLERS) and data["batch"]["plants"] == 4
    for row in kernel_rows.values():
        assert row["batch"] > 0 and row["ratio"] == pytest.approx(row["batch"] / row["scalar"])
