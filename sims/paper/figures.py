"""The paper's Figures 3-12 and the robustness figures, drawn from results.

Every figure of Section IV in the paper's layout (`draw_figure`: panels (a), (b), (c) for
joints 1-3, stacked, the controllers overlaid, one case a figure; a panel per joint for
another robot than the PUMA560, its name in the title), the box plots of a
Monte Carlo table (`draw_robustness`: max |e|, RMS e, chattering and the initial peak
torque, a panel per case) and the heat map of one metric over a two-parameter grid of a
saved sweep table (`draw_heat_map`); `write_*` save them. This module only draws: every
number comes from results and their metrics (`sims.paper.runs` makes them) or from a
sweep table. pandas and Dask are imported only for the tables (the other commands start
without them).

`python -m sims figures` (`sims.cli.figures`) runs the cases and the Monte Carlo and
draws everything here beside the report (`sims.paper.report`).
"""

from __future__ import annotations

import math
import string
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.offsetbox import AnchoredOffsetbox, TextArea, VPacker
from matplotlib.text import Text

from sims import robots
from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.controllers import CASE_NAMES, CODES, COLOURS, PROPOSED
from sims.controllers import CASES as CASE_TABLE
from sims.metric_table import Metric
from sims.metric_table import metric as metric_info
from sims.paper import claims
from sims.paper.claims import Results
from sims.paper.runs import DEFAULT_PRESET, preset_pair
from sims.parameters import ConfigError
from sims.result import OK, SimulationResult

if TYPE_CHECKING:
    import pandas as pd

CASES = CASE_NAMES
CASE_TITLES = {case.name: case.title for case in CASE_TABLE}

CONTROLLER_COLORS = COLOURS
DESIRED_COLOR = "black"
FIGURE_SIZE = (7.5, 8.0)  # inches; with DPI the PNGs are 750 x 800 pixels
PANELS = 3  # joints FIGURE_SIZE holds; a robot with more grows the figure by a third each
DPI = 100
LEGEND_GAP_PX = 12  # between the top panel's title and the legend beside it
MARGINS = {"left": 0.115, "right": 0.975, "top": 0.915, "bottom": 0.075, "hspace": 0.28}
TITLE_Y = 0.98  # the figure's title (matplotlib's default height)
FORMATS = ("png", "svg", "pdf")
INITIAL_PERIOD = 0.5  # s; the span of sims.metrics' peak_torque_initial
# Agg draws a 20,000-sample chattering line about four times faster in chunks.
RC_PARAMS = {"agg.path.chunksize": 500}
# The metrics of the robustness figures and heat maps: those of `sims.study.sweep_table`'s
# summary (tested equal), each run's worst joint for the per-joint ones.
ROBUSTNESS_METRICS = ("max_abs_error", "rms_error", "chattering", "peak_torque_initial")
ROBUSTNESS_SIZE = (7.5, 4.2)  # inches: two panels side by side, Case 1 | Case 2
HEAT_MAP_PANEL = (3.4, 3.0)  # inches per panel
HEAT_MAP_ANNOTATED_CELLS = 120  # write each cell's value up to this many cells a panel
HEAT_MAP_LABEL_SIZE = 6.5  # pt: a cell's label, shrunk to fit its cell
HEAT_MAP_MIN_LABEL_SIZE = 4.0  # pt: below this the labels are left out, unreadable
HEAT_MAP_LABEL_FILL = 0.9  # the share of a cell's width and height its label may take
NOMINAL_MARKER = {"marker": "D", "color": "black", "markersize": 4.5, "linestyle": "none"}
NOMINAL_OFFSET = 0.4  # box widths are 0.55: the nominal plant's diamond sits to the right


@dataclass(frozen=True)
class Quantity:
    """A time series the figures plot, per joint."""

    name: str
    title: str  # the words of the paper's caption
    ylabel: str
    values: Callable[[SimulationResult], np.ndarray | None]
    controllers: tuple[str, ...] | None = None  # None: every controller of the results
    desired: bool = False
    dense: bool = False  # switching signals: thin lines, every sample
    log_ylabel: str = ""  # the "log" variant plots the magnitude
    log_floor: float = 1e-9  # lower limit of the log axis; exact zeros are not drawn


QUANTITIES = {
    q.name: q
    for q in (
        Quantity("positions", "Tracking positions", r"$\theta$ (rad)", lambda r: r.q, desired=True),
        Quantity(
            "errors",
            "Tracking errors",
            r"$e = \theta - \theta_d$ (rad)",
            lambda r: r.tracking_error,
            log_ylabel=r"$|e|$ (rad)",
        ),
        Quantity("torques", "Control inputs", r"$\tau$ (N m)", lambda r: r.torque, dense=True),
        Quantity(
            "sliding",
            "Sliding variables",
            r"$s$ (rad/s; NTSMC: rad)",
            lambda r: r.sliding_variable,
            dense=True,
            log_ylabel=r"$|s|$ (rad/s; NTSMC: rad)",
            log_floor=1e-7,
        ),
        Quantity(
            "adaptive",
            "Adaptive gains",
            r"$\hat{\Psi}$ (rad/s$^2$)",
            lambda r: r.adaptive_gain,
            controllers=("antsmc",),
        ),
    )
}


@dataclass(frozen=True)
class FigureSpec:
    """One output figure: the paper's figure number, what it plots, and a variant.

    Variants: "" as in the paper; "log" plots |e| on a log axis; "initial" shows the
    first INITIAL_PERIOD seconds only.
    """

    number: int
    quantity: str
    case: str
    variant: str = ""

    @property
    def stem(self) -> str:
        suffix = f"_{self.variant}" if self.variant else ""
        return f"fig{self.number:02d}_{self.quantity}_{self.case}{suffix}"

    @property
    def title(self) -> str:
        words = QUANTITIES[self.quantity].title
        if self.variant == "log":
            words += ", magnitude on a log scale"
        elif self.variant == "initial":
            words += f", first {INITIAL_PERIOD:g} s"
        return f"Fig. {self.number}: {words}, {CASE_TITLES[self.case]}"


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(3, "positions", "sign"),
    FigureSpec(4, "errors", "sign"),
    FigureSpec(4, "errors", "sign", "log"),
    FigureSpec(5, "torques", "sign"),
    FigureSpec(5, "torques", "sign", "initial"),
    FigureSpec(6, "positions", "sat"),
    FigureSpec(7, "errors", "sat"),
    FigureSpec(7, "errors", "sat", "log"),
    FigureSpec(8, "torques", "sat"),
    FigureSpec(8, "torques", "sat", "initial"),
    FigureSpec(9, "sliding", "sign"),
    FigureSpec(9, "sliding", "sign", "log"),
    FigureSpec(10, "sliding", "sat"),
    FigureSpec(10, "sliding", "sat", "log"),
    FigureSpec(11, "adaptive", "sign"),
    FigureSpec(12, "adaptive", "sat"),
)


# Drawing.
def settings_text(config: SimulationConfig, preset_name: str) -> str:
    """The footnote every figure carries, so an image says how it was made."""
    beta = config.antsmc.effective_beta
    beta_reading = "tied to γ" if config.antsmc.beta is None else "as printed"
    period = (
        "every step" if config.control_period is None else f"{config.control_period * 1e3:g} ms"
    )
    robot = "" if config.robot == robots.DEFAULT else f"robot {config.robot_model.name}, "
    return (
        f"{robot}preset {preset_name}, β = {beta:.4g} ({beta_reading}), dt = {config.dt:g} s, "
        f"control {period}, horizon {config.duration:g} s"
    )


def draw_figure(
    spec: FigureSpec, results: dict[str, SimulationResult], footnote: str = ""
) -> Figure:
    """One figure of one case: a panel per joint, stacked: (a)-(c) for the PUMA560's
    joints 1-3."""
    quantity = QUANTITIES[spec.quantity]
    any_result = next(iter(results.values()))
    config = any_result.config
    joints = config.dof
    width, height = FIGURE_SIZE
    figure = Figure(figsize=(width, height * max(joints, PANELS) / PANELS), dpi=DPI)
    # Fixed margins rather than a layout engine: every figure of a robot has the same size
    # and furniture, and constrained layout would double the drawing time.
    margins, title_y = _layout(joints)
    axes = figure.subplots(joints, 1, sharex=True, squeeze=False, gridspec_kw=margins)[:, 0]
    drawn = draw_order(results) if quantity.controllers is None else quantity.controllers
    panel_titles = []
    for joint, ax in enumerate(axes):
        lines = []
        for name in drawn:
            result = results.get(name)
            values = None if result is None else quantity.values(result)
            if values is not None:
                y = np.abs(values[:, joint]) if spec.variant == "log" else values[:, joint]
                lines.append((name, result.time, y))
        # Switching signals are bands of chatter at the control rate: thin lines, every
        # sample, the widest band drawn first so the narrower ones stay visible on top of
        # it. In vector formats they are an embedded raster, or an SVG would be megabytes.
        # (No transparency: Agg draws long lines in chunks, which would show as stripes.)
        dense = quantity.dense or spec.variant == "log"
        if dense:
            lines.sort(key=lambda line: -_roughness(line[2]))
        for name, t, y in lines:
            ax.plot(
                t,
                y,
                color=CONTROLLER_COLORS[name],
                linewidth=0.5 if dense else 1.2,
                label=CONTROLLER_NAMES[name],
                rasterized=dense,
            )
        if quantity.desired:
            ax.plot(
                any_result.time,
                any_result.q_des[:, joint],
                color=DESIRED_COLOR,
                linestyle="--",
                linewidth=1.0,
                label="Desired",
            )
        panel_titles.append(
            ax.set_title(
                f"({string.ascii_lowercase[joint]}) Joint {joint + 1}", loc="left", fontsize=10
            )
        )
        ax.grid(True, linewidth=0.4, alpha=0.5)
        if spec.variant == "log":
            ax.set_ylabel(quantity.log_ylabel)
            ax.set_yscale("log")
            ax.set_ylim(bottom=quantity.log_floor)
        else:
            ax.set_ylabel(quantity.ylabel)
        if spec.quantity == "sliding" and spec.variant == "log":
            ax.axhline(
                claims.SLIDING_TOLERANCE,
                color="black",
                linestyle=":",
                linewidth=1.2,
                label="Sliding tolerance",
                zorder=5,
            )
        if spec.quantity == "errors":
            ax.axvspan(
                config.window_start,
                config.duration,
                color="0.5",
                alpha=0.12,
                linewidth=0,
                label="Metric window",
            )
        if spec.quantity == "errors" and spec.variant == "log":
            _annotate(ax, results, metric_info("max_abs_error"), joint, ".1e", " in window")
        if spec.variant == "initial":
            ax.set_xlim(0.0, INITIAL_PERIOD)
            _annotate(ax, results, metric_info("peak_torque_initial"), joint, ".1f")
        else:
            ax.set_xlim(0.0, config.duration)
    axes[-1].set_xlabel("Time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: _legend_rank(labels[i]))
    legend = _legend_beside(
        panel_titles[0], [handles[i] for i in order], [labels[i] for i in order]
    )
    for line in legend.get_lines():
        line.set_linewidth(2.0)
    robot = "" if config.robot == robots.DEFAULT else f", {config.robot_model.title}"
    figure.suptitle(spec.title + robot, fontsize=11, y=title_y)
    if footnote:
        figure.text(0.99, 0.004, footnote, ha="right", va="bottom", fontsize=6.5, color="0.35")
    return figure


def _layout(joints: int) -> tuple[dict[str, float], float]:
    """MARGINS and the title's height (figure fractions) for a figure of `joints` panels:
    a taller figure (more than PANELS) keeps the title's and the time axis's room in
    inches."""
    if joints <= PANELS:
        return MARGINS, TITLE_Y
    scale = joints / PANELS
    margins = {**MARGINS, "top": 1.0 - (1.0 - MARGINS["top"]) / scale,
               "bottom": MARGINS["bottom"] / scale}  # fmt: skip
    return margins, 1.0 - (1.0 - TITLE_Y) / scale


def _legend_beside(title: Text, handles: list, labels: list[str]) -> Legend:
    """The legend above the top panel, right of its "(a) Joint 1" `title`: in one row
    when it fits there, else in as few rows as do (five controllers and more)."""
    ax = title.axes
    gap = title.get_window_extent().x1 + LEGEND_GAP_PX
    for rows in range(1, len(labels) + 1):
        columns = math.ceil(len(labels) / rows)
        legend = ax.legend(
            handles,
            labels,
            loc="lower right",
            bbox_to_anchor=(1.0, 1.0),
            ncols=columns,
            fontsize=8,
            frameon=False,
            borderaxespad=0.1,
            handlelength=1.5,
            columnspacing=1.0,
        )
        if columns == 1 or legend.get_window_extent().x0 >= gap:
            break
    return legend


def draw_order(results: dict[str, SimulationResult]) -> tuple[str, ...]:
    """The controllers of `results` in the table's order (the paper's baselines, the
    rivals, user laws), the proposed law last: drawn last is drawn on top (dense plots
    reorder by band width, see draw_figure)."""
    return tuple(sorted(results, key=lambda name: (name == PROPOSED, CODES[name])))


def _roughness(y: np.ndarray) -> float:
    """Mean sample-to-sample change, larger for a wider chattering band."""
    steps = np.abs(np.diff(y))
    return float(np.nanmean(steps)) if steps.size and np.isfinite(steps).any() else 0.0


def _legend_rank(label: str) -> int:
    names = list(CONTROLLER_NAMES.values())  # the table's order, user laws included
    names += ["Desired", "Metric window", "Sliding tolerance"]
    return names.index(label) if label in names else len(names)


def _annotate(ax, results, m: Metric, joint: int, fmt: str, where: str = "") -> None:
    """A small box in the top right listing one metric per controller, each line in the
    controller's colour, headed by its label and `where` (" in window")."""
    rows = [TextArea(m.label + where, textprops={"fontsize": 7.5})]
    for name in sorted(results, key=CODES.__getitem__):
        result = results.get(name)
        values = None if result is None else m.read(result)
        if values is not None:
            rows.append(
                TextArea(
                    f"{CONTROLLER_NAMES[name]}: {values[joint]:{fmt}} {m.unit}",
                    textprops={"fontsize": 7.5, "color": CONTROLLER_COLORS[name]},
                )
            )
    if len(rows) == 1:
        return
    box = AnchoredOffsetbox(
        loc="upper right",
        child=VPacker(children=rows, pad=0, sep=1),
        pad=0.3,
        borderpad=0.4,
        frameon=True,
    )
    box.patch.set(facecolor="white", edgecolor="0.8", alpha=0.85)
    ax.add_artist(box)


def write_figures(
    results: Results,
    out: Path,
    *,
    formats: tuple[str, ...] = ("png", "svg"),
    presets: dict[str, str] | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[Path]:
    """Draw every figure of FIGURES and save it in each format. `presets` (case -> preset
    name, default the paper's pair) only labels the figures. Returns the paths."""
    presets = preset_pair(DEFAULT_PRESET) if presets is None else presets
    written: list[Path] = []
    for index, spec in enumerate(FIGURES):
        case_results = results[spec.case]
        config = next(iter(case_results.values())).config
        with matplotlib.rc_context(RC_PARAMS):
            figure = draw_figure(spec, case_results, settings_text(config, presets[spec.case]))
            for extension in formats:
                path = out / f"{spec.stem}.{extension}"
                figure.savefig(path, dpi=DPI, metadata=_metadata(extension))
                written.append(path)
        if progress is not None:
            progress((index + 1) / len(FIGURES))
    return written


def _metadata(extension: str) -> dict | None:
    """No creation dates, so rerunning with the same settings gives the same files."""
    if extension == "svg":
        return {"Date": None}
    if extension == "pdf":
        return {"CreationDate": None}
    return None


# Robustness: box plots of a Monte Carlo, heat maps of a grid.
def robustness_stem(metric: str) -> str:
    """`robustness_max_abs_error`: the file name of a metric's box plots."""
    return f"robustness_{metric}"


def robustness_title(metric: str, plants: int) -> str:
    m = metric_info(metric)
    worst = ", worst joint" if m.per_joint else ""
    return f"Monte Carlo over {plants} plants: {m.label}{worst}"


def draw_robustness(
    table: pd.DataFrame, metric: str, *, nominal: Results | None = None, footnote: str = ""
) -> Figure:
    """Box plots of one metric over a Monte Carlo table (`sims.paper.robustness`): a panel per
    case, a box per controller over the runs that completed (whiskers 5-95 %, the plants
    beyond them as points, the worst among them), the nominal plant's value as a diamond
    when `nominal` is given. The y axis is logarithmic when the values span a decade."""
    from sims.study.sweep_table import run_value

    m = metric_info(metric)
    cases = [case for case in CASES if (table["case"] == case).any()]
    figure = Figure(figsize=ROBUSTNESS_SIZE, dpi=DPI)
    axes = figure.subplots(1, len(cases), sharey=True, squeeze=False,
                           gridspec_kw={"left": 0.11, "right": 0.98, "top": 0.84,
                                        "bottom": 0.22, "wspace": 0.06})[0]  # fmt: skip
    everything = []
    for ax, case in zip(axes, cases):
        labels = []
        for position, name in enumerate(CONTROLLERS, start=1):
            runs = table[(table["case"] == case) & (table["controller"] == name)]
            values = run_value(runs[runs["status"] == OK], metric).to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            everything.append(values)
            diverged = len(runs) - int((runs["status"] == OK).sum())
            labels.append(CONTROLLER_NAMES[name] + (f"\n{diverged} of {len(runs)} diverged"
                                                    if diverged else ""))  # fmt: skip
            color = CONTROLLER_COLORS[name]
            if values.size:
                ax.boxplot(values, positions=[position], widths=0.55, whis=(5, 95),
                           patch_artist=True,
                           boxprops={"facecolor": to_rgba(color, 0.3),
                                     "edgecolor": color, "linewidth": 1.5},
                           whiskerprops={"color": color, "linewidth": 1.5},
                           capprops={"color": color, "linewidth": 1.5},
                           medianprops={"color": "black", "linewidth": 1.5},
                           flierprops={"marker": "o", "markersize": 3, "markerfacecolor": color,
                                       "markeredgecolor": color})  # fmt: skip
            value = _nominal_value(nominal, case, name, metric)
            if value is not None:  # beside the box, which it would hide
                ax.plot([position + NOMINAL_OFFSET], [value], label="Nominal plant",
                        **NOMINAL_MARKER)  # fmt: skip
        ax.set_xticks(range(1, len(CONTROLLERS) + 1), labels, fontsize=8.5)
        ax.set_xlim(0.4, len(CONTROLLERS) + 0.6)
        ax.set_title(CASE_TITLES[case], loc="left", fontsize=10)
        ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)
    finite = np.concatenate(everything) if everything else np.array([])
    positive = finite[finite > 0]
    if positive.size and positive.size == finite.size and positive.max() >= 10 * positive.min():
        axes[0].set_yscale("log")
    axes[0].set_ylabel(f"{m.label} ({m.unit})")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[-1].legend(handles[:1], labels[:1], loc="lower right", bbox_to_anchor=(1.0, 1.0),
                        fontsize=8, frameon=False, borderaxespad=0.1)  # fmt: skip
    plants = int(table["plant"].nunique()) if "plant" in table else len(table)
    figure.suptitle(robustness_title(metric, plants), fontsize=11)
    if footnote:
        figure.text(0.99, 0.004, footnote, ha="right", va="bottom", fontsize=6.5, color="0.35")
    return figure


def _nominal_value(nominal: Results | None, case: str, name: str, metric: str) -> float | None:
    """The nominal run's value of a metric, the worst joint's for a per-joint one."""
    run = (nominal or {}).get(case, {}).get(name)
    value = None if run is None else metric_info(metric).read(run)
    if value is None:
        return None
    return float(max(value)) if isinstance(value, tuple) else float(value)


def write_robustness_figures(
    table: pd.DataFrame,
    out: Path,
    *,
    formats: tuple[str, ...] = ("png", "svg"),
    nominal: Results | None = None,
    footnote: str = "",
) -> list[Path]:
    """Draw the box plots of every ROBUSTNESS_METRICS metric and save them in each format.
    Returns the paths."""
    written = []
    for metric in ROBUSTNESS_METRICS:
        figure = draw_robustness(table, metric, nominal=nominal, footnote=footnote)
        written += _save(figure, out / robustness_stem(metric), formats)
    return written


def heat_map_stem(metric: str) -> str:
    """`heat_map_max_abs_error`: the file name of a metric's heat map."""
    return f"heat_map_{metric}"


def draw_heat_map(
    table: pd.DataFrame,
    metric: str = "max_abs_error",
    *,
    x: str | None = None,
    y: str | None = None,
    footnote: str = "",
) -> Figure:
    """One metric over a two-parameter grid of a sweep table, a panel per controller
    (columns) and case (rows) in the table.

    Args:
        table: a sweep table (`sims.study.sweep.run_sweep`, or `sims.study.sweep_table.read_table`).
        metric: a metric of `sims.metric_table`; per-joint ones by their worst joint.
        x, y: the grid's parameters; by default the table's two grid axes (its metadata).

    Returns:
        The figure. A cell is the median over its runs that completed (the plants of a
        Monte Carlo inside the grid), grey when none did; the lowest cell is outlined.

    Raises:
        ConfigError: no x and y given and the table's grid has not exactly two axes with
            more than one value.
    """
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Rectangle

    from sims.paper import robustness

    if x is None or y is None:
        axes_found = robustness.grid_axes(table)
        if len(axes_found) != 2:
            raise ConfigError("--sweep", "a heat map needs a grid of two parameters of more "
                                         "than one value each (two --grid options); the table "
                                         f"has {len(axes_found)}")  # fmt: skip
        (x, _), (y, _) = axes_found
    cells = robustness.grid_cells(table, metric, x, y)
    m = metric_info(metric)
    controllers = [c for c in CONTROLLERS if any(key[0] == c for key in cells.values)]
    cases = [c for c in CASES if any(key[1] == c for key in cells.values)]
    width, height = HEAT_MAP_PANEL
    size = (1.6 + width * len(controllers), 1.0 + height * len(cases))
    figure = Figure(figsize=size, dpi=DPI, layout="constrained")
    if footnote:  # room for it below the layout
        footnote_height = 0.22 * (footnote.count("\n") + 1) / size[1]
        figure.get_layout_engine().set(rect=(0.0, footnote_height, 1.0, 1.0 - footnote_height))
    axes = figure.subplots(len(cases), len(controllers), squeeze=False)
    finite = np.concatenate([v[np.isfinite(v)] for v in cells.values.values()])
    logarithmic = finite.size > 0 and finite.min() > 0 and finite.max() >= 10 * finite.min()
    bounds = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    norm = LogNorm(*bounds) if logarithmic else Normalize(*bounds)
    mesh = None
    shape = (len(cells.y_values), len(cells.x_values))
    labelled = []  # (axes, values, diverged) of the panels whose cells get labels
    for row, case in enumerate(cases):
        for column, controller in enumerate(controllers):
            ax = axes[row][column]
            values = cells.values.get((controller, case), np.full(shape, np.nan))
            diverged = cells.diverged.get((controller, case), np.zeros(shape, dtype=int))
            ax.set_facecolor("0.85")
            mesh = ax.pcolormesh(
                np.arange(shape[1] + 1) - 0.5,
                np.arange(shape[0] + 1) - 0.5,
                np.ma.masked_invalid(values),
                cmap="viridis",
                norm=norm,
            )
            if values.size <= HEAT_MAP_ANNOTATED_CELLS:
                labelled.append((ax, values, diverged))
            if np.isfinite(values).any():
                i, j = np.unravel_index(np.nanargmin(values), values.shape)
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="tab:red",
                                       linewidth=2.0))  # fmt: skip
            ax.set_xticks(range(shape[1]), [_tick(v) for v in cells.x_values], fontsize=8,
                          rotation=45 if shape[1] > 6 else 0)  # fmt: skip
            ax.set_yticks(range(shape[0]), [_tick(v) for v in cells.y_values], fontsize=8)
            ax.set_xlabel(cells.x, fontsize=9)
            if column == 0:
                ax.set_ylabel(cells.y, fontsize=9)
            ax.set_title(f"{CONTROLLER_NAMES[controller]}, {CASE_TITLES[case]}", loc="left",
                         fontsize=9)  # fmt: skip
    worst = ", worst joint" if m.per_joint else ""
    over = (f", median over {cells.runs_per_cell} runs a cell" if cells.runs_per_cell > 1
            else "")  # fmt: skip
    figure.colorbar(mesh, ax=axes, label=f"{m.label}{worst} ({m.unit})")
    figure.suptitle(f"{m.label}{worst} over the {cells.x} x {cells.y} grid{over}", fontsize=10)
    if footnote:
        figure.text(0.99, 0.004, footnote, ha="right", va="bottom", fontsize=6.5, color="0.35")
    if labelled:
        figure.draw_without_rendering()  # the layout, so that the cells have a size
        for ax, values, diverged in labelled:
            _annotate_cells(ax, values, diverged, norm)
    return figure


def _annotate_cells(ax, values: np.ndarray, diverged: np.ndarray, norm) -> None:
    """Each cell's value (and its diverged runs) in a colour that reads on the cell, in
    one font size for the panel that fits every label in its cell; none if that size
    would be unreadable. Needs the figure's layout done."""
    labels = []
    for i, j in np.ndindex(values.shape):
        value = values[i, j]
        text = "-" if not np.isfinite(value) else cell_text(value)
        if diverged[i, j]:
            text += f"\n{diverged[i, j]} div."
        dark = np.isfinite(value) and norm(value) < 0.6
        labels.append(
            ax.text(
                j,
                i,
                text,
                ha="center",
                va="center",
                fontsize=HEAT_MAP_LABEL_SIZE,
                color="white" if dark else "black",
            )
        )
    panel = ax.get_window_extent()
    cell_width, cell_height = panel.width / values.shape[1], panel.height / values.shape[0]
    extents = [label.get_window_extent() for label in labels]
    # A label's extent scales with its font size.
    fit = HEAT_MAP_LABEL_FILL * min(
        min(cell_width / e.width, cell_height / e.height)
        for e in extents
        if e.width > 0 and e.height > 0
    )
    size = min(HEAT_MAP_LABEL_SIZE, HEAT_MAP_LABEL_SIZE * fit)
    for label in labels:
        if size < HEAT_MAP_MIN_LABEL_SIZE:
            label.remove()
        else:
            label.set_fontsize(size)


def cell_text(value: float) -> str:
    """A heat-map cell's value in two significant digits, its exponent without padding:
    "3.8e-6", "0.25", "1.2e3"."""
    text = f"{value:.2g}"
    mantissa, separator, exponent = text.partition("e")
    return f"{mantissa}e{int(exponent)}" if separator else text


def _tick(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def write_heat_maps(
    table: pd.DataFrame,
    out: Path,
    *,
    formats: tuple[str, ...] = ("png", "svg"),
    x: str | None = None,
    y: str | None = None,
    footnote: str = "",
) -> list[Path]:
    """The heat map of every ROBUSTNESS_METRICS metric, saved in each format."""
    written = []
    for metric in ROBUSTNESS_METRICS:
        figure = draw_heat_map(table, metric, x=x, y=y, footnote=footnote)
        written += _save(figure, out / heat_map_stem(metric), formats)
    return written


def _save(figure: Figure, stem: Path, formats: tuple[str, ...]) -> list[Path]:
    paths = []
    for extension in formats:
        path = stem.with_name(f"{stem.name}.{extension}")
        figure.savefig(path, dpi=DPI, metadata=_metadata(extension))
        paths.append(path)
    return paths


def sweep_figures(path: Path, out: Path, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Draw a saved sweep table (`python -m sims sweep --out FILE`): heat maps when its
    grid has two axes, else box plots when it is a Monte Carlo.

    Raises:
        ConfigError: the file cannot be read, or holds neither.
    """
    from sims.paper import robustness
    from sims.study import sweep_table

    if Path(path).suffix.lower() not in sweep_table.FORMATS:
        raise ConfigError("--sweep", f"must end in .parquet or .csv, got {str(path)!r}")
    if not Path(path).is_file():
        raise ConfigError("--sweep", f"no such file: {path}")
    try:
        table = sweep_table.read_table(path)
    except (OSError, ValueError, KeyError) as error:
        raise ConfigError("--sweep", f"cannot read {path}: {error}") from None
    base = table.attrs.get("base_config")
    footnote = f"table {Path(path).name}" + (
        f", base dt = {base.dt:g} s, horizon {base.duration:g} s" if base is not None else ""
    )
    axes_found = robustness.grid_axes(table)
    if len(axes_found) != 2 and (axes_found or robustness.PLANT_COLUMN not in table):
        raise ConfigError("--sweep", f"{path} is neither a two-parameter grid (it has "
                                     f"{len(axes_found)} grid axes of more than one value) "
                                     "nor a Monte Carlo")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    if len(axes_found) == 2:
        return write_heat_maps(table, out, formats=formats, footnote=footnote)
    if base is not None:
        footnote += f"\nplants: {robustness.spread_text(base)}"
    return write_robustness_figures(table, out, formats=formats, footnote=footnote)
