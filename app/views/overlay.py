"""A kept run drawn with the current one (`app.panels.history` makes them, `app.views.plots` draws
them, `app.sharing.export` writes them in full). A module of its own, below the charts, so the
history and the charts do not import each other."""

from __future__ import annotations

from dataclasses import dataclass, replace

from app.views import kept_runs
from sims import SimulationConfig, SimulationResult

Runs = dict[str, SimulationResult]  # as `app.panels.history` holds them: full or kept


@dataclass(frozen=True)
class Overlay:
    """A kept run drawn with the current one: its legend label, download prefix, runs."""

    label: str
    key: str
    config: SimulationConfig
    results: Runs

    def in_full(self) -> Overlay:
        """The overlay with its full runs: the kept ones run again (0.06 s for a
        paper-length run here; the kernel is deterministic, so they are the same runs)."""
        return replace(self, results=kept_runs.in_full(self.results))
