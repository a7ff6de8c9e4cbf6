"""Widgets generated from `sims.PARAMETERS`: one per parameter, grouped in folders.

Nothing here knows a particular parameter's range: labels, hints, bounds and steps come
from the table. Open-ended or wide ranges get a slider display range derived from the
default value (4x, rounded up to 1, 2 or 5 x 10^k); dragging a slider to its end or
typing past it widens the display range, up to the parameter's own bound. Ranges that
span decades (the step size dt, for example) and integers get a number field. A
per-joint parameter gets one vector widget of its robot's joints (two or three), or
several for more (joints 1-3, 4-6, then the rest), rebuilt in place when the robot
changes. The robot's own choice (`robot_field`) stands apart, near the top.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from sims import PARAMETERS, Parameter, SimulationConfig, robots
from sims.controllers import TABLE
from sims.parameter import PER_JOINT
from sims.parameters import parameter

# The dashboard always runs every controller, and keeps recording automatic.
SKIPPED = ("controller", "record_every")
BUILT_APART = ("robot",)  # `robot_field`, near the top of the controls
VECTOR_WIDTH = 3  # joints per vector widget: viser's widest
ROBOT_HINT = (
    "The robot simulated and drawn. Another robot starts from its own defaults for what "
    "depends on it (per-joint values, reference, horizon); the other settings are kept. "
    "Robots from files: python -m app --robot FILE."
)
# (folder title, members (a trailing "." is a prefix), expanded at start)
GROUPS: tuple[tuple[str, tuple[str, ...], bool], ...] = (
    ("Case (Sec. IV)", ("case", "eps"), True),
    *((row.title, (f"{row.name}.",), row.proposed) for row in TABLE),
    ("Reference trajectory", ("trajectory.",), False),
    ("Initial state", ("initial_q", "initial_qd"), False),
    ("Disturbance and model mismatch", ("disturbance.", "mismatch.", "noise."), False),
    (
        "Simulation",
        (
            "duration",
            "dt",
            "control_period",
            "digital",
            "window_start",
            "tracking_band",
            "torque_limit",
        ),
        False,
    ),
)
# Trajectory fields that matter for each reference kind (the others are hidden).
TRAJECTORY_FIELDS = {
    "paper": (),
    "sinusoid": ("trajectory.amplitude", "trajectory.period", "trajectory.offset"),
    "point_to_point": ("trajectory.start", "trajectory.goal", "trajectory.move_time"),
    "robot": (),
}
# What a nullable parameter's widget shows while the parameter is None.
SHOWN_WHEN_NONE: dict[str, Callable[[SimulationConfig], Any]] = {
    "antsmc.beta": lambda config: config.antsmc.effective_beta,
    "control_period": lambda config: config.dt,
}
SLIDER_STEPS = 1000  # slider resolution over its display range
# Decimals a number's box keeps of a typed value (viser's boxes cut what is typed to their
# `precision`, which it derives from the step: 1e-9 typed into g0's box was 0). Values a
# slider's drag sets are rounded to its step by the slider itself, so they stay short.
TYPED_DECIMALS = 12


def nice_up(x: float) -> float:
    """The smallest 1, 2 or 5 x 10^k at or above x > 0."""
    power = 10.0 ** math.floor(math.log10(x))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        if mantissa * power >= x * (1 - 1e-12):
            return mantissa * power
    return 10.0 * power


def nice_down(x: float) -> float:
    """The largest 1, 2 or 5 x 10^k at or below x > 0."""
    power = 10.0 ** math.floor(math.log10(x))
    for mantissa in (5.0, 2.0, 1.0):
        if mantissa * power <= x * (1 + 1e-12):
            return mantissa * power
    return power


def grouped_parameters() -> list[tuple[str, list[Parameter], bool]]:
    """The folders and their parameters, in table order; parameters no group claims
    land in a final "Other" folder, so a new parameter in `sims` always gets a widget."""
    claimed: set[str] = set(SKIPPED) | set(BUILT_APART)
    groups = []
    for title, members, expanded in GROUPS:
        chosen = [
            p
            for p in PARAMETERS
            if p.name not in claimed
            and any(p.name.startswith(m) if m.endswith(".") else p.name == m for m in members)
        ]
        claimed.update(p.name for p in chosen)
        groups.append((title, chosen, expanded))
    rest = [p for p in PARAMETERS if p.name not in claimed]
    if rest:
        groups.append(("Other", rest, False))
    return groups


def _hint(p: Parameter, extra: str = "") -> str:
    unit = f" [{p.unit}]" if p.unit else ""
    where = f", {p.equation}" if p.equation else ""
    return f"{p.label}{unit}{where}. Allowed: {p.range_text()}.{extra} ({p.name})"


def _uses_slider(p: Parameter) -> bool:
    if p.kind != "float" or p.size != 1 or not (math.isfinite(p.low) and math.isfinite(p.high)):
        return False
    return not (p.low > 0 and p.high / p.low >= 1e3)  # decades: type the value


def _fine_step(values: tuple[float, ...], low: float) -> float:
    """A number-field step: two decades below the smallest non-zero value shown, and no
    coarser than the lower bound (so dt = 1e-6 can be typed)."""
    magnitudes = [abs(v) for v in values if v and math.isfinite(v)]
    step = 10.0 ** (math.floor(math.log10(min(magnitudes))) - 2) if magnitudes else 0.01
    if low > 0:
        step = min(step, 10.0 ** math.floor(math.log10(low)))
    return step


def joint_parts(n: int) -> tuple[range, ...]:
    """How n per-joint values are split over widgets: one vector of up to three, else
    threes and the rest (7: joints 1-3, 4-6, 7)."""
    return tuple(range(a, min(a + VECTOR_WIDTH, n)) for a in range(0, n, VECTOR_WIDTH))


def _part_label(label: str, part: range, parts: int) -> str:
    """A per-joint widget's label: the parameter's alone, or with its joints."""
    if parts == 1:
        return label
    first, last = part.start + 1, part.stop
    return f"{label} {first}" if first == last else f"{label} {first}–{last}"


class Field:
    """The widget (and, for a nullable parameter, its "none" checkbox) of one parameter;
    a per-joint one has a widget per part of its joints (`joint_parts`).

    Args:
        gui: the tab's GUI API.
        p: the parameter.
        config: the config the widgets start at.
        on_change: called with the parameter's name when the user changes it.
        cap: a tighter display bound than the parameter's.
        folder: the folder the widgets stand in (a per-joint field rebuilds its widgets
            there when the number of joints changes).
        choices: a choice parameter's options, if not its table's, and `labels` theirs.
    """

    def __init__(
        self,
        gui,
        p: Parameter,
        config: SimulationConfig,
        on_change: Callable[[str], None],
        cap: float | None,
        *,
        folder=None,
        choices: Sequence[str] | None = None,
        labels: Sequence[str] | None = None,
    ):
        self.parameter = p
        self.none_box = None
        self._gui, self._folder, self._on_change = gui, folder, on_change
        self._cap = min(p.high, cap) if cap is not None else p.high
        default = config.get(p.name)
        is_none = default is None
        if p.nullable:
            meaning = p.null_meaning.split(":")[0]
            self.none_box = gui.add_checkbox(
                f"{p.symbol or p.label}: {meaning}",
                is_none,
                hint=f"{p.label}: none means {p.null_meaning}. ({p.name})",
            )
            self.none_box.on_update(lambda _: on_change(p.name))
        if is_none:  # a display value for the widget while the parameter is none
            shown = SHOWN_WHEN_NONE.get(p.name)
            default = shown(config) if shown else nice_up(self._cap / 100)
            default = (default,) * config.dof if p.size == PER_JOINT and not shown else default
        label = p.widget_label
        self._order: float | None = None  # where a per-joint field's widgets stand
        if p.kind == "choice":
            options = tuple(choices or p.choices)
            texts = tuple(labels) if labels is not None else _choice_labels(p)
            self._labels = dict(zip(options, texts, strict=True))
            self._choices = {text: choice for choice, text in self._labels.items()}
            self.handles = [
                gui.add_dropdown(
                    label,
                    tuple(self._labels.values()),
                    initial_value=self._labels[default],
                    hint=_hint(p, f" {ROBOT_HINT}" if p.name == "robot" else ""),
                )
            ]
        elif p.kind == "bool":
            self.handles = [gui.add_checkbox(label, default, hint=_hint(p))]
        elif p.size == PER_JOINT:
            self.handles = self._joint_widgets(default)
            self._order = self.handles[0].order
        elif _uses_slider(p):
            self.handles = [
                gui.add_slider(
                    label,
                    *self._slider_range(default),
                    default,
                    hint=_hint(p, " Drag to the end to widen the slider."),
                )
            ]
        elif p.kind == "int":
            # A float box that steps by 1: viser casts what a box sends to the type of its
            # value, and the box's formatter drops what its precision has no room for, so an
            # int box turned a typed 3.5 into 3 unseen; this one sends 3.5, refused by name.
            self.handles = [
                gui.add_number(
                    label, float(default), min=int(p.low), max=int(self._cap), step=1, hint=_hint(p)
                )
            ]
        else:
            step = _fine_step((default,), p.low)
            self.handles = [
                gui.add_number(label, default, min=p.low, max=self._cap, step=step, hint=_hint(p))
            ]
        if p.kind in ("float", "int") and p.size != PER_JOINT:
            self.input.precision = TYPED_DECIMALS
        if is_none:  # the widgets are made enabled
            self.disabled = True
        if p.size != PER_JOINT:
            self.input.on_update(lambda _: self._changed(on_change))

    @property
    def input(self):
        """The (first) value widget."""
        return self.handles[0]

    @property
    def joints(self) -> int:
        """The number of values a per-joint field shows."""
        return sum(len(part) for part in self._parts)

    @property
    def visible(self) -> bool:
        return self.input.visible

    @visible.setter
    def visible(self, visible: bool) -> None:
        for handle in self.handles:
            handle.visible = visible

    @property
    def disabled(self) -> bool:
        return self.input.disabled

    @disabled.setter
    def disabled(self, disabled: bool) -> None:
        for handle in self.handles:
            handle.disabled = disabled

    def _joint_widgets(self, values: tuple[float, ...]) -> list:
        """A vector (or number) widget per part of the joints of `values`, in `_folder`
        at `_order` when rebuilt (at the folder's end when first built)."""
        p = self.parameter
        self._parts = joint_parts(len(values))
        step = _fine_step(values, p.low)
        handles = []
        for k, part in enumerate(self._parts):
            label = _part_label(p.widget_label, part, len(self._parts))
            shown = tuple(values[j] for j in part)
            size = len(part)
            adders = {1: self._gui.add_number, 2: self._gui.add_vector2, 3: self._gui.add_vector3}
            bounds = (
                {"min": p.low, "max": self._cap}
                if size == 1
                else {
                    "min": (p.low,) * size,
                    "max": (self._cap,) * size,
                }
            )
            order = None if self._order is None else self._order + k / (VECTOR_WIDTH + 1)
            handle = adders[size](
                label,
                shown[0] if size == 1 else shown,
                **bounds,
                step=step,
                hint=_hint(p),
                order=order,
            )
            handle.precision = TYPED_DECIMALS
            handle.on_update(lambda _: self._changed(self._on_change))
            handles.append(handle)
        return handles

    def _rebuild(self, values: tuple[float, ...]) -> None:
        """The per-joint widgets anew for as many joints as `values` has."""
        visible, disabled = self.visible, self.disabled
        for handle in self.handles:
            handle.remove()
        if self._folder is None:
            self.handles = self._joint_widgets(values)
        else:
            with self._folder:
                self.handles = self._joint_widgets(values)
        self.visible, self.disabled = visible, disabled

    def _slider_range(self, value: float) -> tuple[float, float, float]:
        """(min, max, step) of a slider showing `value`."""
        p = self.parameter
        reach = max(abs(value) * 4.0, abs(p.low)) or 10.0
        high = min(self._cap, nice_up(reach))
        step = nice_down((high - p.low) / SLIDER_STEPS)
        low = p.low + step if p.low_open else p.low
        return low, high, step

    def _changed(self, on_change: Callable[[str], None]) -> None:
        handle = self.input
        # Dragged to the end: twice the range; typed past it: a range that shows the value.
        # A value past the parameter's bound widens nothing (it is refused).
        if (
            _uses_slider(self.parameter)
            and handle.max <= handle.value <= self._cap
            and handle.max < self._cap
        ):
            self._widen(min(self._cap, nice_up(max(handle.max * 2.0, handle.value))))
        on_change(self.parameter.name)

    def _widen(self, value: float) -> None:
        low, high, step = self._slider_range(value / 4.0)
        self.input.step = step
        self.input.min, self.input.max = low, high

    def read(self) -> Any:
        """The config value the widgets show."""
        if self.none_box is not None and self.none_box.value:
            return None
        if self.parameter.size == PER_JOINT:
            return tuple(
                float(v)
                for handle, part in zip(self.handles, self._parts, strict=True)
                for v in (handle.value if len(part) > 1 else (handle.value,))
            )
        value = self.input.value
        if self.parameter.kind == "choice":
            return self._choices[value]
        if self.parameter.kind == "int" and float(value).is_integer():
            return int(value)
        return value  # a fraction in an integer box goes on, to be refused by name

    def show(self, value: Any, config: SimulationConfig) -> None:
        """Set the widgets to `value` (callbacks fire: the caller suppresses them)."""
        p = self.parameter
        if self.none_box is not None:
            self.none_box.value = value is None
            self.disabled = value is None
            if value is None:
                if p.name not in SHOWN_WHEN_NONE:
                    if p.size == PER_JOINT and self.joints != config.dof:
                        self._rebuild((nice_up(self._cap / 100),) * config.dof)
                    return
                value = SHOWN_WHEN_NONE[p.name](config)
        if p.kind == "choice":
            self.input.value = self._labels[value]
            return
        if p.size == PER_JOINT:
            if len(value) != self.joints:
                self._rebuild(value)
            for handle, part in zip(self.handles, self._parts, strict=True):
                shown = tuple(value[j] for j in part)
                handle.value = shown[0] if len(part) == 1 else shown
            return
        if _uses_slider(p) and value > self.input.max:
            self._widen(value)
        self.input.value = value


def robot_labels(names: Sequence[str]) -> tuple[str, ...]:
    """The Robot choice's texts: each robot's title (its name too where two share one)."""
    titles = [robots.get(name).title for name in names]
    return tuple(
        title if titles.count(title) == 1 else f"{title} ({robots.get(name).name})"
        for name, title in zip(names, titles, strict=True)
    )


def robot_field(
    gui, config: SimulationConfig, on_change: Callable[[str], None], offered: Sequence[str]
) -> Field:
    """The Robot dropdown: the robots `offered` (`python -m app --robot`), by title."""
    return Field(
        gui,
        parameter("robot"),
        config,
        on_change,
        None,
        choices=offered,
        labels=robot_labels(offered),
    )


def _choice_labels(p: Parameter) -> list[str]:
    """ "sign (Case 1)" when the equation names one case per choice, else the choice."""
    cases = p.equation.split(" / ")
    if len(cases) == len(p.choices):
        return [f"{choice} ({case})" for choice, case in zip(p.choices, cases, strict=True)]
    return [choice.replace("_", " ") for choice in p.choices]


class ParameterControls:
    """All parameter widgets of one session.

    Args:
        gui: the client's GUI API; folders are added at its current container.
        config: the config the widgets start at.
        on_change: called with the parameter name when the user changes a widget
            (from viser's callback threads, and when a test sets a handle's value).
        caps: a tighter display bound per parameter name (the dashboard's limits).
        apart: the fields built elsewhere (`BUILT_APART`: the robot's, `robot_field`);
            one not given is built here, before the folders (the robot's offering every
            built-in robot).
    """

    def __init__(
        self,
        gui,
        config: SimulationConfig,
        on_change: Callable[[str], None],
        *,
        caps: dict[str, float] | None = None,
        apart: dict[str, Field] | None = None,
    ):
        caps = caps or {}
        self.fields: dict[str, Field] = dict(apart or {})
        if "robot" not in self.fields:
            self.fields["robot"] = robot_field(gui, config, on_change, robots.NAMES)
        self.folders = {}
        for title, parameters, expanded in grouped_parameters():
            with gui.add_folder(title, expand_by_default=expanded) as folder:
                self.folders[title] = folder
                for p in parameters:
                    self.fields[p.name] = Field(
                        gui, p, config, on_change, caps.get(p.name), folder=folder
                    )
        self.show_dependent(config)

    def handle(self, name: str):
        """The (first) value widget of a parameter (tests set `.value` on it)."""
        return self.fields[name].input

    def read(self, name: str) -> Any:
        return self.fields[name].read()

    def show(self, config: SimulationConfig, skip: str | None = None) -> None:
        """Set every widget (but `skip`) to the config. Callbacks fire: the caller
        suppresses them."""
        for name, field in self.fields.items():
            if name != skip:
                field.show(config.get(name), config)
        self.show_dependent(config)

    def show_dependent(self, config: SimulationConfig) -> None:
        """What depends on other values: the trajectory fields of the chosen kind, and
        whether beta is tied to gamma (its slider then shows 2γ/(1+γ), disabled)."""
        wanted = TRAJECTORY_FIELDS.get(config.trajectory.kind)
        for name, field in self.fields.items():
            if name.startswith("trajectory.") and name != "trajectory.kind" and wanted is not None:
                field.visible = name in wanted
        field = self.fields.get("antsmc.beta")
        if field is not None:
            tied = config.antsmc.beta is None
            field.input.disabled = tied
            # The checkbox above says "tied to γ"; the label only says when it is not.
            label = field.parameter.widget_label + ("" if tied else ", free")
            if field.input.label != label:
                field.input.label = label
            # Tied, the slider shows 2γ/(1+γ) exactly; its box shows the step's digits.
            digits = max(0, -math.floor(math.log10(field.input.step))) if tied else TYPED_DECIMALS
            if field.input.precision != digits:
                field.input.precision = digits
