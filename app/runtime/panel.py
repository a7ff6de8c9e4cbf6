"""What a tab of the plot panel is to the session: the `Panel` interface, the
`PanelContext` a panel may use, the `BackgroundPanel` skeleton of the panels whose work
runs on a thread of their own, and `QuietWrites`, the one way to write one's own widgets
without their callbacks acting on it.

The session builds every panel with one `PanelContext`, hands each nominal result to
every panel (`on_result`, on its worker thread, after the result is shown), waits for
them (`wait_idle`) and closes them (`close`), in the order of `Session.panels`.
"""

from __future__ import annotations

import contextlib
import html
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any, Protocol

from app.runtime.background import JobRunner
from app.runtime.fair_share import Turns
from app.runtime.result_cache import ResultCache
from app.runtime.worker import RunOutcome
from sims import SimulationConfig


class Panel(Protocol):
    def on_result(self, outcome: RunOutcome) -> None:
        """A nominal result is shown (the session's worker thread)."""

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until the panel's own work is done; False if `timeout` (s) passed."""

    def close(self) -> None:
        """The tab is gone: stop the panel's work."""


@dataclass(frozen=True)
class PanelContext:
    """What a panel may use of its tab.

    Attributes:
        gui: the tab's GUI API.
        tabs: the plot panel (its tabs: `tabs.add_tab`).
        pool, turns: the dashboard's executor for background work and its CPU turns.
        cache: the dashboard's shared result cache (None: none).
        current_config: the settings the tab runs now (a newer one stops a panel's job).
        apply_config: validates, shows and reruns a config (False, and said, if refused).
        set_view: changes the Plots tab's view (`app.views.plots.View` fields as keywords;
            none: redraws the charts); takes the session's display lock.
        charts: the Plots tab's charts.
        log_box: the Plots tab's "log |e|" checkbox (its callback sets the view).
    """

    gui: Any
    tabs: Any
    pool: Executor
    turns: Turns
    cache: ResultCache | None
    current_config: Callable[[], SimulationConfig]
    apply_config: Callable[[SimulationConfig], bool]
    set_view: Callable[..., None]
    charts: Any
    log_box: Any


class BackgroundPanel:
    """A panel whose work is one job at a time on a `JobRunner` thread of its own.

    Args:
        context: what the panel may use of its tab.
        job_name: the runner thread's name.
        on_error: called on the runner's thread with the exception of a failed job.
    """

    def __init__(
        self,
        context: PanelContext,
        job_name: str,
        *,
        on_error: Callable[[BaseException], None] | None = None,
    ):
        self._context = context
        self._pool, self._turns = context.pool, context.turns
        self._current_config = context.current_config
        # A job starts once no tab has interactive work left (its run, its result shown).
        self._runner = JobRunner(job_name, on_error=on_error, before_job=self._turns.wait_quiet)

    @property
    def busy(self) -> bool:
        return self._runner.busy

    def on_result(self, outcome: RunOutcome) -> None:
        """A nominal result is shown: nothing to do unless the panel says otherwise."""

    def wait_idle(self, timeout: float | None = None) -> bool:
        return self._runner.wait_idle(timeout)

    def close(self) -> None:
        self._runner.close()

    def _stale_check(
        self, config: SimulationConfig, stopped: Callable[[], bool]
    ) -> Callable[[], bool]:
        """True once the job is stopped or the tab runs other settings than `config`."""
        return lambda: stopped() or self._current_config() != config


def line_html(element_id: str, text: str, css_class: str | None = None) -> str:
    """A panel's one-line status (or similar), found by its id."""
    attribute = "" if css_class is None else f' class="{css_class}"'
    return f'<div id="{element_id}"{attribute} style="font-size:0.8em">{html.escape(text)}</div>'


class QuietWrites:
    """Marks the widget writes a thread makes itself: viser runs a widget's callbacks on
    the thread that writes it, and those callbacks skip what `active` says is ours."""

    def __init__(self):
        self._local = threading.local()

    @property
    def active(self) -> bool:
        return getattr(self._local, "active", False)

    @contextlib.contextmanager
    def writing(self) -> Iterator[None]:
        previous, self._local.active = self.active, True
        try:
            yield
        finally:
            self._local.active = previous

    def unless_writing(self, action: Callable[[], None]) -> Callable[[object], None]:
        """A widget callback that runs `action` unless the write is ours."""

        def callback(_event: object) -> None:
            if not self.active:
                action()

        return callback
