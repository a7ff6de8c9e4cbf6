"""User laws from the command lines (`python -m sims ... --law`, `python -m app --law`),
on Dask workers, and never from a link or an upload."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.sharing import links
from sims import SimulationConfig
from sims.cli.main import main
from tests.user_laws import EXAMPLES, law_file, laws_loaded_here

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _run(*arguments: str, module: str = "sims") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *arguments],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_run_with_a_law_writes_its_summary_and_takes_its_gains(tmp_path):
    out = tmp_path / "run.json"
    done = _run(
        "run",
        "--law",
        "examples/ismc.py",
        "--controller",
        "ismc",
        "--case",
        "sat",
        "--duration",
        "2",
        "--set",
        "window_start=1",
        "--set",
        "ismc.k=30",
        "--json",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("Integral SMC, case sat")
    summary = json.loads(out.read_text())
    assert summary["controller"] == "ismc" and summary["status"] == "ok"
    again = _run(
        "run",
        "--law",
        "examples/ismc.py",
        "--controller",
        "ismc",
        "--case",
        "sat",
        "--duration",
        "2",
        "--set",
        "window_start=1",
        "--json",
        str(out),
    )
    assert json.loads(out.read_text())["max_abs_error"] != summary["max_abs_error"], again.stderr


def test_a_law_numba_cannot_compile_is_one_line_and_exit_2(tmp_path):
    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            return e.foo, 0.0, 0.0, 0.0
    """,
    )
    done = _run("run", "--law", str(path), "--controller", "testlaw")
    assert done.returncode == 2
    assert done.stderr == (
        f"error: --law: {path}: line 10: numba cannot compile control: "
        "Unknown attribute 'foo' of type float64\n"
    )


def test_a_law_that_raises_fails_the_run_in_one_line_with_exit_4(tmp_path):
    path = law_file(
        tmp_path,
        """
        def control(e, ed, qdd_des, x1, x2, case, eps, k):
            if abs(e) < 0.3:
                raise ValueError("the error came within 0.3 rad")
            return qdd_des - 2.0 * k * ed - k * k * e, ed, 0.0, 0.0
    """,
        name="raiser",
    )
    done = _run(
        "run",
        "--law",
        str(path),
        "--controller",
        "raiser",
        "--duration",
        "2",
        "--set",
        "window_start=1",
    )
    assert done.returncode == 4
    assert done.stderr == "error: a run failed: ValueError: the error came within 0.3 rad\n"


def test_the_dashboard_refuses_to_start_with_a_bad_law_in_one_line(tmp_path):
    path = tmp_path / "nolaw.py"
    path.write_text("NAME = 'nolaw'\n")
    done = _run("--law", str(path), "--port", "0", module="app")
    assert done.returncode == 2
    assert done.stderr.startswith(f"error: --law: {path}: missing TITLE (")
    assert done.stderr.count("\n") == 1 and "missing control (" in done.stderr


def test_a_sweep_with_a_law_runs_on_the_local_dask_workers(tmp_path, capsys):
    table = tmp_path / "sweep.csv"
    with laws_loaded_here():
        assert (
            main(
                [
                    "sweep",
                    "--law",
                    str(EXAMPLES / "ismc.py"),
                    "--controllers",
                    "ismc,smc",
                    "--grid",
                    "ismc.k=10,30",
                    "--duration",
                    "0.5",
                    "--set",
                    "window_start=0.2",
                    "--out",
                    str(table),
                    "--quiet",
                ]
            )
            == 0
        )
    rows = table.read_text().splitlines()
    header = rows[0].split(",")
    controllers = [row.split(",")[header.index("controller")] for row in rows[1:]]
    assert sorted(controllers) == ["ismc", "ismc", "smc", "smc"]


@pytest.mark.parametrize(
    "query", ["controller=examples/ismc.py", "law=examples/ismc.py", "controller=ismc", "ismc.k=10"]
)
def test_no_link_can_name_a_law_file(query):
    try:
        link = links.parse_query(query)
    except links.LinkError as error:
        assert "\n" not in str(error)
    else:  # a key that is no setting is not read at all
        assert link.config == SimulationConfig.from_dict(links.sims.preset(link.preset).to_dict())


@pytest.mark.parametrize(
    "upload",
    [
        '{"controller": "examples/ismc.py"}',
        '{"law": "examples/ismc.py"}',
        '{"user_gains": [["ismc", {"k": 1}]]}',
    ],
)
def test_no_config_upload_can_name_a_law_file(upload):
    with pytest.raises(links.ConfigError) as raised:
        SimulationConfig().with_json_overrides(upload)
    assert "\n" not in str(raised.value)


RUN_AND_COUNT = """
import sys
import sims
from sims import integrator
sims.load_law(sys.argv[1])
result = sims.simulate(sims.SimulationConfig(controller="ismc", duration=0.1, window_start=0))
stats = integrator.run_steps.stats
print(result.status, stats.cache_misses.total(), stats.cache_hits.total())
"""


def test_a_law_compiles_once_and_later_starts_load_it_from_the_disk_cache(tmp_path):
    env = {**ENV, "SIMS_CACHE_DIR": str(tmp_path / "cache")}

    def start(law: Path) -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", RUN_AND_COUNT, str(law)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.split()

    law = tmp_path / "ismc.py"
    law.write_text((EXAMPLES / "ismc.py").read_text())
    assert start(law) == ["ok", "1", "0"]  # compiled
    assert start(law) == ["ok", "0", "1"]  # loaded from the cache
    source = law.read_text()
    edited = re.sub(
        r'default=20\.0,(\s+)words="switching', r'default=25.0,\1words="switching', source
    )
    assert edited != source  # the switching gain's default, whatever the layout
    law.write_text(edited)
    assert start(law) == ["ok", "1", "0"]  # an edited law is a new kernel, not a stale one
    assert len(list((tmp_path / "cache").iterdir())) == 4  # two laws, their two kernels


def test_a_replay_with_a_law_shows_it_beside_the_chosen_controllers(tmp_path):
    out = tmp_path / "replay.html"
    done = _run(
        "--law",
        "examples/ismc.py",
        "--controllers",
        "antsmc,ismc",
        "--duration",
        "1",
        "--set",
        "window_start=0.5",
        "--out",
        str(out),
        module="app.replay",
    )
    assert done.returncode == 0, done.stderr
    page = out.read_text()
    assert (
        "<title>Vo &amp; Kang (2018) replay: Case 1, sign(s): Proposed ANTSMC, "
        "Integral SMC</title>" in page
    )
    assert "<th>Integral SMC</th>" in page  # its column of the metrics table
    unknown = _run("--controllers", "antsmc,ismc", "--out", str(out), module="app.replay")
    assert unknown.returncode == 2
    assert unknown.stderr.strip().splitlines() == [
        "error: --controllers: must be a comma-separated list of antsmc, smc, ntsmc, sta, "
        "ctpd, got 'antsmc,ismc'"
    ]
