"""One configurable value (`Parameter`), the error a bad value raises, and the row
builders the tables share; the table of every parameter is `sims.parameters.PARAMETERS`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sims.joints import MAX_JOINTS

PER_JOINT = 3  # `Parameter.size` of one value per joint (the paper's arm has three)


class ConfigError(ValueError):
    """A configuration value is invalid. `str(error)` is one line naming the parameter."""

    def __init__(self, parameter: str, message: str):
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


@dataclass(frozen=True)
class Parameter:
    """One configurable value.

    Attributes:
        name: dotted path in the config, e.g. "antsmc.g0".
        label: short human name.
        symbol: the paper's symbol (unicode), "" if the paper has none.
        unit: SI unit, "" if dimensionless.
        kind: "float", "int", "bool" or "choice".
        low, high: allowed range for numbers; `low_open` / `high_open` exclude the bound.
        choices: allowed values for kind "choice".
        files: kind "choice" also takes the path of a file with one of these suffixes
            (the robot: a built-in's name or a .urdf/.toml description).
        size: 1 for a scalar, `PER_JOINT` for one value per joint of the config's robot
            (three on the PUMA560; the config checks the count).
        nullable: None is allowed; `null_meaning` says what it means.
        equation: where the paper defines it ("" if not from the paper).
        words: one or two words a widget shows beside `symbol` ("" without a symbol).
    """

    name: str
    label: str
    symbol: str = ""
    unit: str = ""
    kind: str = "float"
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    size: int = 1
    nullable: bool = False
    null_meaning: str = ""
    equation: str = ""
    words: str = ""

    @property
    def widget_label(self) -> str:
        """The symbol with its words ("Υ surface gain"), or the label without a symbol."""
        return f"{self.symbol} {self.words}" if self.symbol else self.label

    def range_text(self) -> str:
        """The allowed values, as a validation error or a tooltip states them."""
        if self.kind == "choice":
            text = "one of " + ", ".join(self.choices)
            if self.files:
                text += " or a " + "/".join(self.files) + " file"
        elif self.kind == "bool":
            text = "true or false"
        else:
            left = "(" if self.low_open else "["
            right = ")" if self.high_open else "]"
            text = f"in {left}{_fmt(self.low)}, {_fmt(self.high)}{right}"
            if self.kind == "int":
                text = "an integer " + text
        if self.size == PER_JOINT:
            text = "one value per joint, each " + text
        if self.nullable:
            text += f", or none ({self.null_meaning})"
        return text

    def check(self, value: Any) -> Any:
        """Return `value` normalised (tuples for triples, float for floats), or raise
        ConfigError naming this parameter."""
        if value is None:
            if self.nullable:
                return None
            raise ConfigError(self.name, f"must be {self.range_text()}, got none")
        if self.size == PER_JOINT:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise ConfigError(self.name, f"must be {self.range_text()}, got {value!r}")
            if not 1 <= len(value) <= MAX_JOINTS:
                raise ConfigError(
                    self.name,
                    f"must have one value per joint (1 to {MAX_JOINTS}), got {len(value)}",
                )
            return tuple(self._check_scalar(v) for v in value)
        return self._check_scalar(value)

    def _check_scalar(self, value: Any) -> Any:
        if self.kind == "choice":
            if self.files and isinstance(value, str) and value.endswith(self.files):
                return value
            if value not in self.choices:
                raise ConfigError(self.name, f"must be {self.range_text()}, got {value!r}")
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(self.name, f"must be true or false, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(self.name, f"must be a number {self.range_text()}, got {value!r}")
        if self.kind == "int":
            if isinstance(value, float) and not value.is_integer():
                raise ConfigError(self.name, f"must be {self.range_text()}, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        below = value <= self.low if self.low_open else value < self.low
        above = value >= self.high if self.high_open else value > self.high
        if not math.isfinite(value) or below or above:
            raise ConfigError(self.name, f"must be {self.range_text()}, got {value!r}")
        return value

    def parse(self, text: str) -> Any:
        """Parse a command-line value (`--set NAME=TEXT`) and check it."""
        text = text.strip()
        if self.nullable and text.lower() in ("none", "null", "off", "auto", "tied"):
            return None
        if self.size == PER_JOINT:  # one value: every joint's (the config spreads it)
            parts = [part for part in text.replace(" ", ",").split(",") if part]
            return self.check([self._parse_scalar(part) for part in parts])
        return self.check(self._parse_scalar(text))

    def _parse_scalar(self, text: str) -> Any:
        if self.kind == "choice":
            return text
        if self.kind == "bool":
            lowered = text.lower()
            if lowered in ("true", "1", "yes", "on"):
                return True
            if lowered in ("false", "0", "no", "off"):
                return False
            raise ConfigError(self.name, f"must be true or false, got {text!r}")
        try:
            return int(text) if self.kind == "int" else float(text)
        except ValueError:
            raise ConfigError(self.name, f"must be {self.range_text()}, got {text!r}") from None


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


def gain(
    name: str, label: str, symbol: str, unit: str, high: float, equation: str, words: str
) -> Parameter:
    """A gain that must be positive, up to `high`."""
    return Parameter(name, label, symbol, unit, low=0.0, high=high, low_open=True,
                     equation=equation, words=words)  # fmt: skip


def exponent(name: str, label: str, symbol: str, **options) -> Parameter:
    """An exponent strictly between 0 and 1."""
    return Parameter(name, label, symbol, low=0.0, high=1.0, low_open=True, high_open=True,
                     equation="Eq. (7)", **options)  # fmt: skip
