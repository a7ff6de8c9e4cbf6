"""The one table of every configurable parameter: name, paper symbol, unit, range.

GUI sliders, CLI flags (`--set NAME=VALUE`) and validation errors are all derived from
`PARAMETERS`. Names are dotted paths into `sims.config.SimulationConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

MAX_STEPS = 5_000_000  # RK4 steps in one run: a few seconds of one core
MAX_RECORDED_SAMPLES = 100_000  # samples kept per run when record_every is automatic
MAX_JOINT_ANGLE = 10.0  # rad: beyond this a run counts as diverged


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
        size: 1 for a scalar, 3 for a per-joint triple.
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
        elif self.kind == "bool":
            text = "true or false"
        else:
            left = "(" if self.low_open else "["
            right = ")" if self.high_open else "]"
            text = f"in {left}{_fmt(self.low)}, {_fmt(self.high)}{right}"
            if self.kind == "int":
                text = "an integer " + text
        if self.size == 3:
            text = "3 values, each " + text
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
        if self.size == 3:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise ConfigError(self.name, f"must be {self.range_text()}, got {value!r}")
            if len(value) != 3:
                raise ConfigError(self.name, f"must have 3 values (joints 1-3), got {len(value)}")
            return tuple(self._check_scalar(v) for v in value)
        return self._check_scalar(value)

    def _check_scalar(self, value: Any) -> Any:
        if self.kind == "choice":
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
        if self.size == 3:
            parts = [part for part in text.replace(" ", ",").split(",") if part]
            if len(parts) == 1:
                parts = parts * 3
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


def _gain(name: str, label: str, symbol: str, unit: str, high: float, equation: str,
          words: str) -> Parameter:
    """A gain that must be positive, up to `high`."""
    return Parameter(name, label, symbol, unit, low=0.0, high=high, low_open=True,
                     equation=equation, words=words)  # fmt: skip


def _exponent(name: str, label: str, symbol: str, **options) -> Parameter:
    """An exponent strictly between 0 and 1."""
    return Parameter(name, label, symbol, low=0.0, high=1.0, low_open=True, high_open=True,
                     equation="Eq. (7)", **options)  # fmt: skip


_SEED = {"kind": "int", "low": 0, "high": 2**31 - 1}
_ANGLE = {"low": -math.pi, "high": math.pi, "size": 3}
_BOUND = {"low": 0.0, "high": 1000.0}

# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("controller", "Controller", kind="choice", choices=("antsmc", "smc", "ntsmc")),
    Parameter("case", "Switching function", kind="choice", choices=("sign", "sat"),
              equation="Case 1 / Case 2"),
    _gain("eps", "Boundary layer", "ε*", "rad/s", 10.0, "Eq. (44)", "boundary"),
    # Proposed adaptive NTSMC, Eq. (7), (29)-(31), (43).
    _gain("antsmc.g0", "Fractional-error gain", "g₀", "rad^(1-γ)/s²", 1000.0, "Eq. (7)",
          "frac. error"),
    _gain("antsmc.g1", "Linear-error gain", "g₁", "1/s²", 1000.0, "Eq. (7)", "linear error"),
    _gain("antsmc.g2", "Cubic-error gain", "g₂", "1/(rad² s²)", 1000.0, "Eq. (7)",
          "cubic error"),
    _gain("antsmc.g3", "Fractional-rate gain", "g₃", "(rad/s)^(1-β)/s", 1000.0, "Eq. (7)",
          "frac. rate"),
    _exponent("antsmc.gamma", "Error exponent", "γ", words="error exp."),
    _exponent("antsmc.beta", "Rate exponent", "β", words="rate exp.", nullable=True,
              null_meaning="tied to γ: β = 2γ/(1+γ)"),
    _gain("antsmc.upsilon", "Surface feedback", "Υ", "1/s", 1000.0, "Eq. (21)", "surface gain"),
    _gain("antsmc.kappa", "Adaptation constant", "κ", "s/rad", 100.0, "Eq. (31)", "adaptation"),
    _gain("antsmc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (30)", "margin"),
    Parameter("antsmc.dead_zone", "Adaptation dead zone", "v", "rad/s", low=0.0, high=10.0,
              equation="Eq. (43)", words="dead zone"),
    Parameter("antsmc.initial_gain", "Initial adaptive gain", "Ψ̂(0)", "rad/s²", **_BOUND,
              equation="Sec. IV", words="start gain"),
    # Conventional SMC, Eq. (47).
    _gain("smc.c", "Surface slope", "c", "1/s", 100.0, "Eq. (47)", "slope"),
    _gain("smc.phi", "Rate feedback", "φ", "1/s", 100.0, "Eq. (47)", "rate gain"),
    Parameter("smc.psi", "Uncertainty bound", "Ψ", "rad/s²", **_BOUND, equation="Eq. (47)",
              words="bound"),
    _gain("smc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (47)", "margin"),
    # NTSMC of Feng, Yu & Man (2002), Eq. (48).
    Parameter("ntsmc.q", "Exponent denominator (odd)", "q", kind="int", low=1, high=99,
              equation="Eq. (48)", words="exp. denom."),
    Parameter("ntsmc.l", "Exponent numerator (odd)", "l", kind="int", low=1, high=99,
              equation="Eq. (48)", words="exp. numer."),
    _gain("ntsmc.mu", "Surface gain", "μ", "(rad/s)^(l/q)/rad", 100.0, "Eq. (48)",
          "surface gain"),
    Parameter("ntsmc.psi", "Uncertainty bound", "Ψ", "rad/s²", **_BOUND, equation="Eq. (48)",
              words="bound"),
    _gain("ntsmc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (48)", "margin"),
    # Plant uncertainty the controllers do not know.
    Parameter("disturbance.scale", "Friction and disturbance scale", low=0.0, high=10.0,
              equation="Eq. (45)"),
    Parameter("mismatch.payload", "Payload at the flange", unit="kg", low=0.0, high=20.0),
    Parameter("mismatch.mass_error", "Link mass error (±)", low=0.0, high=0.9),
    Parameter("mismatch.inertia_error", "Link inertia error (±)", low=0.0, high=0.9),
    Parameter("mismatch.seed", "Mismatch seed", **_SEED),
    Parameter("noise.q_std", "Angle noise (std)", unit="rad", low=0.0, high=0.1),
    Parameter("noise.qd_std", "Rate noise (std)", unit="rad/s", low=0.0, high=1.0),
    Parameter("noise.seed", "Noise seed", **_SEED),
    # Reference trajectory.
    Parameter("trajectory.kind", "Reference", kind="choice",
              choices=("paper", "point_to_point", "sinusoid"), equation="Eq. (46)"),
    Parameter("trajectory.amplitude", "Sinusoid amplitude", unit="rad", **_ANGLE),
    Parameter("trajectory.period", "Sinusoid period", unit="s", low=0.1, high=1000.0, size=3),
    Parameter("trajectory.offset", "Sinusoid offset", unit="rad", **_ANGLE),
    Parameter("trajectory.start", "Move start", unit="rad", **_ANGLE),
    Parameter("trajectory.goal", "Move goal", unit="rad", **_ANGLE),
    Parameter("trajectory.move_time", "Move duration", unit="s", low=0.1, high=100.0),
    # Simulation.
    Parameter("dt", "Integration step", unit="s", low=1e-6, high=1e-2),
    Parameter("control_period", "Control period", unit="s", low=1e-6, high=0.1, nullable=True,
              null_meaning="every step"),
    Parameter("digital", "Digital controller states", kind="bool"),
    Parameter("duration", "Horizon", unit="s", low=0.0, high=600.0, low_open=True),
    Parameter("window_start", "Metric window start", unit="s", low=0.0, high=600.0),
    Parameter("tracking_band", "Tracking band (max error in the window)", unit="rad", low=0.0,
              high=10.0, low_open=True),
    Parameter("torque_limit", "Torque limit", unit="N m", low=0.0, high=1e4, low_open=True,
              size=3, nullable=True, null_meaning="no saturation"),
    Parameter("initial_q", "Initial angles", "θ(0)", "rad", **_ANGLE, words="angles"),
    Parameter("initial_qd", "Initial rates", "θ̇(0)", "rad/s", low=-10.0, high=10.0, size=3,
              words="rates"),
    Parameter("record_every", "Keep every k-th sample", kind="int", low=1, high=1_000_000,
              nullable=True, null_meaning=f"automatic, at most {MAX_RECORDED_SAMPLES:,} samples"),
)
# fmt: on

BY_NAME: dict[str, Parameter] = {parameter.name: parameter for parameter in PARAMETERS}


def parameter(name: str) -> Parameter:
    """Look a parameter up by its dotted name; unknown names raise ConfigError."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ConfigError(name, "unknown parameter (see `python -m sims params`)") from None
