"""The one command-line style of every command of the project (`python -m sims`,
`python -m app`, `python -m app.replay`, `python -m bench.*`).

argparse, with the program named as it is typed; `--help` prints the command's manual
text (its module docstring, examples kept as written) and every flag's default; bad
input is one line on stderr naming the flag or parameter, with exit code 2; `-` as an
output PATH writes that output to stdout and the command's other text to stderr; a
reader that closes the pipe early (`| head`) ends the command quietly with code 141.
When a user law is loaded (`--law`, docs/laws.md), a run it fails by raising ends the
command with its message in one line and code 4.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Sequence

from sims.parameters import ConfigError

EXIT_INVALID, EXIT_DIVERGED, EXIT_FAILED = 2, 3, 4
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # what a shell reports for a tool SIGPIPE killed
STDOUT = "-"  # an output PATH that means stdout


class ManualFormatter(argparse.RawDescriptionHelpFormatter):
    """Help as the manual writes it: descriptions kept as written, and each flag's default
    appended unless its help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        unset = default is None or default is False or default == [] or default == argparse.SUPPRESS
        if unset or not action.option_strings or "default" in text:
            return text
        return f"{text} (default: %(default)s)"


class CommandParser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line (exit code 2) and helps as the manual."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", ManualFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ConfigError("arguments", message)


def manual_parser(prog: str, doc: str | None) -> CommandParser:
    """A command's parser: `prog` as typed, its module docstring as the description."""
    return CommandParser(prog=prog, description=(doc or "").strip())


def calling(function: Callable[..., int | None]) -> Callable[[argparse.Namespace], int]:
    """A handler calling `function` with the flags of its parameters' names (a None it
    returns is exit code 0)."""
    names = tuple(inspect.signature(function).parameters)

    def handler(args: argparse.Namespace) -> int:
        return function(**{name: getattr(args, name) for name in names}) or 0

    return handler


def _stdout_flag(args: argparse.Namespace) -> str | None:
    """The output flag given as `-`, if any (at most one: stdout carries one output)."""
    flags = getattr(args, "stdout_flags", {})
    chosen = [name for name in flags if getattr(args, name) == STDOUT]
    if len(chosen) > 1:
        options = ", ".join(f"--{name}" for name in chosen)
        raise ConfigError(f"--{chosen[1]}", f"only one output can be - (stdout); got {options}")
    return chosen[0] if chosen else None


def _handle(args: argparse.Namespace) -> int:
    """Run the command; an output given as `-` is written to a temporary file the command
    sees as its PATH, then copied to stdout, and the command's own text goes to stderr."""
    args.to_stdout = _stdout_flag(args)
    if args.to_stdout is None:
        return args.handler(args)
    with tempfile.TemporaryDirectory(prefix="sims-stdout-") as folder:
        path = os.path.join(folder, "stdout" + args.stdout_flags[args.to_stdout])
        setattr(args, args.to_stdout, path)
        with contextlib.redirect_stdout(sys.stderr):
            code = args.handler(args)
        sys.stdout.flush()
        with open(path, "rb") as output:
            shutil.copyfileobj(output, sys.stdout.buffer)
    return code


def run_command(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse `argv` and call the parsed `handler(args)`; its exit code.

    A parser (or subcommand) sets `handler` with `set_defaults`, and `stdout_flags`
    ({dest: file suffix}) for its output PATHs that take `-`.
    """
    try:
        try:
            return _handle(parser.parse_args(argv))
        finally:  # also after --help: flushed here, not at exit, so a closed pipe is caught
            sys.stdout.flush()
    except BrokenPipeError:
        # The reader stopped (`| head`): quiet, and nothing left to flush at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        print(f"error: {where}{error.strerror or error}", file=sys.stderr)
        return EXIT_INVALID
    except Exception as error:
        if not _user_laws_loaded():
            raise  # the project's own bug: its traceback
        print(f"error: a run failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_FAILED


def _user_laws_loaded() -> bool:
    laws = sys.modules.get("sims.laws")  # None: never imported, no law loaded
    return laws is not None and bool(laws.loaded())


def bounded(
    kind: Callable[[str], float], low: float, strict: bool = False
) -> Callable[[str], float]:
    """An argparse `type`: a number of `kind` (int or float) >= `low` (> with `strict`);
    anything else is one line saying the range."""
    relation = ">" if strict else ">="

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expects {relation} {low:g} ({kind.__name__}), got {text!r}"
            ) from None
        if not (value > low if strict else value >= low):  # also refuses nan
            raise argparse.ArgumentTypeError(f"must be {relation} {low:g}, got {text}")
        return value

    return parse
