"""The one table of every configurable parameter: name, paper symbol, unit, range.

GUI sliders, CLI flags (`--set NAME=VALUE`) and validation errors are all derived from
`PARAMETERS`. Names are dotted paths into `sims.config.SimulationConfig`.
"""

from __future__ import annotations

import math

from sims import controllers, robots
from sims.controllers import CASE_NAMES
from sims.parameter import PER_JOINT, ConfigError, Parameter, gain

MAX_STEPS = 5_000_000  # RK4 steps in one run: a few seconds of one core
MAX_RECORDED_SAMPLES = 100_000  # samples kept per run when record_every is automatic
MAX_JOINT_ANGLE = 10.0  # rad: beyond this a run counts as diverged

_SEED = {"kind": "int", "low": 0, "high": 2**31 - 1}
_ANGLE = {"low": -math.pi, "high": math.pi, "size": PER_JOINT}


def _table() -> tuple[Parameter, ...]:
    """Every parameter, with each law of `sims.controllers.TABLE` as it stands."""
    return (*_controller_rows(), *_OTHER_ROWS)


def _controller_rows() -> tuple[Parameter, ...]:
    return (
        Parameter("controller", "Controller", kind="choice", choices=controllers.ALL_CONTROLLERS),
        Parameter(
            "case",
            "Switching function",
            kind="choice",
            choices=CASE_NAMES,
            equation="Case 1 / Case 2",
        ),
        gain("eps", "Boundary layer", "ε*", "rad/s", 10.0, "Eq. (44)", "boundary"),
        # Each law's gains (`sims.controllers`), in the table's order.
        *(row for law in controllers.TABLE for row in law.parameters),
    )


# fmt: off
_OTHER_ROWS: tuple[Parameter, ...] = (
    # The plant: a built-in robot (`sims.robots.TABLE`) or a description file.
    Parameter("robot", "Robot", kind="choice", choices=robots.NAMES, files=(".urdf", ".toml")),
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
              choices=("paper", "point_to_point", "sinusoid", "robot"), equation="Eq. (46)"),
    Parameter("trajectory.amplitude", "Sinusoid amplitude", unit="rad", **_ANGLE),
    Parameter("trajectory.period", "Sinusoid period", unit="s", low=0.1, high=1000.0,
              size=PER_JOINT),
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
              size=PER_JOINT, nullable=True, null_meaning="no saturation"),
    Parameter("initial_q", "Initial angles", "θ(0)", "rad", **_ANGLE, words="angles"),
    Parameter("initial_qd", "Initial rates", "θ̇(0)", "rad/s", low=-10.0, high=10.0, size=PER_JOINT,
              words="rates"),
    Parameter("record_every", "Keep every k-th sample", kind="int", low=1, high=1_000_000,
              nullable=True, null_meaning=f"automatic, at most {MAX_RECORDED_SAMPLES:,} samples"),
)
# fmt: on

PARAMETERS: tuple[Parameter, ...] = _table()
BY_NAME: dict[str, Parameter] = {parameter.name: parameter for parameter in PARAMETERS}


def refresh() -> tuple[tuple[Parameter, ...], Parameter]:
    """Rebuild the table after a law was registered (`sims.laws`): `PARAMETERS` is rebound,
    `BY_NAME` updated in place. Returns the old table and the old controller row, which
    `sims.laws` rebinds wherever a module imported them."""
    global PARAMETERS
    old, old_controller = PARAMETERS, BY_NAME["controller"]
    PARAMETERS = _table()
    BY_NAME.clear()
    BY_NAME.update((row.name, row) for row in PARAMETERS)
    return old, old_controller


def parameter(name: str) -> Parameter:
    """Look a parameter up by its dotted name; unknown names raise ConfigError."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ConfigError(name, "unknown parameter (see `python -m sims params`)") from None
