"""Read a law file: its declarations, checked, and its function, compiled by numba.

A law file is Python: loading it runs it (laws are code, loaded only from the command line
of whoever starts the process). What it must declare is in docs/laws.md; the missing and
malformed declarations are named all at once, in one `LawError` line naming the file.
"""

from __future__ import annotations

import importlib.util
import inspect
import keyword
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from numba import float64, int64, njit
from numba.core import types
from numba.core.errors import NumbaError

from sims.parameter import ConfigError, Parameter

MAX_STATES = 2  # the kernel's state vector holds two controller states per joint
MAX_PARAMETERS = 10  # the kernel's gain vector (sims.controllers.N_GAINS)
# The arguments every law function takes first, per joint, before its own parameters.
ARGUMENTS = ("e", "ed", "qdd_des", "x1", "x2", "case", "eps")
INITIAL_ARGUMENTS = ("e", "ed", "case", "eps")
REQUIRED = {
    "NAME": "the law's name, the config's controller and its gain group (a Python identifier)",
    "TITLE": "its name in tables and legends",
    "PARAMETERS": "a tuple of param(...) rows, its gains",
    "STATES": "controller states per joint, 0, 1 or 2",
    "control": f"the law, def control({', '.join(ARGUMENTS)}, <its parameters>)",
}
# How a law's functions and its helpers compile. No fast-math: a law that returns NaN or
# infinity must be seen as a diverged run. The numpy error model: a division by zero gives
# infinity (a diverged run), as in the kernel.
COMPILE_OPTIONS = {"cache": True, "error_model": "numpy"}
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# numba's reason when a law calls a Python function it was not told to compile.
_PLAIN_FUNCTION = re.compile(
    r"Untyped global name '(\w+)': Cannot determine Numba type of "
    r"<class 'function'>"
)


class LawError(ConfigError):
    """A law file cannot be loaded; `str(error)` is one line naming the file."""

    def __init__(self, path: str | Path, message: str):
        super().__init__("--law", f"{path}: {message}")


@dataclass(frozen=True)
class LawParameter:
    """One gain of a user law, as its file declares it (`param(...)`)."""

    name: str
    label: str
    symbol: str
    unit: str
    low: float
    high: float
    default: float
    words: str
    low_open: bool = False
    high_open: bool = False

    def row(self, law: str) -> Parameter:
        """Its row of the parameter table, named "law.name"."""
        return Parameter(f"{law}.{self.name}", self.label, self.symbol, self.unit, low=self.low,
                         high=self.high, low_open=self.low_open, high_open=self.high_open,
                         equation="user law", words=self.words)  # fmt: skip


def param(
    name: str,
    label: str,
    symbol: str,
    unit: str,
    *,
    low: float,
    high: float,
    default: float,
    words: str,
    low_open: bool = False,
    high_open: bool = False,
) -> LawParameter:
    """A gain of a law file: `param("lam", "Surface slope", "λ", "1/s", low=0, high=1000,
    default=10, words="slope", low_open=True)`."""
    return LawParameter(name, label, symbol, unit, float(low), float(high), float(default), words,
                        low_open, high_open)  # fmt: skip


def helper(function: Callable) -> Any:
    """A function a law calls, compiled as the law is: `@sims.laws.helper` above its `def`
    (numba compiles a call only of functions it compiles too)."""
    return njit(**COMPILE_OPTIONS)(function)


@dataclass(frozen=True)
class LawFile:
    """A law file read and checked: its declarations and its compiled functions."""

    path: str  # as the user named it, for messages
    source: str
    name: str
    title: str
    colour: str | None
    equation: str
    states: int
    switching: bool
    parameters: tuple[LawParameter, ...]
    tuned: tuple[str, ...]
    control: Any  # numba dispatcher, compiled for the kernel's argument types
    initial: Any | None  # numba dispatcher of initial_states, or None (states start at 0)


def read_law(
    path: str, source: str, copy: Path, module_name: str, taken: tuple[str, ...]
) -> LawFile:
    """Run the law's file (`copy`, holding `source`) as module `module_name` and check it.

    Args:
        path: the file as the user named it; errors name it.
        taken: controller names already in the table.

    Raises:
        LawError: declarations missing or malformed (every one of them, in one line), or
            numba cannot compile the law.
    """
    module = _run(path, copy, module_name)
    problems = declaration_problems(module, taken)
    if problems:
        raise LawError(path, "; ".join(problems))
    parameters = tuple(module.PARAMETERS)
    count = len(parameters)
    control = _compile(
        path, module.control, "control", (float64,) * 5 + (int64,) + (float64,) * (1 + count), 4
    )
    initial = getattr(module, "initial_states", None)
    if initial is not None:
        initial = _compile(
            path, initial, "initial_states", (float64, float64, int64) + (float64,) * (1 + count), 2
        )
    tuned = getattr(module, "TUNED", tuple(p.name for p in parameters))
    return LawFile(path, source, module.NAME, module.TITLE, getattr(module, "COLOUR", None),
                   str(getattr(module, "EQUATION", "user law")), module.STATES,
                   bool(getattr(module, "SWITCHING", True)), parameters,
                   tuple(f"{module.NAME}.{t}" for t in tuned), control, initial)  # fmt: skip


def declaration_problems(module: ModuleType, taken: tuple[str, ...]) -> list[str]:
    """Every missing or malformed declaration of a law's module, each as a phrase (the
    checks that need the parameters' names run when PARAMETERS is a tuple of rows)."""
    problems = [
        f"missing {name} ({what})" for name, what in REQUIRED.items() if not hasattr(module, name)
    ]
    if hasattr(module, "NAME"):
        problems += _name_problems(module.NAME, taken)
    if hasattr(module, "TITLE"):
        problems += _text_problems("TITLE", module.TITLE)
    if hasattr(module, "STATES"):
        problems += _states_problems(module.STATES)
    if not hasattr(module, "PARAMETERS"):
        return problems
    rows = module.PARAMETERS
    if not isinstance(rows, (tuple, list)) or not all(isinstance(r, LawParameter) for r in rows):
        return [*problems, "PARAMETERS must be a tuple of sims.laws.param(...) rows"]
    problems += _parameter_problems(rows)
    names = tuple(p.name for p in rows)
    unknown = [t for t in getattr(module, "TUNED", names) if t not in names]
    if unknown:
        problems.append(f"TUNED names {', '.join(map(repr, unknown))}, not in PARAMETERS")
    if hasattr(module, "control"):
        problems += _signature_problems(module.control, "control", ARGUMENTS + names)
    if getattr(module, "initial_states", None) is not None:
        problems += _signature_problems(
            module.initial_states, "initial_states", INITIAL_ARGUMENTS + names
        )
    return problems


def _run(path: str, copy: Path, module_name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(module_name, copy)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # numba's cache and pickles find it by name
    try:
        spec.loader.exec_module(module)
    except SyntaxError as error:
        del sys.modules[module_name]
        raise LawError(path, f"line {error.lineno}: {error.msg}") from None
    except Exception as error:  # noqa: BLE001 - any error of the user's file, as one line
        del sys.modules[module_name]
        line = _user_line(error, copy)
        raise LawError(path, f"{line}{type(error).__name__}: {error}") from None
    return module


def _user_line(error: BaseException, copy: Path) -> str:
    trace = error.__traceback__
    line = None
    while trace is not None:
        if Path(trace.tb_frame.f_code.co_filename) == copy:
            line = trace.tb_lineno
        trace = trace.tb_next
    return f"line {line}: " if line is not None else ""


def _name_problems(name: Any, taken: tuple[str, ...]) -> list[str]:
    if (
        not isinstance(name, str)
        or not name.isidentifier()
        or keyword.iskeyword(name)
        or name != name.lower()
    ):
        return [f"NAME must be a lower-case Python identifier, got {name!r}"]
    if name in taken:
        return [f"NAME {name!r} is taken (controllers: {', '.join(taken)})"]
    return []


def _text_problems(what: str, value: Any) -> list[str]:
    if not isinstance(value, str) or not value.strip():
        return [f"{what} must be a non-empty string, got {value!r}"]
    return []


def _states_problems(states: Any) -> list[str]:
    if isinstance(states, bool) or not isinstance(states, int) or not 0 <= states <= MAX_STATES:
        return [
            f"STATES must be 0, 1 or 2 (the kernel holds {MAX_STATES} states per joint), "
            f"got {states!r}"
        ]
    return []


def _parameter_problems(rows: tuple[LawParameter, ...] | list[LawParameter]) -> list[str]:
    """What is wrong with the rows of PARAMETERS: their number, and each row's."""
    problems = []
    if len(rows) > MAX_PARAMETERS:
        problems.append(
            f"PARAMETERS has {len(rows)} rows; the kernel takes at most {MAX_PARAMETERS}"
        )
    seen: set[str] = set()
    for row in rows:
        if not row.name.isidentifier() or row.name in seen or row.name in ARGUMENTS:
            problems.append(
                f"parameter name {row.name!r} must be a new identifier, none of "
                f"{', '.join(ARGUMENTS)}"
            )
        seen.add(row.name)
        if not (math.isfinite(row.low) and math.isfinite(row.high) and row.low < row.high):
            problems.append(
                f"parameter {row.name}: low < high, both finite, got [{row.low:g}, {row.high:g}]"
            )
            continue
        try:
            row.row("law").check(row.default)
        except ConfigError:
            problems.append(
                f"parameter {row.name}: default {row.default:g} must be "
                f"{row.row('law').range_text()}"
            )
    return problems


def _signature_problems(function: Any, what: str, expected: tuple[str, ...]) -> list[str]:
    try:
        actual = tuple(inspect.signature(function).parameters)
    except (TypeError, ValueError):
        return [f"{what} must be a function"]
    if actual != expected:
        return [f"{what} must take ({', '.join(expected)}), got ({', '.join(actual)})"]
    return []


def _compile(path: str, function: Any, what: str, signature: tuple, returns: int) -> Any:
    """`function` compiled by numba for `signature` (`COMPILE_OPTIONS`); it must return
    `returns` numbers."""
    dispatcher = njit(**COMPILE_OPTIONS)(function)
    try:
        dispatcher.compile(signature)
    except NumbaError as error:
        raise LawError(
            path, f"{_where(error)}numba cannot compile {what}: {_reason(error)}"
        ) from None
    result = dispatcher.nopython_signatures[-1].return_type
    if not (
        isinstance(result, types.BaseTuple)
        and len(result) == returns
        and all(isinstance(t, (types.Float, types.Integer, types.Boolean)) for t in result)
    ):
        raise LawError(path, f"{what} must return {returns} numbers, returns {result}")
    return dispatcher


def _where(error: NumbaError) -> str:
    loc = getattr(error, "loc", None)
    return f"line {loc.line}: " if getattr(loc, "line", None) else ""


def _reason(error: NumbaError) -> str:
    """numba's reason in one line: the message's lines before the first source excerpt."""
    lines = [line.strip() for line in _ANSI.sub("", str(error)).splitlines()]
    reason: list[str] = []
    for line in lines:
        if line.startswith(("File ", "During:")):
            break
        if line and not line.startswith("Failed in nopython mode"):
            reason.append(line)
    text = " ".join(reason) or (lines[0] if lines else type(error).__name__)
    plain = _PLAIN_FUNCTION.search(text)
    if plain:
        text += (
            f"; decorate {plain[1]} with @sims.laws.helper (or @numba.njit) to call it from the law"
        )
    return text
