"""`python -m sims` (and the project's other commands): summaries, JSON keys, exit codes,
one-line errors, help that reads like the manual."""

import argparse
import importlib
import io
import json
import os
import re
import subprocess
import sys
import time
from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest

from app.replay import cli as replay_cli
from sims import integrator
from sims.cli.command import run_command
from sims.cli.main import EXIT_BROKEN_PIPE, main

RUN_KEYS = {
    "controller",
    "case",
    "dt",
    "duration",
    "status",
    "diverged_at",
    "alarms",
    "max_abs_error",
    "rms_error",
    "peak_torque",
    "peak_torque_initial",
    "chattering",
    "settle_time",
    "final_adaptive_gain",
    "wall_time_s",
    "steps",
}


def test_run_writes_exactly_the_documented_json_keys(tmp_path, capsys):
    path = tmp_path / "run.json"
    code = main(
        [
            "run",
            "--controller",
            "antsmc",
            "--case",
            "sat",
            "--duration",
            "6",
            "--set",
            "antsmc.g0=20",
            "--json",
            str(path),
            "--npz",
            str(tmp_path / "r.npz"),
        ]
    )
    assert code == 0
    data = json.loads(path.read_text())
    assert set(data) == RUN_KEYS
    assert data["status"] == "ok" and data["steps"] == 6000 and data["case"] == "sat"
    assert len(data["max_abs_error"]) == 3 and len(data["final_adaptive_gain"]) == 3
    assert "Proposed ANTSMC" in capsys.readouterr().out
    assert (tmp_path / "r.npz").stat().st_size > 1000


class CompilesOnFirstCall:
    """The simulation kernel as numba gives it on a first run after an install: its first
    call compiles (a cache miss, `COMPILE_S` of waiting), later calls run at once."""

    COMPILE_S = 1.0

    def __init__(self, kernel):
        self.kernel = kernel
        self.stats = SimpleNamespace(cache_misses=Counter(), cache_hits=Counter())

    def __call__(self, *arguments):
        if not self.stats.cache_misses:
            time.sleep(self.COMPILE_S)
            self.stats.cache_misses["the kernel's signature"] += 1
        return self.kernel(*arguments)


@pytest.mark.parametrize(
    "command", [["run", "--controller", "smc"], ["compare", "--controllers", "smc,sta"]]
)
def test_a_first_run_says_its_compile_apart_from_the_runs_time(command, monkeypatch, capsys):
    monkeypatch.setattr(integrator, "run_steps", CompilesOnFirstCall(integrator.run_steps))
    assert main([*command, "--duration", "0.5", "--set", "window_start=0.2"]) == 0
    out = capsys.readouterr().out
    times = [float(t) for t in re.findall(r"steps in ([0-9.]+) s", out)] or [
        float(t) for t in re.search(r"wall time \(s\) +(.*)", out)[1].split()
    ]
    assert times and max(times) < CompilesOnFirstCall.COMPILE_S  # 500 steps: milliseconds
    compiled = re.findall(r"^compiled the simulation kernel first: ([0-9.]+) s \(", out, re.M)
    assert len(compiled) == 1 and float(compiled[0]) >= CompilesOnFirstCall.COMPILE_S
    assert main([*command, "--duration", "0.5", "--set", "window_start=0.2"]) == 0
    assert "compiled" not in capsys.readouterr().out  # loaded: nothing to say


def test_controllers_without_adaptation_report_null_gain(tmp_path):
    path = tmp_path / "smc.json"
    assert main(["run", "--controller", "smc", "--duration", "6", "--json", str(path)]) == 0
    assert json.loads(path.read_text())["final_adaptive_gain"] is None


@pytest.mark.parametrize(
    "arguments, parameter",
    [
        (["--set", "antsmc.gamma=1.5"], "antsmc.gamma"),
        (["--set", "nope=1"], "nope"),
        (["--dt", "0"], "dt"),
        (["--set", "ntsmc.l=4"], "ntsmc.l"),
        (["--set", "eps"], "--set"),
        (["--set", "antsmc.g0=abc"], "antsmc.g0"),
        (["--controller", "pid"], "arguments"),
    ],
)
def test_invalid_input_exits_2_with_one_line_naming_the_parameter(arguments, parameter, capsys):
    assert main(["run", *arguments]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {parameter}")
    assert len(err.splitlines()) == 1


def test_invalid_input_from_a_real_shell_has_no_traceback():
    process = subprocess.run(
        [sys.executable, "-m", "sims", "run", "--set", "antsmc.kappa=-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert process.returncode == 2
    assert process.stderr.strip().splitlines() == [
        "error: antsmc.kappa: must be in (0, 100], got -1.0"
    ]
    assert "Traceback" not in process.stderr


def test_a_diverged_run_exits_3_and_still_writes_its_json(tmp_path):
    path = tmp_path / "bad.json"
    code = main(["run", "--dt", "0.01", "--set", "antsmc.upsilon=1000", "--json", str(path)])
    assert code == 3
    data = json.loads(path.read_text())
    assert data["status"] == "diverged" and 0 < data["diverged_at"] < 1.0


def test_compare_prints_all_three_controllers_side_by_side(capsys, tmp_path):
    assert (
        main(["compare", "--case", "sign", "--duration", "6", "--json", str(tmp_path / "c.json")])
        == 0
    )
    out = capsys.readouterr().out
    header = [line for line in out.splitlines() if "Proposed ANTSMC" in line][0]
    assert "SMC" in header and "NTSMC" in header
    assert "max |e| (rad) j3" in out and "chattering" in out
    assert set(json.loads((tmp_path / "c.json").read_text())) == {"antsmc", "smc", "ntsmc"}


def test_compare_takes_any_set_of_controllers_the_rivals_included(capsys, tmp_path):
    path = tmp_path / "c.json"
    arguments = ["compare", "--controllers", "antsmc,sta,ctpd", "--duration", "1", "--set",
                 "window_start=0.5", "--json", str(path)]  # fmt: skip
    assert main(arguments) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("case sign (Computed-torque PD: no switching), dt =")
    header = [line for line in out.splitlines() if "Proposed ANTSMC" in line][0]
    assert "Super-twisting" in header and "Computed-torque PD" in header
    assert "NTSMC" not in header.replace("ANTSMC", "")
    assert list(json.loads(path.read_text())) == ["antsmc", "sta", "ctpd"]


@pytest.mark.parametrize("names", ["antsmc,pid", "", " , "])
def test_compare_refuses_an_unknown_or_empty_controller_list_in_one_line(names, capsys):
    assert main(["compare", "--controllers", names, "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --controllers: must be a comma-")


@pytest.mark.parametrize("controller", ["sta", "ctpd"])
def test_run_takes_a_rival_and_refuses_its_gains_out_of_range(controller, capsys):
    assert main(["run", "--controller", controller, "--duration", "0.5", "--set",
                 "window_start=0.1"]) == 0  # fmt: skip
    assert capsys.readouterr().out.startswith(("Super-twisting, case sign", "Computed-torque PD, "
                                               "no switching"))  # fmt: skip
    gain = {"sta": "sta.k2", "ctpd": "ctpd.kd"}[controller]
    assert main(["run", "--controller", controller, "--set", f"{gain}=-1"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: {gain}: must be in (0, {'10000' if gain == 'sta.k2' else '1000'}], got -1.0"
    ]


def test_params_lists_every_parameter_with_its_range(capsys):
    assert main(["params"]) == 0
    out = capsys.readouterr().out
    assert "antsmc.gamma = 0.2" in out and "in (0, 1)" in out
    assert "antsmc.beta = None" in out and "tied to γ" in out


def test_config_file_is_loaded_before_set_overrides(tmp_path):
    from sims import SimulationConfig
    from sims.cli.base_flags import base_config
    from sims.cli.main import make_parser

    path = tmp_path / "tuned.json"
    path.write_text(
        SimulationConfig()
        .with_values({"antsmc.g0": 25.0, "antsmc.g1": 8.0, "case": "sat"})
        .to_json()
    )
    args = make_parser().parse_args(
        ["run", "--config", str(path), "--set", "antsmc.g1=9", "--duration", "8"]
    )
    config = base_config(args, {"controller": args.controller})
    assert (config.antsmc.g0, config.antsmc.g1, config.case, config.duration) == (
        25.0,
        9.0,
        "sat",
        8.0,
    )


def test_a_partial_config_file_changes_only_what_it_names(tmp_path):
    from sims import SimulationConfig
    from sims.cli.base_flags import base_config
    from sims.cli.main import make_parser
    from sims.presets import preset

    path = tmp_path / "g0.json"
    path.write_text('{"antsmc": {"g0": 25}}')
    args = make_parser().parse_args(["compare", "--preset", "paper_case_2", "--config", str(path)])
    assert base_config(args) == preset("paper_case_2").with_values({"antsmc.g0": 25.0})
    merged, names = SimulationConfig().with_json_overrides('{"dt": 0.002, "smc": {"c": 3}}')
    assert names == ("dt", "smc.c")
    assert merged == SimulationConfig().with_values({"dt": 0.002, "smc.c": 3.0})


@pytest.mark.parametrize(
    "content, parameter",
    [
        ('{"antsmc": {"g0": -1}}', "antsmc.g0"),
        ('{"antsmc": {"zeta": 1}}', "antsmc.zeta"),
        ("[1, 2]", "config"),
        ("{not json", "config"),
    ],
)
def test_a_bad_config_file_exits_2_with_one_line_naming_the_parameter(
    tmp_path, capsys, content, parameter
):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert main(["run", "--config", str(path), "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {parameter}")


def test_a_missing_config_file_exits_2(tmp_path, capsys):
    assert main(["run", "--config", str(tmp_path / "none.json")]) == 2
    assert "none.json" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_sweeps_and_tuning_start_from_the_same_base_flags_as_a_run(tmp_path, command):
    from sims.cli.base_flags import base_config
    from sims.cli.main import make_parser
    from sims.presets import preset

    path = tmp_path / "g0.json"
    path.write_text('{"antsmc": {"g0": 25}}')
    flags = [
        "--preset",
        "paper_case_1",
        "--config",
        str(path),
        "--case",
        "sat",
        "--set",
        "smc.c=3",
        "--out",
        str(tmp_path / "out"),
    ]
    args = make_parser().parse_args([command, *flags])
    assert base_config(args) == preset("paper_case_1").with_values(
        {"antsmc.g0": 25.0, "case": "sat", "smc.c": 3.0}
    )


def _run_into_closed_pipe(
    arguments: list[str], cwd, unbuffered: bool = True
) -> subprocess.CompletedProcess:
    """The real CLI with stdout a pipe whose reader is gone before the first write (the
    deterministic form of `| head -1` exiting early); stdout unbuffered (each print
    fails at once) or buffered (the flush fails)."""
    env = {name: value for name, value in os.environ.items() if name != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run(
            [sys.executable, "-m", "sims", *arguments],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=300,
            cwd=cwd,
            env=env,
        )
    finally:
        os.close(write_end)


@pytest.mark.parametrize("arguments, unbuffered, code", [
    (["params"], True, 141),
    (["params"], False, 141),
    (["compare", "--duration", "6"], True, 141),
    (["compare", "--duration", "6"], False, 141),
    (["--help"], True, 0),  # argparse itself ignores a failed write of the help
    (["--help"], False, 141),
])  # fmt: skip
def test_a_reader_that_closes_the_pipe_ends_the_command_quietly(arguments, unbuffered, code,
                                                                 tmp_path):  # fmt: skip
    process = _run_into_closed_pipe(arguments, tmp_path, unbuffered)
    assert process.stderr == ""
    assert process.returncode == code
    assert EXIT_BROKEN_PIPE == 141


def test_a_closed_stdout_does_not_cost_the_run_its_files(tmp_path):
    process = _run_into_closed_pipe(
        ["run", "--duration", "6", "--json", "run.json", "--npz", "run.npz"], tmp_path
    )
    assert (process.returncode, process.stderr) == (EXIT_BROKEN_PIPE, "")
    assert json.loads((tmp_path / "run.json").read_text())["steps"] == 6000
    assert (tmp_path / "run.npz").stat().st_size > 1000


def test_json_dash_prints_only_the_json_to_stdout_from_a_real_shell(tmp_path):
    process = subprocess.run([sys.executable, "-m", "sims", "run", "--duration", "6",
                              "--json", "-"], capture_output=True, text=True, timeout=300,
                             cwd=tmp_path)  # fmt: skip
    assert process.returncode == 0
    assert set(json.loads(process.stdout)) == RUN_KEYS
    assert "Proposed ANTSMC" in process.stderr  # the summary text moves out of the way
    assert list(tmp_path.iterdir()) == []  # no file named "-"


@pytest.mark.parametrize("arguments, keys", [
    (["compare", "--duration", "6"], {"antsmc", "smc", "ntsmc"}),
    (["bench", "--repeats", "5", "--numpy-steps", "20", "--sweep-runs", "0",
      "--batch-plants", "0"],
     {"steps_per_second", "speedup_vs_numpy", "compare_wall_s"}),
])  # fmt: skip
def test_every_json_flag_takes_dash_for_stdout(arguments, keys, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*arguments, "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert keys <= set(json.loads(captured.out))
    assert captured.err.strip()  # the command's own text, on stderr
    assert list(tmp_path.iterdir()) == []


def test_npz_and_replay_take_dash_for_stdout(tmp_path, monkeypatch, capsysbinary):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--duration", "6", "--npz", "-"]) == 0
    arrays = np.load(io.BytesIO(capsysbinary.readouterr().out))
    assert arrays["q"].shape[0] == 6001
    assert replay_cli(["--duration", "6", "--out", "-"]) == 0
    captured = capsysbinary.readouterr()
    assert captured.out.lstrip().lower().startswith(b"<!doctype html")
    assert b"wrote stdout" in captured.err
    assert list(tmp_path.iterdir()) == []


def test_only_one_output_can_be_stdout(capsys):
    assert main(["run", "--json", "-", "--npz", "-"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: --npz: only one output can be - (stdout); got --json, --npz"
    ]


def test_config_dash_reads_the_config_from_stdin(tmp_path):
    process = subprocess.run([sys.executable, "-m", "sims", "run", "--duration", "6",
                              "--config", "-", "--json", "-"],
                             input='{"case": "sat", "antsmc": {"g0": 25}}', capture_output=True,
                             text=True, timeout=300, cwd=tmp_path)  # fmt: skip
    assert process.returncode == 0
    assert json.loads(process.stdout)["case"] == "sat"


# --- One command-line style ----------------------------------------------------------------

COMMANDS = (
    "sims",
    "app",
    "app.replay",
    "bench.first_start",
    "bench.load_clients",
    "bench.soak",
    "bench.typed_latency",
    "bench.viser_wakeup_race",
)
SIMS_COMMANDS = ("run", "compare", "bench", "figures", "sweep", "tune", "params")


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """Every command's parser and every `python -m sims` subcommand's, by how it is typed."""
    parsers = {
        module: importlib.import_module(
            "sims.cli.main" if module == "sims" else "app.__main__" if module == "app" else module
        ).make_parser()
        for module in COMMANDS
    }
    commands = next(
        action
        for action in parsers["sims"]._actions
        if isinstance(action, argparse._SubParsersAction)
    )
    parsers.update({f"sims {name}": parser for name, parser in commands.choices.items()})
    return parsers


@pytest.mark.parametrize("module", COMMANDS)
def test_every_command_help_starts_with_the_command_as_typed(module):
    process = subprocess.run(
        [sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120
    )
    assert (process.returncode, process.stderr) == (0, "")
    assert process.stdout.startswith(f"usage: python -m {module} ")


def test_sims_help_lists_every_subcommand_with_a_one_line_summary(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["--help"])
    assert exited.value.code == 0
    help_text = capsys.readouterr().out
    listed = help_text[help_text.index("commands:") :].splitlines()[2:]
    entries = [line.split(maxsplit=1) for line in listed if not line.startswith(" " * 6)]
    assert [name for name, _ in entries] == list(SIMS_COMMANDS)
    assert all(len(summary) > 10 for _, summary in entries)
    first = help_text.split("\n\n")[1].splitlines()[0]
    assert "replay" not in first and first.startswith("`python -m sims`: ")


def test_the_replay_is_a_command_of_the_app_not_of_sims(capsys):
    assert main(["replay", "--out", "x.html"]) == 2
    assert capsys.readouterr().err.startswith("error: arguments: argument COMMAND: invalid")
    assert replay_cli(["--set", "antsmc.gamma=2", "--out", "x.html"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: antsmc.gamma: must be in (0, 1), got 2.0"
    ]


@pytest.mark.parametrize("typed, parser", sorted(_parsers().items()))
def test_every_flag_says_what_it_is_and_its_default(typed, parser):
    formatter = parser._get_formatter()
    for action in parser._actions:
        if not action.option_strings or action.default == argparse.SUPPRESS:
            continue
        assert action.help, f"{typed} {action.option_strings[0]} has no help"
        shown = formatter._expand_help(action)
        if action.default not in (None, False, []):
            assert "default" in shown, f"{typed} {action.option_strings[0]}: {shown}"
    assert parser.description, f"{typed} --help has no description"


@pytest.mark.parametrize("module, arguments, message", [
    ("app.__main__", ["--idle-pause", "-1"], "error: --idle-pause: must be >= 0 s"),
    ("app.__main__", ["--port", "70000"], "error: --port: must be in [0, 65535]"),
    ("app.__main__", ["--max-sessions", "0"], "error: --max-sessions: must be >= 1"),
    ("app.__main__", ["--port", "abc"], "error: arguments: argument --port: invalid int"),
    ("bench.first_start", ["--repeat", "0"], "error: arguments: argument --repeat: must be"),
    ("bench.load_clients", ["--url", "ws://example.org:80"], "error: --url: only loopback"),
    ("bench.soak", ["--minutes", "nan"], "error: arguments: argument --minutes: must be > 0"),
    ("bench.viser_wakeup_race", ["--buffers", "x"], "error: arguments: argument --buffers:"),
    ("bench.typed_latency", ["5"], "error: arguments: unrecognized arguments: 5"),
])  # fmt: skip
def test_bad_input_to_any_command_is_one_line_and_exit_2(module, arguments, message, capsys):
    parser = importlib.import_module(module).make_parser()
    assert run_command(parser, arguments) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message), err
