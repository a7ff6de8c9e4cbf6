"""Simulation configs: typed, frozen, validated in one place, round-tripping through JSON.

Defaults are the paper's Section IV settings, with beta tied to gamma (Eq. 7); see
`sims.presets` for the named variants. The robot is the paper's 3-DOF PUMA560 unless
`robot` names another (`sims.robots`): a per-joint field (angles, rates, limits, the
reference's) holds one value per joint of that robot, and `SimulationConfig.for_robot`
gives a robot's defaults (its initial state, reference, horizon and gains). Every leaf
field has an entry in
`sims.parameters.PARAMETERS`, which gives its range, unit and symbol. Each law's group of
gains is its module's dataclass (`sims.controllers`), one field per row of its table.
A user law (`sims.laws`) has a group too, named by the law: read as `config.<law>`, given
as a keyword (`SimulationConfig(ismc=...)`, `dataclasses.replace`), set by `with_values`,
and a top-level key of `to_dict` like the built-ins' groups; the config keeps those that
differ from their defaults in `user_gains`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from typing import Any

from sims import controllers, robots
from sims.controllers import (  # noqa: F401 - their old home
    ALL_CONTROLLERS,
    CONTROLLER_NAMES,
    CONTROLLERS,
    TABLE,
)
from sims.controllers.antsmc import AntsmcGains
from sims.controllers.ctpd import CtpdGains
from sims.controllers.ntsmc import NtsmcGains
from sims.controllers.smc import SmcGains
from sims.controllers.sta import StaGains
from sims.parameter import PER_JOINT
from sims.parameters import (
    BY_NAME,
    MAX_RECORDED_SAMPLES,
    MAX_STEPS,
    ConfigError,
    parameter,
)

MAX_CONFIG_BYTES = 64 * 1024  # a config JSON is a few kB; refuse anything much larger
DERIVED_CONFIGS = 1024  # `with_values`' results kept (a few kB each)
# (id of a config, values) -> (that config, `with_values`' result on it)
_derived: dict[tuple, tuple[SimulationConfig, SimulationConfig]] = {}
_derived_table: tuple = ()  # the controllers' table `_derived` was made under

Triple = tuple[float, float, float]


@dataclass(frozen=True)
class Disturbance:
    """Friction and disturbance of Eq. (45), scaled (0 turns it off)."""

    scale: float = 1.0


@dataclass(frozen=True)
class Mismatch:
    """Plant differences the controllers do not know."""

    payload: float = 0.0
    mass_error: float = 0.0
    inertia_error: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Noise:
    """Gaussian noise on the angles and rates the controller samples."""

    q_std: float = 0.0
    qd_std: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Trajectory:
    """Reference: the paper's Eq. (46), a quintic point-to-point move, a sinusoid
    `offset + amplitude sin(2 pi t / period)` per joint, or the robot's own (its
    sidecar's [reference], e.g. the planar arm's exponentials)."""

    kind: str = "paper"
    amplitude: Triple = (0.5, 0.5, 0.5)
    period: Triple = (10.0, 10.0, 10.0)
    offset: Triple = (0.0, 0.0, 0.0)
    start: Triple = (0.0, 0.0, 0.0)
    goal: Triple = (0.8, -0.6, 0.5)
    move_time: float = 4.0


@dataclass(frozen=True)
class SimulationConfig:
    """Everything that determines one run."""

    robot: str = robots.DEFAULT
    controller: str = "antsmc"
    case: str = "sign"
    eps: float = 0.15
    antsmc: AntsmcGains = field(default_factory=AntsmcGains)
    smc: SmcGains = field(default_factory=SmcGains)
    ntsmc: NtsmcGains = field(default_factory=NtsmcGains)
    sta: StaGains = field(default_factory=StaGains)
    ctpd: CtpdGains = field(default_factory=CtpdGains)
    disturbance: Disturbance = field(default_factory=Disturbance)
    mismatch: Mismatch = field(default_factory=Mismatch)
    noise: Noise = field(default_factory=Noise)
    trajectory: Trajectory = field(default_factory=Trajectory)
    dt: float = 1e-3
    control_period: float | None = None
    digital: bool = False
    duration: float = 20.0
    window_start: float = 5.0
    tracking_band: float = 0.05  # rad; a larger max |e| in the window flags "tracking lost"
    torque_limit: Triple | None = None
    initial_q: Triple = (-0.5, -0.5, -0.5)
    initial_qd: Triple = (0.0, 0.0, 0.0)
    record_every: int | None = None
    # The user laws' groups that differ from their defaults, as (law, gains) sorted by law;
    # read them as `config.<law>`. Not a key of `to_dict` (each group is, by its name).
    user_gains: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        self._check_user_gains()
        dof = self.robot_model.dof
        for name, value in _leaves(self):
            row = BY_NAME[name]
            normalised = row.check(value)
            if row.size == PER_JOINT and normalised is not None:
                normalised = _per_joint(name, normalised, dof, self.robot)
            if repr(normalised) != repr(value):
                _set_leaf(self, name, normalised)
        self._check_relations()

    @property
    def robot_model(self) -> robots.Robot:
        """The robot of `robot` (`sims.robots.get`): raises ConfigError if it cannot load."""
        return robots.get(self.robot)

    @property
    def dof(self) -> int:
        """The robot's number of actuated joints."""
        return self.robot_model.dof

    @classmethod
    def for_robot(cls, robot: str, **values: Any) -> SimulationConfig:
        """A robot's defaults (`SimulationConfig()` for the PUMA560): its initial state,
        its reference and horizon, its gains where the paper's do not fit, and the other
        per-joint fields sized to its joints; `values` (fields, as keywords) on top.

        Raises:
            ConfigError: the robot cannot load, or a value is invalid.
        """
        model = robots.get(robot)
        n = model.dof
        tree = cls().to_dict()
        tree["robot"] = robot
        trajectory = tree["trajectory"]
        for key, value in trajectory.items():
            if isinstance(value, list):
                trajectory[key] = [value[j % len(value)] for j in range(n)]
        trajectory["kind"] = "paper" if model.reference.kind == "paper" else "robot"
        tree["duration"] = model.reference.duration
        tree["window_start"] = min(tree["window_start"], model.reference.duration / 2)
        tree["initial_q"] = model.initial_q.tolist()
        tree["initial_qd"] = model.initial_qd.tolist()
        for law, gains in model.gains.items():
            if law in tree:
                tree[law].update(gains)
        config = cls._from_tree(tree)
        return dataclasses.replace(config, **values) if values else config

    def __getattr__(self, name: str) -> Any:
        """A user law's group (only asked for names that are no field)."""
        law = _user_laws().get(name)
        if law is None or name.startswith("_"):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return dict(self.__dict__.get("user_gains", ())).get(name) or law.gains()

    def _check_user_gains(self) -> None:
        """Keep `user_gains` in its one form: registered laws only, defaults left out."""
        laws = _user_laws()
        groups = dict(self.user_gains)
        for name, gains in groups.items():
            law = laws.get(name)
            if law is None:
                raise ConfigError(
                    name, "unknown controller group (a user law: load its file with --law)"
                )
            if not isinstance(gains, law.gains):
                raise ConfigError(name, f"must be {law.gains.__name__}, got {gains!r}")
        _set_user_gains(self, groups)

    def _check_relations(self) -> None:
        for law in controllers.TABLE:
            law.check(getattr(self, law.name))
        if self.window_start >= self.duration:
            raise ConfigError(
                "window_start",
                f"must be below the horizon duration = {self.duration:g} s, "
                f"got {self.window_start:g}",
            )
        if self.control_period is not None:
            ratio = self.control_period / self.dt
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ConfigError(
                    "control_period",
                    f"must be a whole multiple of dt = {self.dt:g} s, got {self.control_period:g}",
                )
        if self.n_steps > MAX_STEPS:
            raise ConfigError(
                "duration",
                f"duration / dt = {self.n_steps:,} steps exceeds the limit of {MAX_STEPS:,}; "
                "shorten the horizon or raise dt",
            )

    # Derived quantities the kernel needs.
    @property
    def n_steps(self) -> int:
        """Number of RK4 steps of size dt in the horizon."""
        return max(1, round(self.duration / self.dt))

    @property
    def control_steps(self) -> int:
        """Plant steps per controller sample."""
        return 1 if self.control_period is None else round(self.control_period / self.dt)

    @property
    def record_stride(self) -> int:
        """Keep every k-th step: `record_every`, or the smallest k that keeps at most
        MAX_RECORDED_SAMPLES samples."""
        if self.record_every is not None:
            return self.record_every
        stride = max(1, math.ceil(self.n_steps / (MAX_RECORDED_SAMPLES - 1)))
        return stride if _samples(self.n_steps, stride) <= MAX_RECORDED_SAMPLES else stride + 1

    @property
    def recorded_samples(self) -> int:
        """Samples a run keeps: every `record_stride`-th step and the final state."""
        return _samples(self.n_steps, self.record_stride)

    @property
    def run_key(self) -> tuple:
        """What determines this config's run: every field but the gains of the laws that
        do not run (a run of the SMC is the same whatever the ANTSMC's g0). Configs with
        the same key give the same result, bit for bit (`tests/test_config.py`), so a
        change of one law's gain reruns that law alone (`app.runtime.result_cache`)."""
        idle = {law.name for law in TABLE} - {self.controller}
        return tuple(
            (f.name, getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in idle and f.name != "user_gains"
        ) + tuple(group for group in self.user_gains if group[0] == self.controller)

    # Access by dotted name.
    def get(self, name: str) -> Any:
        """The value of a dotted parameter name, e.g. `config.get("antsmc.g0")`."""
        parameter(name)
        value: Any = self
        for part in name.split("."):
            value = getattr(value, part)
        return value

    def with_values(self, values: dict[str, Any]) -> SimulationConfig:
        """A copy with some dotted parameters replaced; the result is validated. A new
        `robot` starts from that robot's defaults (`for_robot`), the other values on top.

        The same values on the same config give the config made the last time (configs are
        immutable), while no user law was registered since: a tab's panels derive the same
        configs from each result (the other case, the Monte Carlo's base, the presets),
        each a validation of 0.5 ms, and the tabs opened on a preset share its config. The
        config itself, not an equal one, and the values' repr: equality would take 0.0 for
        -0.0 and 1 for 1.0, and hand back a config of other bits."""
        global _derived_table
        if controllers.TABLE is not _derived_table:  # a law registered: validate anew
            _derived.clear()
            _derived_table = controllers.TABLE
        key = (id(self), tuple((name, repr(value)) for name, value in values.items()))
        found = _derived.get(key)
        if found is not None and found[0] is self:  # the entry holds its config: ids stay
            return found[1]
        made = self._with_values(values)
        if len(_derived) >= DERIVED_CONFIGS:
            _derived.clear()
        _derived[key] = (self, made)
        return made

    def _with_values(self, values: dict[str, Any]) -> SimulationConfig:
        tree = self._base_for(values.get("robot", self.robot))
        for name, value in values.items():
            parameter(name)
            *groups, leaf = name.split(".")
            node = tree
            for group in groups:
                node = node[group]
            node[leaf] = value
        return SimulationConfig.from_dict(tree)

    def _base_for(self, robot: Any) -> dict[str, Any]:
        """This config's data on `robot`: for another robot, every field whose default
        depends on the robot (the per-joint ones, the reference, the horizon, the gains
        either robot's sidecar sets) takes the new robot's default."""
        tree = self.to_dict()
        if robot == self.robot:
            return tree
        parameter("robot").check(robot)
        old, new = SimulationConfig.for_robot(self.robot), SimulationConfig.for_robot(robot)
        for name, value in _leaves(new):
            if BY_NAME[name].size == PER_JOINT or value != old.get(name):
                *groups, leaf = name.split(".")
                node = tree
                for group in groups:
                    node = node[group]
                node[leaf] = list(value) if isinstance(value, tuple) else value
        return tree

    # JSON.
    def to_dict(self) -> dict[str, Any]:
        """Plain data (nested dicts, lists for triples) for JSON; a user law's group is a
        key like a built-in's."""
        tree = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name != "user_gains"
        }
        tree.update((name, getattr(self, name)) for name in _user_laws())
        return json.loads(
            json.dumps(
                {
                    key: dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
                    for key, value in tree.items()
                }
            )
        )

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    @classmethod
    def from_dict(cls, data: Any) -> SimulationConfig:
        """Build from plain data. Missing keys take their defaults, the robot's when
        `robot` names another than the PUMA560 (`for_robot`); unknown keys and bad values
        raise ConfigError naming the field."""
        if not isinstance(data, dict):
            raise ConfigError("config", f"must be a JSON object, got {type(data).__name__}")
        robot = data.get("robot", robots.DEFAULT)
        if robot != robots.DEFAULT and isinstance(robot, str):
            parameter("robot").check(robot)
            tree = cls.for_robot(robot).to_dict()
            for key, value in data.items():
                if isinstance(value, dict) and isinstance(tree.get(key), dict):
                    tree[key].update(value)
                else:
                    tree[key] = value
            data = tree
        return cls._from_tree(data)

    @classmethod
    def _from_tree(cls, data: dict[str, Any]) -> SimulationConfig:
        """`from_dict` of data whose missing keys take the dataclass's defaults."""
        groups = {
            f.name: _group_type(f) for f in dataclasses.fields(cls) if f.name != "user_gains"
        }  # data only: a law's gains come by its name
        laws = _user_laws()
        groups.update((name, law.gains) for name, law in laws.items())
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in groups:
                raise ConfigError(str(key), "unknown parameter (see `python -m sims params`)")
            group_type = groups[key]
            if group_type is None:
                kwargs[key] = _from_json_value(key, value)
                continue
            if not isinstance(value, dict):
                raise ConfigError(key, f"must be an object of parameters, got {value!r}")
            known = {f.name for f in dataclasses.fields(group_type)}
            for sub in value:
                if sub not in known:
                    raise ConfigError(f"{key}.{sub}", "unknown parameter")
            kwargs[key] = group_type(
                **{sub: _from_json_value(f"{key}.{sub}", v) for sub, v in value.items()}
            )
        try:
            return cls(**kwargs)
        except TypeError as error:  # a group field was given a non-hashable value etc.
            raise ConfigError("config", str(error)) from None

    @classmethod
    def from_json(cls, text: str | bytes) -> SimulationConfig:
        """Parse a config JSON; oversized or malformed text raises ConfigError."""
        return cls.from_dict(_parse_json(text))

    def with_json_overrides(self, text: str | bytes) -> tuple[SimulationConfig, tuple[str, ...]]:
        """Apply a config JSON, whole or partial (`{"antsmc": {"g0": 25}}`), over this one.

        Args:
            text: the JSON; the keys it leaves out keep their values here.

        Returns:
            The merged, validated config and the dotted names the JSON set.
        """
        data = _parse_json(text)
        if not isinstance(data, dict):
            raise ConfigError("config", f"must be a JSON object, got {type(data).__name__}")
        tree = self._base_for(data.get("robot", self.robot))
        names: list[str] = []
        for key, value in data.items():
            if isinstance(value, dict) and isinstance(tree.get(key), dict):
                tree[key].update(value)
                names.extend(f"{key}.{sub}" for sub in value)
            else:
                tree[key] = value
                names.append(str(key))
        return SimulationConfig.from_dict(tree), tuple(names)


_dataclass_init = SimulationConfig.__init__


@functools.wraps(_dataclass_init)
def _init_with_user_groups(self: SimulationConfig, *args: Any, **kwargs: Any) -> None:
    """The dataclass's __init__, also taking a user law's group by the law's name."""
    laws = _user_laws()
    groups = {name: kwargs.pop(name) for name in list(kwargs) if name in laws}
    if groups:
        kwargs["user_gains"] = tuple({**dict(kwargs.get("user_gains", ())), **groups}.items())
    _dataclass_init(self, *args, **kwargs)


SimulationConfig.__init__ = _init_with_user_groups


def _parse_json(text: str | bytes) -> Any:
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(
            "config",
            f"file is {len(text):,} bytes, larger than the {MAX_CONFIG_BYTES:,} allowed",
        )
    try:
        return json.loads(text)
    except (ValueError, UnicodeDecodeError) as error:
        raise ConfigError("config", f"not valid JSON ({error})") from None


def _per_joint(name: str, values: tuple, dof: int, robot: str) -> tuple:
    """A per-joint value with one entry per joint of the robot: one value is every
    joint's; another count raises ConfigError."""
    if len(values) == 1:
        return values * dof
    if len(values) != dof:
        raise ConfigError(
            name, f"must have {dof} values (one per joint of {robot}), got {len(values)}"
        )
    return values


def _samples(n_steps: int, stride: int) -> int:
    return n_steps // stride + 1 + (1 if n_steps % stride else 0)


def _group_type(f: dataclasses.Field) -> type | None:
    default = f.default_factory if f.default_factory is not dataclasses.MISSING else None
    return default if isinstance(default, type) else None


def _from_json_value(name: str, value: Any) -> Any:
    """Lists become tuples so a triple compares equal and hashes; everything else is
    checked by the parameter table."""
    if isinstance(value, list):
        return tuple(value)
    if isinstance(value, dict):
        raise ConfigError(name, f"must be {BY_NAME[name].range_text()}, got an object")
    return value


def _user_laws() -> dict[str, controllers.Controller]:
    """The user laws registered in this process (`sims.laws`), by name."""
    return {row.name: row for row in controllers.TABLE if row.user_law is not None}


def _set_user_gains(config: SimulationConfig, groups: dict[str, Any]) -> None:
    laws = _user_laws()
    kept = tuple(
        sorted((name, gains) for name, gains in groups.items() if gains != laws[name].gains())
    )
    object.__setattr__(config, "user_gains", kept)


def _leaves(config: SimulationConfig):
    names = [f.name for f in dataclasses.fields(config) if f.name != "user_gains"]
    for name in (*names, *_user_laws()):
        value = getattr(config, name)
        if dataclasses.is_dataclass(value):
            for sub in dataclasses.fields(value):
                yield f"{name}.{sub.name}", getattr(value, sub.name)
        else:
            yield name, value


def _set_leaf(config: SimulationConfig, name: str, value: Any) -> None:
    """Store a normalised value (e.g. int 2 -> float 2.0) during __post_init__."""
    *groups, leaf = name.split(".")
    if not groups:
        object.__setattr__(config, leaf, value)
        return
    group = dataclasses.replace(getattr(config, groups[0]), **{leaf: value})
    if groups[0] in _user_laws():
        _set_user_gains(config, {**dict(config.user_gains), groups[0]: group})
    else:
        object.__setattr__(config, groups[0], group)
