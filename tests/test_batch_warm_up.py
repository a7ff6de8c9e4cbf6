"""The batch kernels' warm-up: `python -m sims.batch.warm_up`, the cache check, and the
dashboard's load of a law's kernel, which leaves a compile to a child process."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

import sims.laws
from app.runtime import background
from sims.batch import runner, warm_up
from sims.presets import paper_case_1
from tests.user_laws import EXAMPLES, laws_loaded_here

CTPD = paper_case_1().with_values({"controller": "ctpd"})
REAL_COMPILE_IN_CHILD = warm_up.compile_in_child


def test_the_warm_up_runs_a_batch_of_each_law_and_refuses_an_unknown_name(capsys):
    assert set(warm_up.warm_up(("vector",), ("smc", "ctpd"))) == {
        ("vector", "smc"),
        ("vector", "ctpd"),
    }
    assert warm_up.main(["--math", "vector,fast"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --math: must be a comma-separated list of vector, libm, got 'vector,fast'"
    )
    assert warm_up.main(["--laws", "smc,pid"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --laws: must be a comma-separated list "
        "of antsmc, smc, ntsmc, sta, ctpd, got 'smc,pid'"
    )


def test_the_cache_check_sees_a_compiled_kernel_and_not_an_empty_cache(tmp_path):
    runner.load_kernel(CTPD)  # compiled into the cache, or loaded from it
    assert runner.kernel_cached(CTPD)
    check = (
        "from sims.batch.runner import kernel_cached; from sims.presets import paper_case_1;"
        " print(kernel_cached(paper_case_1()))"
    )
    empty = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                           env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)},
                           check=True)  # fmt: skip
    assert empty.stdout.strip() == "False"


def test_the_child_compile_runs_the_warm_up_and_a_stop_ends_it():
    runner.load_kernel(CTPD)  # in the cache: the child only loads it (~1.5 s)
    assert warm_up.compile_in_child(["ctpd"])
    started = time.monotonic()
    assert not warm_up.compile_in_child(["ctpd"], stop=lambda: True)
    assert time.monotonic() - started < 5.0  # killed at the first poll, not waited for


@pytest.fixture
def recorded(monkeypatch):
    """The dashboard's load with nothing loaded or cached, its calls recorded."""
    calls: list[tuple] = []
    monkeypatch.setattr(runner, "kernel_loaded", lambda config, math="vector": False)
    monkeypatch.setattr(runner, "kernel_cached", lambda config, math="vector": False)
    monkeypatch.setattr(
        warm_up,
        "compile_in_child",
        lambda names, math="vector", stop=None, robot="puma560": calls.append(("child", *names)),
    )
    monkeypatch.setattr(
        runner,
        "load_kernel",
        lambda config, math="vector": calls.append(("here", config.controller)),
    )
    return calls


def test_the_dashboard_leaves_an_uncached_built_in_kernel_to_a_child_then_loads_it(recorded):
    background.load_batch_kernel(CTPD, stopped=lambda: False)
    assert recorded == [("child", "ctpd"), ("here", "ctpd")]


def test_a_stopped_load_loads_nothing_here(recorded):
    background.load_batch_kernel(CTPD, stopped=lambda: True)
    assert ("here", "ctpd") not in recorded


def test_a_user_laws_kernel_is_left_to_a_child_that_loads_the_law_file(recorded, monkeypatch):
    commands = []

    class Child:  # what Popen gives: a child that has exited
        returncode = 0

        def __init__(self, command, **options):
            commands.append(command)

        def poll(self):
            return 0

        def communicate(self):
            return b"", b""

    monkeypatch.setattr(warm_up, "compile_in_child", REAL_COMPILE_IN_CHILD)
    monkeypatch.setattr(warm_up.subprocess, "Popen", Child)
    with laws_loaded_here():
        name = sims.laws.load_law(EXAMPLES / "ismc.py").name
        background.load_batch_kernel(
            paper_case_1().with_values({"controller": name}), stopped=lambda: False
        )
    assert commands == [
        [
            sys.executable,
            "-m",
            "sims.batch.warm_up",
            "--math",
            "vector",
            "--law",
            str(EXAMPLES / "ismc.py"),
            "--laws",
            name,
        ]
    ]
    assert recorded == [("here", name)]


def test_the_warm_up_loads_a_law_file_and_compiles_its_kernel(capsys):
    # The child's command line, run here: the law set's kernel (cached by the user-law
    # batch tests before; else compiled now).
    with laws_loaded_here():
        assert warm_up.main(["--law", str(EXAMPLES / "ismc.py"), "--laws", "ismc"]) == 0
        assert runner.kernel_cached(paper_case_1().with_values({"controller": "ismc"}))
    assert capsys.readouterr().out.startswith("batch kernel ismc (vector): ")
    assert warm_up.main(["--law", str(EXAMPLES / "missing.py")]) == 2
    assert capsys.readouterr().err.startswith("error: --law: ")


def test_the_warm_up_of_a_law_file_compiles_that_laws_kernel_and_its_help_names_it(
    monkeypatch, capsys
):
    compiled = []
    monkeypatch.setattr(
        warm_up,
        "warm_up",
        lambda maths, names, robot=None: compiled.append((tuple(maths), tuple(names))) or {},
    )
    ismc = str(EXAMPLES / "ismc.py")
    with laws_loaded_here():
        assert warm_up.main(["--law", ismc]) == 0
        assert compiled == [(("vector",), ("ismc",))]  # the law given, not the built-ins
        assert warm_up.main([]) == 0  # no law: the built-ins
        assert compiled[-1] == (("vector",), ("antsmc", "smc", "ntsmc", "sta", "ctpd"))
        with pytest.raises(SystemExit):
            warm_up.main(["--law", ismc, "--help"])
    laws_help = " ".join(capsys.readouterr().out.split("--laws LAWS")[-1].split())
    assert laws_help.startswith(
        "comma-separated, of antsmc, smc, ntsmc, sta, ctpd, ismc "
        "(default: the laws of --law, else the built-ins)"
    )
