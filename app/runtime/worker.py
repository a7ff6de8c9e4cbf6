"""One session's simulation worker: requests are coalesced and the latest settings win.

Who touches what:
- Any thread (GUI callbacks, tests) may call `submit`, `close`, `wait_idle` and read the
  counters. `submit` only stores the config in a one-slot mailbox; it never blocks on a run.
- The worker's own thread takes the newest config from the mailbox, runs the controllers
  on the shared pool and waits for them. It is the only thread that calls `on_progress`,
  `on_result` and `on_error`, so everything a run reports reaches the session on one
  thread, in order.
- Pool threads only run `sims.simulate`, taking turns of one chunk of steps with every
  other run (`app.runtime.fair_share`). They write their own progress fraction and ask
  `_Run.should_stop` between chunks.

Coalescing happens in one place, `_take_request`: the worker starts a run once requests
have paused for `settle_s` (or `max_settle_s` after the first), with the newest config.
A request arriving during a run cancels it, unless the run is about to finish (its
estimated remaining time is below `finish_grace_s`): then it completes and is shown,
and the newest request runs next. So a slider drag shows intermediate results at the
rate runs complete, a burst of 100 requests costs a handful of runs, and a slow run
never delays the latest settings by more than one chunk of steps.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, wait
from dataclasses import dataclass

import sims
from app.runtime.fair_share import INTERACTIVE, Turns, run_in_turns
from app.runtime.mailbox import MailboxThread
from app.runtime.result_cache import ResultCache
from sims import CONTROLLERS, SimulationConfig, SimulationResult

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunOutcome:
    """A completed run of the requested controllers (the keys of `results`) under one config."""

    config: SimulationConfig
    results: dict[str, SimulationResult]
    wall_time_s: float
    index: int  # 1 for the first run the worker started, 2 for the next, ...
    from_cache: tuple[str, ...] = ()  # the controllers whose results the cache gave


_Request = tuple[SimulationConfig, tuple[str, ...]]  # a config and the controllers to run


class _Run:
    """One request in flight. `fractions` is written by pool threads (one slot each)."""

    def __init__(self, worker: SimulationWorker, request: _Request, index: int):
        self.worker = worker
        self.config, self.controllers = request
        self.index = index
        self.started = time.perf_counter()
        self.fractions = dict.fromkeys(self.controllers, 0.0)
        self.stopped = False  # sticky: once one controller stops, all of them do

    def fraction(self) -> float:
        return sum(self.fractions.values()) / len(self.fractions)

    def progress_of(self, name: str) -> Callable[[float], None]:
        def report(fraction: float) -> None:
            self.fractions[name] = fraction

        return report

    def should_stop(self) -> bool:
        # Reads the worker's mailbox and flag without its lock: a stale read only
        # delays the stop by one chunk of steps.
        if not self.stopped:
            self.stopped = self.worker._closed or (
                self.worker._pending is not None
                and self._remaining_s() > self.worker.finish_grace_s
            )
        return self.stopped

    def _remaining_s(self) -> float:
        done = self.fraction()
        if done <= 0.0:  # nothing measured yet: assume it takes as long as the last run
            return self.worker.last_run_s
        return (time.perf_counter() - self.started) * (1.0 - done) / done


class SimulationWorker(MailboxThread[_Request]):
    """Runs `sims.simulate` for each controller on a shared pool, latest request first.

    Args:
        pool: executor shared by all sessions; it needs a thread for every run in flight
            (they wait for their turns there, see `app.runtime.fair_share`).
        turns: the turns of the CPU shared by all sessions (default: one per core).
        priority: this worker's place in those turns (`INTERACTIVE` or `BACKGROUND`).
        cache: finished results to reuse for a config already run (e.g. a new tab's
            first run), shared by all sessions.
        on_result: called with a `RunOutcome` after each completed (not cancelled) run.
        on_progress: called with the mean completed fraction (0..1) while a run is going.
        on_error: called with the exception if a run raised.
        controllers: which controllers to run for a request that names none.
        finish_grace_s: a run expected to end within this time is not cancelled.
        settle_s: a run starts once no new request came for this long...
        max_settle_s: ...or this long after the request it would serve.
        progress_interval_s: how often `on_progress` is called during a run.
    """

    def __init__(
        self,
        pool: Executor,
        *,
        turns: Turns | None = None,
        priority: int = INTERACTIVE,
        cache: ResultCache | None = None,
        on_result: Callable[[RunOutcome], None],
        on_progress: Callable[[float], None] | None = None,
        on_error: Callable[[BaseException], None] | None = None,
        controllers: tuple[str, ...] = CONTROLLERS,
        finish_grace_s: float = 0.5,
        settle_s: float = 0.02,
        max_settle_s: float = 0.1,
        progress_interval_s: float = 0.1,
        name: str = "simulation-worker",
    ):
        self.controllers = controllers
        self.finish_grace_s = finish_grace_s
        self.last_run_s = float("inf")  # wall time of the last completed run
        self._settle_s, self._max_settle_s = settle_s, max_settle_s
        self._pool = pool
        self._turns = turns or Turns(os.cpu_count() or 1)
        self._priority = priority
        self._cache = cache
        self._on_result = on_result
        self._on_progress = on_progress
        self._on_error = on_error
        self._progress_interval_s = progress_interval_s
        super().__init__(name)  # `_cond` guards the mailbox, the busy flag and the counters
        self.requests = 0
        self.runs_started = 0
        self.runs_finished = 0
        self.runs_cancelled = 0

    def submit(self, config: SimulationConfig, controllers: tuple[str, ...] | None = None) -> None:
        """Ask for a run of `config` by `controllers` (None: the worker's own), replacing
        any request not yet started."""
        with self._cond:
            if self._put((config, controllers or self.controllers)):
                self.requests += 1

    # `wait_idle` (a result is delivered before the worker is idle) and `close` (the run
    # in progress is cancelled and nothing more is reported): `MailboxThread`'s.

    def _take_request(self) -> _Run | None:
        """Wait for a request and for the requests to pause; None once closed."""
        with self._cond:
            self._cond.wait_for(lambda: self._closed or self._pending is not None)
            deadline = time.monotonic() + self._max_settle_s
            while not self._closed:
                seen = self.requests
                wait_s = min(self._settle_s, deadline - time.monotonic())
                if wait_s <= 0 or not self._cond.wait_for(
                    lambda seen=seen: self._closed or self.requests != seen, wait_s
                ):
                    break
            request = self._take()
            if request is None:
                return None
            self.runs_started += 1
            return _Run(self, request, self.runs_started)

    def _loop(self) -> None:
        while (run := self._take_request()) is not None:
            try:
                with self._work():
                    self._execute(run)
            except Exception as error:  # the worker outlives any failed run
                log.exception("simulation run %d failed", run.index)
                self._report(self._on_error, error)
            finally:
                self._done()

    def _work(self) -> contextlib.AbstractContextManager:
        """An interactive worker's run and result count as interactive work: the panels'
        background jobs start after it (`app.runtime.fair_share.Turns.wait_quiet`)."""
        if self._priority == INTERACTIVE:
            return self._turns.interactive_work()
        return contextlib.nullcontext()

    def _execute(self, run: _Run) -> None:
        configs = {name: run.config.with_values({"controller": name}) for name in run.controllers}
        cached = {name: self._cache.get(c) for name, c in configs.items()} if self._cache else {}
        for name, result in cached.items():
            if result is not None:
                run.fractions[name] = 1.0
        futures: dict[str, Future[SimulationResult]] = {
            name: self._pool.submit(
                run_in_turns,
                self._turns,
                self._priority,
                sims.simulate,
                config,
                run.progress_of(name),
                run.should_stop,
            )
            for name, config in configs.items()
            if cached.get(name) is None
        }
        self._report(self._on_progress, 0.0)
        while futures and wait(futures.values(), timeout=self._progress_interval_s).not_done:
            if not self._closed:
                self._report(self._on_progress, run.fraction())
        computed = {name: future.result() for name, future in futures.items()}
        if run.stopped or any(r.status == "cancelled" for r in computed.values()):
            with self._cond:
                self.runs_cancelled += 1
            return
        if self._cache is not None:
            for result in computed.values():
                self._cache.put(result)
        results = {name: cached.get(name) or computed[name] for name in run.controllers}
        outcome = RunOutcome(
            run.config,
            results,
            time.perf_counter() - run.started,
            run.index,
            tuple(name for name in run.controllers if name not in computed),
        )
        self.last_run_s = outcome.wall_time_s
        if not self._closed:
            self._report(self._on_result, outcome)
        with self._cond:
            self.runs_finished += 1

    def _report(self, callback: Callable | None, value: object) -> None:
        if callback is None:
            return
        try:
            callback(value)
        except Exception:  # a broken display must not stop the simulations
            log.exception("worker callback %r failed", callback)
