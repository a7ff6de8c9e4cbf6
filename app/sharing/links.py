"""Settings in a link: a config as the query string of the settings that differ from a
named preset, and back, validated as the dashboard validates any config.

`?preset=paper_case_1&antsmc.g0=25.9&case=sat` is paper Case 1 with g0 = 25.9 and the
saturation switch. Keys are the dotted names of `sims.PARAMETERS`, values are written as
`python -m sims run --set NAME=VALUE` reads them (`Parameter.parse`): numbers in their
shortest exact form, triples as `a,b,c`, `true`/`false`, `none` for a nullable setting
left to its default meaning. Only characters that need no escaping in a query are
written (viser's client rewrites the address bar unescaped when it connects).
The query parameters of viser's own client (`darkMode`, `websocket`, ...) are left to it.

Given the decimals each widget shows (`decimals`), a number is written as the shortest
decimal of at least `SIGNIFICANT_DIGITS` digits that the widget shows as it shows the
value (a gain loaded from a tuning front point, 25.938470123456789, on a slider showing
one decimal, is written 25.938): a link stays short, and a value a widget cannot resolve
is still carried to within 5e-5 of itself. Without them every number is written exactly.

The robot comes right after the preset when it is not the PUMA560:
`?preset=paper_case_1&robot=planar2` is Case 1 on the planar arm, the other settings
written where they differ from the preset on that robot (the robot's defaults for its
joints, reference and horizon: `SimulationConfig.with_values`), so per-joint values have
its number of joints. A link without `robot` is the PUMA560's, as every link before
there were robots. A robot from a file is refused unless this dashboard was started with
that very file (`python -m app --robot FILE`, `app.runtime.limits.check_robot`): a link
never makes the server read a file.

The view rides along under `view.` keys, written only where it differs from the default
view: `view.plot=error&view.log=true&view.presenter=true&view.span=2,5` (the plot, the
log |e| box, presenter mode and the time span a claim is shown over), and
`view.arms=side&view.magnify=1000` (the "Compare arms" folder: the arms side by side, the
error magnified 1000 times; `app.views.teach.ArmsView`). So does the tab's
set of controllers, only when it differs from the paper's three:
`controllers=antsmc,ntsmc` (in `sims.controllers.TABLE`'s order). A bad view key never
spoils the settings: `parse_view` says what it skipped.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote, unquote

import sims
from app.runtime import limits
from app.views.plots import EVERY_CONTROLLER, QUANTITIES, View
from app.views.scene import ONE_ARM, SIDE_BY_SIDE
from app.views.teach import MAGNIFICATIONS, ArmsView
from sims import PARAMETERS, PRESETS, ConfigError, SimulationConfig, robots
from sims.parameters import parameter

PRESET_KEY = "preset"
ROBOT_KEY = "robot"
SIGNIFICANT_DIGITS = 5  # a shortened number keeps at least these (within 5e-5 of it)
VIEW_PREFIX = "view."
CONTROLLERS_KEY = "controllers"  # the tab's set of controllers (a `View` field)
# The plot's name in a link: the first word of its button, lower case ("Gain Ψ̂": gain).
PLOT_NAMES = {title.split()[0].lower(): title for title in QUANTITIES}
ARMS_NAMES = {"one": ONE_ARM, "side": SIDE_BY_SIDE}  # the arms' layout in a link
MAX_QUERY_CHARS = 8192  # every parameter changed takes about 1.5 kB
# Search parameters viser 1.1's client reads itself (client/src: App.tsx, GuiState.ts,
# DevSettingsStore.ts, CameraControls.tsx, SearchParamsUtils.ts).
VISER_KEYS = frozenset(
    {
        "websocket",
        "playbackPath",
        "darkMode",
        "hideViserLogo",
        "showStats",
        "fixedDpr",
        "logCamera",
        "dummyWindowDimensions",
        "dummyWindowTitle",
        "forceOrbitOriginTool",
        "initialCameraPosition",
        "initialCameraLookAt",
        "initialCameraUp",
        "initialCameraFov",
        "initialCameraNear",
        "initialCameraFar",
    }
)


class LinkError(ConfigError):
    """A link that does not give a config the dashboard may run; `str(error)` names
    every offending parameter and its range, `problems` holds them one by one."""

    def __init__(self, problems: list[ConfigError]):
        ValueError.__init__(self, "; ".join(str(problem) for problem in problems))
        self.parameter = problems[0].parameter
        self.problems = tuple(problems)


@dataclass(frozen=True)
class Link:
    """What a link asks for: the preset it starts from and the resulting config."""

    preset: str
    config: SimulationConfig


def differences(config: SimulationConfig, base: SimulationConfig) -> dict[str, Any]:
    """The settings of `config` that differ from `base`, by dotted name, in table order."""
    return {
        p.name: config.get(p.name) for p in PARAMETERS if config.get(p.name) != base.get(p.name)
    }


@functools.cache
def _preset(name: str) -> SimulationConfig:
    """A preset's config (frozen, so one copy serves every call)."""
    return sims.preset(name)


@functools.lru_cache(maxsize=64)
def preset_on(name: str, robot: str = robots.DEFAULT) -> SimulationConfig:
    """A preset's config on `robot`: the preset's own settings, the robot's defaults for
    what depends on it (`SimulationConfig.with_values`)."""
    base = _preset(name)
    return base if robot == base.robot else base.with_values({ROBOT_KEY: robot})


def nearest_preset(config: SimulationConfig, preferred: str | None = None) -> str:
    """The preset from which `config` differs in the fewest settings, each preset taken
    on `config`'s robot: `preferred` when it is one such (the preset box keeps its preset
    on a tie), else the first in `sims.PRESETS` order."""

    distance = _preset_distances(config).__getitem__
    nearest = min(PRESETS, key=distance)
    if preferred in PRESETS and distance(preferred) == distance(nearest):
        return preferred
    return nearest


@functools.lru_cache(maxsize=256)
def _preset_distances(config: SimulationConfig) -> dict[str, int]:
    """How many settings `config` differs in from each preset on its robot. Configs are
    frozen: every tab opens on the same one and asks this of it three times (0.3 ms a
    time, each setting of each preset read by name)."""
    return {name: len(differences(config, preset_on(name, config.robot))) for name in PRESETS}


def query_of(
    config: SimulationConfig,
    preset: str | None = None,
    *,
    view: View | None = None,
    arms: ArmsView | None = None,
    decimals: Callable[[str], int | None] | None = None,
) -> str:
    """The query string (without "?") of `config`: the preset, then every setting that
    differs from it, then the view's keys.

    Args:
        config: the settings to put in the link.
        preset: the preset to start from; None: the nearest one.
        view: the view to put in the link too (its fields that differ from `View()`).
        arms: what the "Compare arms" folder shows, in the link too (where it differs
            from `ArmsView()`).
        decimals: the decimals the widget of a parameter shows (None: unknown); with
            it, numbers are shortened (see the module docstring), else written exactly.

    Returns:
        e.g. "preset=paper_case_1&antsmc.g0=25.9&case=sat", or on another robot
        "preset=paper_case_1&robot=planar2&...".
    """
    name = nearest_preset(config) if preset is None else preset
    changed = differences(config, preset_on(name, config.robot))
    robot = [] if config.robot == robots.DEFAULT else [f"{ROBOT_KEY}={quote(config.robot)}"]
    parts = [f"{PRESET_KEY}={name}", *robot] + [
        f"{key}={format_value(value, None if decimals is None else decimals(key))}"
        for key, value in changed.items()
    ]
    if view is not None and (written := view_query(view)):
        parts.append(written)
    if arms is not None and (written := arms_query(arms)):
        parts.append(written)
    return "&".join(parts)


def format_value(value: Any, decimals: int | None = None) -> str:
    """A parameter value as a link writes it (what `Parameter.parse` reads back).

    Args:
        value: the value.
        decimals: the decimals its widget shows: a number is then the shortest decimal
            of at least `SIGNIFICANT_DIGITS` digits shown the same; None: exactly.
    """
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return ",".join(format_value(v, decimals) for v in value)
    if isinstance(value, float):
        return _written(_shortened(value, decimals))
    return str(value)


def _shortened(x: float, decimals: int | None) -> float:
    """`x` in its fewest significant digits that read back exactly, or, given the decimals
    its widget shows, in `SIGNIFICANT_DIGITS` or more that the widget shows as it shows
    `x`, whichever is shorter."""
    if decimals is None or not math.isfinite(x) or x == 0:
        return x
    for digits in range(1, 18):
        y = float(f"{x:.{digits}g}")
        if y == x or (digits >= SIGNIFICANT_DIGITS and round(y, decimals) == round(x, decimals)):
            return y
    return x


def _written(x: float) -> str:
    """The shortest text that reads back as exactly `x`, without a "+" (which a query
    reads as a space): 25.9, 15, 1e-05, 1e20."""
    text = repr(x)
    if math.isfinite(x) and text.endswith(".0"):
        text = text[:-2]
    return text.replace("e+", "e")


def view_query(view: View) -> str:
    """The view's keys of a link: the fields of `view` that differ from `View()` ("" when
    none do). The set of controllers is carried, which of them are shown is not."""
    default, parts = View(), []
    if view.controllers != default.controllers:
        parts.append(f"{CONTROLLERS_KEY}={','.join(view.controllers)}")
    if view.quantity != default.quantity:
        parts.append(f"{VIEW_PREFIX}plot={view.quantity.split()[0].lower()}")
    if view.log_error != default.log_error:
        parts.append(f"{VIEW_PREFIX}log={format_value(view.log_error)}")
    if view.presenter != default.presenter:
        parts.append(f"{VIEW_PREFIX}presenter={format_value(view.presenter)}")
    if view.time_range is not None:
        start, end = (_written(_shortened(float(t), 3)) for t in view.time_range)
        parts.append(f"{VIEW_PREFIX}span={start},{end}")
    return "&".join(parts)


def arms_query(arms: ArmsView) -> str:
    """The arms' keys of a link: the fields of `arms` that differ from `ArmsView()` (""
    when none do)."""
    default, parts = ArmsView(), []
    if arms.layout != default.layout:
        name = next(word for word, layout in ARMS_NAMES.items() if layout == arms.layout)
        parts.append(f"{VIEW_PREFIX}arms={name}")
    if arms.magnification != default.magnification:
        parts.append(f"{VIEW_PREFIX}magnify={arms.magnification}")
    return "&".join(parts)


@dataclass(frozen=True)
class ViewLink:
    """What a link asks of the view: `changes` as `View` fields and `arms` as `ArmsView`
    fields (only those it gives and that are valid), and one line per view key it
    skipped."""

    changes: dict[str, Any]
    problems: tuple[str, ...]
    arms: dict[str, Any] = field(default_factory=dict)


def parse_view(query: str) -> ViewLink:
    """The view a link's query asks for; bad view keys are skipped, each with a reason
    (the settings of the link are `parse_query`'s)."""
    # Each view key: what it sets ("view": a `View` field, "arms": an `ArmsView` field),
    # the field, and the reader of its text.
    readers: dict[str, tuple[str, str, Callable[[str], Any]]] = {
        "plot": ("view", "quantity", _plot),
        "log": ("view", "log_error", _flag),
        "presenter": ("view", "presenter", _flag),
        "span": ("view", "time_range", _span),
        "arms": ("arms", "layout", _arms_layout),
        "magnify": ("arms", "magnification", _magnification),
    }
    found: dict[str, dict[str, Any]] = {"view": {}, "arms": {}}
    problems: list[str] = []
    for key, text in _pairs(query):
        if key == CONTROLLERS_KEY:
            reader = ("view", "controllers", controller_set)
        elif not key.startswith(VIEW_PREFIX):
            continue
        else:
            reader = readers.get(key.removeprefix(VIEW_PREFIX))
        if reader is None:
            problems.append(
                f"{key}: unknown view key (known: "
                f"{', '.join(VIEW_PREFIX + name for name in readers)})"
            )
            continue
        target, name, read = reader
        if name in found[target]:
            problems.append(f"{key}: is given twice in the link")
            continue
        try:
            found[target][name] = read(text)
        except ValueError as error:
            problems.append(f"{key}: {error}, got {text!r}")
    return ViewLink(found["view"], tuple(problems), found["arms"])


def controller_set(text: str) -> tuple[str, ...]:
    """The controllers named in "antsmc,ntsmc", in `sims.controllers.TABLE`'s order;
    ValueError for an unknown name or an empty list."""
    names = [name.strip().lower() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in EVERY_CONTROLLER]
    if unknown or not names:
        raise ValueError(
            "must be one or more of " + ", ".join(EVERY_CONTROLLER) + ", separated by commas"
        )
    return tuple(name for name in EVERY_CONTROLLER if name in names)


def _is_setting(key: str) -> bool:
    """A key of the link's config (not viser's, not the view's, not the controller set)."""
    return key not in VISER_KEYS and key != CONTROLLERS_KEY and not key.startswith(VIEW_PREFIX)


def _plot(text: str) -> str:
    if text.lower() not in PLOT_NAMES:
        raise ValueError(f"must be one of {', '.join(PLOT_NAMES)}")
    return PLOT_NAMES[text.lower()]


def _flag(text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise ValueError("must be true or false")
    return text.lower() == "true"


def _arms_layout(text: str) -> str:
    if text.lower() not in ARMS_NAMES:
        raise ValueError(f"must be one of {', '.join(ARMS_NAMES)}")
    return ARMS_NAMES[text.lower()]


def _magnification(text: str) -> int:
    if text not in {str(k) for k in MAGNIFICATIONS}:
        raise ValueError(f"must be one of {', '.join(map(str, MAGNIFICATIONS))}")
    return int(text)


def _span(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        start, end = (float(part) for part in parts)
    except ValueError:
        start = end = math.nan
    if len(parts) != 2 or not (math.isfinite(start) and math.isfinite(end) and 0 <= start < end):
        raise ValueError("must be START,END in s with 0 <= START < END")
    return start, end


def query_part(link: str) -> str:
    """The query of a pasted link, address or bare query: what lies between "?" and "#"
    ("" when there is none)."""
    text = link.strip().split("#", 1)[0]
    if "?" in text:
        return text.split("?", 1)[1]
    return "" if "://" in text or "=" not in text else text


def _pairs(query: str) -> list[tuple[str, str]]:
    """The key-value pairs of a query, %-decoded; "+" is kept (we never write one, and
    "1e+5" typed by hand should read as a number, not "1e 5")."""
    pairs = []
    for item in query.lstrip("?").split("&"):
        if item:
            key, _, value = item.partition("=")
            pairs.append((unquote(key), unquote(value)))
    return pairs


def viser_query(query: str) -> str:
    """The part of a query that viser's client reads (kept when the address bar is
    rewritten), in its original order, as given."""
    kept = [
        item
        for item in query.lstrip("?").split("&")
        if item and unquote(item.partition("=")[0]) in VISER_KEYS
    ]
    return "&".join(kept)


def parse_query(query: str, *, offered: Sequence[str] = robots.NAMES) -> Link:
    """The preset and config a link's query asks for, validated like any config the
    dashboard runs (`Parameter.parse`, `SimulationConfig.with_values`, `limits.check`).

    Args:
        query: the query string, with or without its leading "?".
        offered: the robots the dashboard offers (`python -m app --robot`); a link's
            robot must be one (without `robot`, the PUMA560).

    Returns:
        The link's preset (`paper_case_1` when it names none) and config.

    Raises:
        LinkError: naming each bad parameter and its range; nothing of the link applies.
    """
    if len(query) > MAX_QUERY_CHARS:
        raise LinkError(
            [
                ConfigError(
                    "link",
                    f"is {len(query):,} characters long, more than the {MAX_QUERY_CHARS:,} allowed",
                )
            ]
        )
    preset_name = next(iter(PRESETS))
    values: dict[str, Any] = {}
    problems: list[ConfigError] = []
    seen: set[str] = set()
    for key, text in _pairs(query):
        if not _is_setting(key):
            continue
        if key in seen:
            problems.append(ConfigError(key, "is given twice in the link"))
            continue
        seen.add(key)
        try:
            if key == PRESET_KEY:
                sims.preset(text)
                preset_name = text
            else:
                if key == ROBOT_KEY:
                    limits.check_robot(text, offered)  # before anything reads a file
                values[key] = parameter(key).parse(text)
        except ConfigError as error:
            problems.append(error)
    if ROBOT_KEY not in seen:
        try:
            limits.check_robot(robots.DEFAULT, offered)
        except ConfigError as error:
            problems.append(error)
    if problems:
        raise LinkError(problems)
    try:
        config = limits.check(sims.preset(preset_name).with_values(values))
    except ConfigError as error:
        raise LinkError([error]) from None
    return Link(preset_name, config)


def open_link(
    url: str | None, default_preset: str, *, offered: Sequence[str] = robots.NAMES
) -> tuple[Link, LinkError | None]:
    """What a tab opened at `url` starts with.

    Args:
        url: the page's address (or a pasted link, or a bare query); None: unknown.
        default_preset: the preset a tab opens with when the link asks for nothing.
        offered: the robots the dashboard offers; a tab the link asks nothing of opens
            on the first.

    Returns:
        The link's preset and config, and None; or, when the link is invalid, the
        default preset's and the error saying what was wrong.
    """
    query = query_part(url or "")
    default = Link(default_preset, preset_on(default_preset, offered[0]))
    if not [key for key, _ in _pairs(query) if _is_setting(key)]:
        return default, None
    try:
        return parse_query(query, offered=offered), None
    except LinkError as error:
        return default, error
