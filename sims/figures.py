"""`python -m sims figures`: the counterparts of the paper's Figures 3-12, and a report.

Runs Case 1 (sign switching) and Case 2 (saturation) with all three controllers at the
paper's settings, draws each figure of Section IV in the paper's layout (panels (a), (b),
(c) for joints 1-3, stacked, the controllers overlaid), and writes `report.md` and
`report.html` (see `sims.report`) beside the images. This module only draws: every
number comes from `sims.simulate_all` results and their metrics.

The lead's CLI wires it in as a subcommand with `add_arguments(parser)` and `main(args)`.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.offsetbox import AnchoredOffsetbox, TextArea, VPacker

from . import claims, report
from .claims import Results
from .config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from .parameters import ConfigError, parameter
from .presets import PRESETS, preset
from .result import OK, SimulationResult
from .simulation import simulate_all

CASES = ("sign", "sat")
CASE_TITLES = {"sign": "Case 1, sign(s)", "sat": "Case 2, sat(s/ε*)"}

# --preset names one member of a pair; the pair gives the Case 1 and Case 2 runs. The
# members of a pair differ only in the switching function (tested).
PRESET_PAIRS: tuple[dict[str, str], ...] = (
    {"sign": "paper_case_1", "sat": "paper_case_2"},
    {"sign": "paper_case_1_as_printed", "sat": "paper_case_2_as_printed"},
)
DEFAULT_PRESET = "paper_case_1"

CONTROLLER_COLORS = {"antsmc": "tab:red", "smc": "tab:blue", "ntsmc": "tab:green"}
DESIRED_COLOR = "black"
# Drawn last means drawn on top (dense plots reorder by band width, see draw_figure).
DRAW_ORDER = ("smc", "ntsmc", "antsmc")
FIGURE_SIZE = (7.5, 8.0)  # inches; with DPI the PNGs are 750 x 800 pixels
DPI = 100
MARGINS = {"left": 0.115, "right": 0.975, "top": 0.915, "bottom": 0.075, "hspace": 0.28}
FORMATS = ("png", "svg", "pdf")
INITIAL_PERIOD = 0.5  # s; the span of sims.metrics' peak_torque_initial
# Agg draws a 20,000-sample chattering line about four times faster in chunks.
RC_PARAMS = {"agg.path.chunksize": 500}

ProgressCallback = Callable[[float, str], None]


@dataclass(frozen=True)
class Quantity:
    """A time series the figures plot, per joint."""

    name: str
    title: str  # the words of the paper's caption
    ylabel: str
    values: Callable[[SimulationResult], np.ndarray | None]
    controllers: tuple[str, ...] = DRAW_ORDER
    desired: bool = False
    dense: bool = False  # switching signals: thin lines, every sample
    log_ylabel: str = ""  # the "log" variant plots the magnitude
    log_floor: float = 1e-9  # lower limit of the log axis; exact zeros are not drawn


QUANTITIES = {
    q.name: q
    for q in (
        Quantity("positions", "Tracking positions", r"$\theta$ (rad)", lambda r: r.q,
                 desired=True),
        Quantity("errors", "Tracking errors", r"$e = \theta - \theta_d$ (rad)",
                 lambda r: r.tracking_error, log_ylabel=r"$|e|$ (rad)"),
        Quantity("torques", "Control inputs", r"$\tau$ (N m)", lambda r: r.torque, dense=True),
        Quantity("sliding", "Sliding variables", r"$s$ (rad/s; NTSMC: rad)",
                 lambda r: r.sliding_variable, dense=True,
                 log_ylabel=r"$|s|$ (rad/s; NTSMC: rad)", log_floor=1e-7),
        Quantity("adaptive", "Adaptive gains", r"$\hat{\Psi}$ (rad/s$^2$)",
                 lambda r: r.adaptive_gain, controllers=("antsmc",)),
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


# Runs.
def preset_pair(name: str) -> dict[str, str]:
    """The Case 1 and Case 2 preset names of the pair that `name` belongs to."""
    for pair in PRESET_PAIRS:
        if name in pair.values():
            return dict(pair)
    raise ConfigError("preset", f"must be one of {', '.join(PRESETS)}, got {name!r}")


def case_configs(
    preset_name: str = DEFAULT_PRESET,
    *,
    dt: float | None = None,
    duration: float | None = None,
    values: dict | None = None,
) -> dict[str, SimulationConfig]:
    """The Case 1 and Case 2 configs: the preset pair with the same overrides on both."""
    overrides = dict(values or {})
    if dt is not None:
        overrides["dt"] = dt
    if duration is not None:
        overrides["duration"] = duration
    return {case: preset(name).with_values(overrides)
            for case, name in preset_pair(preset_name).items()}


def run_cases(
    configs: dict[str, SimulationConfig], progress: Callable[[float], None] | None = None
) -> Results:
    """All three controllers on each case's config; `progress` gets the overall fraction."""
    results: Results = {}
    for index, (case, config) in enumerate(configs.items()):
        def report_fraction(fraction: float, index: int = index) -> None:
            if progress is not None:
                progress((index + fraction) / len(configs))

        results[case] = simulate_all(config, CONTROLLERS, progress=report_fraction)
    return results


# Drawing.
def settings_text(config: SimulationConfig, preset_name: str) -> str:
    """The footnote every figure carries, so an image says how it was made."""
    beta = config.antsmc.effective_beta
    beta_reading = "tied to γ" if config.antsmc.beta is None else "as printed"
    period = ("every step" if config.control_period is None
              else f"{config.control_period * 1e3:g} ms")
    return (f"preset {preset_name}, β = {beta:.4g} ({beta_reading}), dt = {config.dt:g} s, "
            f"control {period}, horizon {config.duration:g} s")


def draw_figure(spec: FigureSpec, results: dict[str, SimulationResult], footnote: str = ""
                ) -> Figure:
    """One figure of one case: three stacked panels, (a)-(c) for joints 1-3."""
    quantity = QUANTITIES[spec.quantity]
    figure = Figure(figsize=FIGURE_SIZE, dpi=DPI)
    # Fixed margins rather than a layout engine: every figure has the same size and
    # furniture, and constrained layout would double the drawing time.
    axes = figure.subplots(3, 1, sharex=True, gridspec_kw=MARGINS)
    any_result = next(iter(results.values()))
    config = any_result.config
    for joint, ax in enumerate(axes):
        lines = []
        for name in quantity.controllers:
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
            ax.plot(t, y, color=CONTROLLER_COLORS[name], linewidth=0.5 if dense else 1.2,
                    label=CONTROLLER_NAMES[name], rasterized=dense)
        if quantity.desired:
            ax.plot(any_result.time, any_result.q_des[:, joint], color=DESIRED_COLOR,
                    linestyle="--", linewidth=1.0, label="Desired")
        ax.set_title(f"({'abc'[joint]}) Joint {joint + 1}", loc="left", fontsize=10)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        if spec.variant == "log":
            ax.set_ylabel(quantity.log_ylabel)
            ax.set_yscale("log")
            ax.set_ylim(bottom=quantity.log_floor)
        else:
            ax.set_ylabel(quantity.ylabel)
        if spec.quantity == "sliding" and spec.variant == "log":
            ax.axhline(claims.SLIDING_TOLERANCE, color="black", linestyle=":", linewidth=1.2,
                       label="Sliding tolerance", zorder=5)
        if spec.quantity == "errors":
            ax.axvspan(config.window_start, config.duration, color="0.5", alpha=0.12,
                       linewidth=0, label="Metric window")
        if spec.quantity == "errors" and spec.variant == "log":
            _annotate(ax, results, "max |e| in window", "rad",
                      lambda m: m.max_abs_error, joint, ".1e")
        if spec.variant == "initial":
            ax.set_xlim(0.0, INITIAL_PERIOD)
            _annotate(ax, results, f"peak |τ| over 0-{INITIAL_PERIOD:g} s", "N m",
                      lambda m: m.peak_torque_initial, joint, ".1f")
        else:
            ax.set_xlim(0.0, config.duration)
    axes[-1].set_xlabel("Time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: _legend_rank(labels[i]))
    # Above the top panel, right of its "(a) Joint 1" title.
    legend = axes[0].legend([handles[i] for i in order], [labels[i] for i in order],
                            loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=len(labels),
                            fontsize=8, frameon=False, borderaxespad=0.1, handlelength=1.5,
                            columnspacing=1.0)
    for line in legend.get_lines():
        line.set_linewidth(2.0)
    figure.suptitle(spec.title, fontsize=11)
    if footnote:
        figure.text(0.99, 0.004, footnote, ha="right", va="bottom", fontsize=6.5, color="0.35")
    return figure


def _roughness(y: np.ndarray) -> float:
    """Mean sample-to-sample change, larger for a wider chattering band."""
    steps = np.abs(np.diff(y))
    return float(np.nanmean(steps)) if steps.size and np.isfinite(steps).any() else 0.0


def _legend_rank(label: str) -> int:
    names = [CONTROLLER_NAMES[name] for name in CONTROLLERS]
    names += ["Desired", "Metric window", "Sliding tolerance"]
    return names.index(label) if label in names else len(names)


def _annotate(ax, results, what: str, unit: str, metric, joint: int, fmt: str) -> None:
    """A small box in the top right listing one metric per controller, each line in the
    controller's colour."""
    rows = [TextArea(what, textprops={"fontsize": 7.5})]
    for name in CONTROLLERS:
        result = results.get(name)
        values = None if result is None else metric(result.metrics)
        if values is not None:
            rows.append(TextArea(f"{CONTROLLER_NAMES[name]}: {values[joint]:{fmt}} {unit}",
                                 textprops={"fontsize": 7.5, "color": CONTROLLER_COLORS[name]}))
    if len(rows) == 1:
        return
    box = AnchoredOffsetbox(loc="upper right", child=VPacker(children=rows, pad=0, sep=1),
                            pad=0.3, borderpad=0.4, frameon=True)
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


# Terminal progress.
class ProgressBar:
    """A one-line text bar on a terminal stream, e.g.
    `figures [##########..........]  50%  Case 2: running`.

    Safe to update from the simulation worker threads. On a stream that is not a
    terminal it prints one line per stage instead of redrawing.
    """

    def __init__(self, stream: IO[str] | None = None, *, width: int = 30, prefix: str = "figures"):
        self._stream = sys.stderr if stream is None else stream
        self._width = width
        self._prefix = prefix
        self._lock = threading.Lock()
        self._shown: tuple[int, str] | None = None
        self._interactive = bool(getattr(self._stream, "isatty", lambda: False)())

    def update(self, fraction: float, label: str) -> None:
        fraction = min(1.0, max(0.0, fraction))
        percent = int(100 * fraction)
        with self._lock:
            if self._interactive:
                if self._shown == (percent, label):
                    return
                filled = round(self._width * fraction)
                bar = "#" * filled + "." * (self._width - filled)
                self._stream.write(f"\r{self._prefix} [{bar}] {percent:3d}%  {label:<32}")
            else:
                if self._shown is not None and self._shown[1] == label:
                    return
                self._stream.write(f"{self._prefix} {percent:3d}%  {label}\n")
            self._stream.flush()
            self._shown = (percent, label)

    def close(self) -> None:
        with self._lock:
            if self._interactive and self._shown is not None:
                self._stream.write("\n")
                self._stream.flush()
            self._shown = None


# Command line.
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m sims figures`."""
    parser.add_argument("--out", required=True, type=Path,
                        help="directory for the images, report.md and report.html")
    parser.add_argument("--dt", type=float, default=None,
                        help="integration step in s (default: the preset's, 1e-3)")
    parser.add_argument("--duration", type=float, default=None,
                        help="horizon in s (default: the preset's, 20); must exceed the "
                             "metric window start, 5 s")
    parser.add_argument("--preset", default=DEFAULT_PRESET, choices=tuple(PRESETS),
                        help="either preset of a pair; its Case 1 / Case 2 partner is used "
                             "for the other case (paper_case_1 <-> paper_case_2, "
                             "paper_case_1_as_printed <-> paper_case_2_as_printed)")
    parser.add_argument("--formats", default="png,svg",
                        help=f"comma-separated image formats, of {', '.join(FORMATS)}")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="set a parameter of both cases by dotted name, e.g. "
                             "antsmc.g0=20 (list: python -m sims params)")


def main(args: argparse.Namespace) -> int:
    """Run both cases, write the figures and the report. Returns the exit status: 0 when
    every run completed, 1 when one diverged (the files are still written), 2 on bad
    options."""
    try:
        formats = parse_formats(args.formats)
        configs = case_configs(args.preset, dt=args.dt, duration=args.duration,
                               values=parse_settings(getattr(args, "set", None) or []))
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pair = preset_pair(args.preset)

    # At the default settings the six runs take about a second and the drawing ten.
    bar = ProgressBar()
    bar.update(0.0, "running simulations")
    results = run_cases(configs, lambda f: bar.update(0.15 * f, "running simulations"))
    paths = write_figures(results, out, formats=formats, presets=pair,
                          progress=lambda f: bar.update(0.15 + 0.83 * f, "drawing figures"))
    bar.update(0.98, "writing the report")
    shown = next((f for f in ("png", "svg") if f in formats), None)
    images = [] if shown is None else [(f"{spec.stem}.{shown}", spec.title) for spec in FIGURES]
    written = report.write_report(out, results, images, presets=pair,
                                  command=_command_line(args))
    bar.update(1.0, "done")
    bar.close()

    outcomes = claims.evaluate_claims(results)
    reproduced = sum(outcome.reproduced for outcome in outcomes)
    print(f"wrote {len(paths)} images and {', '.join(p.name for p in written)} to {out}")
    print(f"{reproduced} of {len(outcomes)} claims reproduced; see {written[0]}")
    failed = [f"{case}/{name}: {r.status_text()}" for case, runs in results.items()
              for name, r in runs.items() if r.status != OK]
    if failed:
        print("runs that did not complete: " + "; ".join(failed), file=sys.stderr)
        return 1
    return 0


def parse_formats(text: str) -> tuple[str, ...]:
    """"png,svg" -> ("png", "svg"); unknown formats raise ConfigError."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",")
                                  if part.strip()))
    unknown = [f for f in formats if f not in FORMATS]
    if not formats or unknown:
        raise ConfigError("formats", f"must be a comma-separated list of {', '.join(FORMATS)}, "
                                     f"got {text!r}")
    return formats


def parse_settings(items: list[str]) -> dict:
    """["antsmc.g0=20"] -> {"antsmc.g0": 20.0}. The case and the controller are what the
    command varies, so they cannot be set."""
    values = {}
    for item in items:
        name, separator, text = item.partition("=")
        name = name.strip()
        if not separator:
            raise ConfigError("--set", f"expects NAME=VALUE, got {item!r}")
        if name in ("case", "controller"):
            raise ConfigError(name, "is chosen by the figures command (both cases, all "
                                    "controllers); use --preset for the pair of presets")
        values[name] = parameter(name).parse(text)
    return values


def _command_line(args: argparse.Namespace) -> str:
    parts = ["python", "-m", "sims", "figures", "--out", str(args.out), "--preset", args.preset]
    if args.dt is not None:
        parts += ["--dt", f"{args.dt:g}"]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    parts += ["--formats", args.formats]
    for item in getattr(args, "set", None) or []:
        parts += ["--set", item]
    return shlex.join(parts)
