"""A tab's background simulations: robustness plants and tuning candidates.

They run in-process on the dashboard's shared pool, taking CPU turns at BACKGROUND
priority (`app.runtime.fair_share`), so every tab's interactive reruns go first, chunk by chunk.
A batch keeps at most `in_flight` tasks on the pool at once: a big Monte Carlo never
floods the pool's threads, which the interactive runs of all tabs need. A task is one run
on the scalar kernel (`run_batch`) or a block of runs on the batch kernel (`run_blocks`,
its turns taken between chunks of steps, `sims.batch.runner.CHUNK_STEPS`).

Threads: a `JobRunner` owns one thread per panel (an `app.runtime.mailbox.MailboxThread`,
started with the panel's first job); the job it runs calls `run_batch` or `run_blocks`,
which submit to the pool and collect on that same thread.
`start`, `cancel` and `close` may be called from any thread; `_cond` guards the mailbox,
the flags and the job's generation.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from typing import Any, TypeVar

import numpy as np
import pandas as pd

import sims
from app.runtime.fair_share import BACKGROUND, Turns, run_in_turns
from app.runtime.mailbox import MailboxThread
from sims import SimulationConfig, SimulationResult, robots
from sims.batch import runner as batch_runner
from sims.batch import warm_up as batch_warm_up
from sims.batch.runner import BatchRun
from sims.metric_table import COLUMNS
from sims.result import CANCELLED
from sims.study.sweep import result_row

log = logging.getLogger(__name__)

Job = Callable[[Callable[[], bool]], None]  # a job gets its `stopped()` check


def rows_table(
    configs: Sequence[SimulationConfig], results: Sequence[SimulationResult | None]
) -> pd.DataFrame:
    """The rows `sims.study.sweep.run_configs` uses for its summaries and scores
    (`sims.study.sweep.result_row`), one per config, in order; a run that did not happen
    (None) is "cancelled", with no metrics."""
    return pd.DataFrame(
        [result_row(c, r) if r is not None else _cancelled_row(c) for c, r in zip(configs, results)]
    )


def _cancelled_row(config: SimulationConfig) -> dict:
    return {
        "controller": config.controller,
        "case": config.case,
        "status": "cancelled",
        "diverged_at": math.nan,
        **dict.fromkeys(COLUMNS, math.nan),
    }


def run_batch(
    pool: Executor,
    turns: Turns,
    configs: Sequence[SimulationConfig],
    *,
    stopped: Callable[[], bool],
    on_result: Callable[[int, SimulationResult], None] | None = None,
    in_flight: int = 2,
) -> list[SimulationResult | None]:
    """Simulate `configs` at BACKGROUND priority, at most `in_flight` at once.

    Args:
        pool, turns: the dashboard's shared executor and CPU turns.
        configs: validated configs (each names its controller).
        stopped: checked between chunks; True cancels the runs in flight and the rest.
        on_result: called on this thread with (index, result) for each completed run.
        in_flight: runs on the pool at once.

    Returns:
        The results in the order of `configs`; None for a run cancelled or never started.
    """
    results: list[SimulationResult | None] = [None] * len(configs)

    def finished(index: int, result: SimulationResult) -> None:
        if result.status != CANCELLED and not stopped():
            results[index] = result
            if on_result is not None:
                on_result(index, result)

    _run_tasks(pool, turns, sims.simulate, configs, stopped, finished, in_flight)
    return results


def run_blocks(
    pool: Executor,
    turns: Turns,
    blocks: Sequence[Sequence[SimulationConfig]],
    *,
    stopped: Callable[[], bool],
    bucket_edges: np.ndarray | None = None,
    on_block: Callable[[int, list[BatchRun]], None] | None = None,
    in_flight: int = 2,
) -> list[list[BatchRun] | None]:
    """Run blocks of configs on the batch kernel at BACKGROUND priority, a block a pool task,
    at most `in_flight` blocks at once.

    Args:
        pool, turns: the dashboard's shared executor and CPU turns.
        blocks: each configs of one `sims.batch.runner.batch_key`, at most its LANES.
        stopped: checked between chunks of steps; True cancels the blocks in flight and
            the rest.
        bucket_edges: passed on to `sims.batch.runner.run_batch` (each run's extremes per
            time bucket).
        on_block: called on this thread with (index, runs) for each completed block.
        in_flight: blocks on the pool at once.

    Returns:
        The runs of each block in the order of `blocks`; None for a block cancelled or never
        started.
    """
    runs: list[list[BatchRun] | None] = [None] * len(blocks)

    def finished(index: int, block: list[BatchRun]) -> None:
        if all(run.status != CANCELLED for run in block) and not stopped():
            runs[index] = block
            if on_block is not None:
                on_block(index, block)

    simulate = functools.partial(_simulate_block, bucket_edges=bucket_edges, stopped=stopped)
    _run_tasks(pool, turns, simulate, blocks, stopped, finished, in_flight)
    return runs


def _simulate_block(
    configs: Sequence[SimulationConfig],
    _progress: None,
    cancel: Callable[[], bool],
    *,
    bucket_edges: np.ndarray | None,
    stopped: Callable[[], bool],
) -> list[BatchRun]:
    """`run_in_turns`'s `simulate` for a block on the batch kernel: the law's kernel is
    loaded first, before the first `cancel` takes a turn (`load_batch_kernel`)."""
    load_batch_kernel(configs[0], stopped)
    return batch_runner.run_batch(configs, bucket_edges=bucket_edges, cancel=cancel)


_kernel_locks: dict[tuple[str, str], threading.Lock] = {}  # one compile of a kernel at a time
_locks_lock = threading.Lock()


def load_batch_kernel(config: SimulationConfig, stopped: Callable[[], bool]) -> None:
    """Load the batch kernel that runs `config` (its law's on the PUMA560, the n-joint one on
    another robot) into this process. One that is not in numba's cache is compiled by a
    child process first (`sims.batch.warm_up`, with the user
    laws loaded here: the compiler would stall the tabs), unless `stopped()` turns True
    meanwhile."""
    if batch_runner.kernel_loaded(config):
        return
    # The PUMA560's batch kernel is one per law; every other robot's, one n-joint kernel
    # for every law and robot (`sims.batch.arm_kernel`).
    with _locks_lock:
        lock = _kernel_locks.setdefault(batch_runner.kernel_key(config), threading.Lock())
    with lock:  # two blocks of one kernel: the second waits for the first's compile
        if not batch_runner.kernel_loaded(config) and not batch_runner.kernel_cached(config):
            on_puma560 = config.robot == robots.DEFAULT  # else any robot: the n-joint kernel
            robot = robots.DEFAULT if on_puma560 else batch_warm_up.ARM_ROBOT
            batch_warm_up.compile_in_child([config.controller], stop=stopped, robot=robot)
        if not stopped():
            batch_runner.load_kernel(config)


Item = TypeVar("Item")


def _run_tasks(
    pool: Executor,
    turns: Turns,
    simulate: Callable,
    items: Iterable[Item],
    stopped: Callable[[], bool],
    finished: Callable[[int, Any], None],
    in_flight: int,
) -> None:
    """`simulate(item, None, cancel)` of each item on the pool in BACKGROUND turns, at
    most `in_flight` at once; `finished(index, outcome)` on this thread as each ends."""
    running: dict[Future, int] = {}
    queue = iter(enumerate(items))
    while True:
        while len(running) < max(1, in_flight) and not stopped():
            item = next(queue, None)
            if item is None:
                break
            index, task = item
            running[pool.submit(run_in_turns, turns, BACKGROUND, simulate, task, None, stopped)] = (
                index
            )
        if not running:
            return
        done, _ = wait(running, return_when=FIRST_COMPLETED)
        for future in done:
            index = running.pop(future)
            finished(index, future.result())


class JobRunner(MailboxThread[Job]):
    """One background job at a time on its own thread; a new job cancels the running one.

    Args:
        name: the thread's name.
        on_error: called (on the runner's thread) with the exception of a failed job.
        before_job: called with the job's `stopped` check before each job starts, and
            may wait (`app.runtime.fair_share.Turns.wait_quiet`: for the tabs'
            interactive work); a job stopped meanwhile does not start.
    """

    def __init__(
        self,
        name: str,
        on_error: Callable[[BaseException], None] | None = None,
        before_job: Callable[[Callable[[], bool]], None] | None = None,
    ):
        super().__init__(name)
        self._generation = 0  # bumped by every start and cancel: a job sees it change
        self._on_error = on_error
        self._before_job = before_job

    def start(self, job: Job) -> None:
        """Run `job(stopped)` next; the job running now is told to stop."""
        with self._cond:
            if self._put(job):
                self._generation += 1

    def cancel(self) -> None:
        """Stop the running job and drop a pending one."""
        with self._cond:
            self._generation += 1
            self._pending = None
            self._cond.notify_all()

    def _loop(self) -> None:
        while True:
            with self._cond:  # the job and its generation, taken together
                job, generation = self._take(), self._generation
            if job is None:
                return

            def stopped(generation: int = generation) -> bool:
                # Read without the lock: a stale read only delays the stop by a chunk.
                return self._closed or self._generation != generation

            try:
                if self._before_job is not None:
                    self._before_job(stopped)
                if not stopped():
                    job(stopped)
            except Exception as error:  # the runner outlives a failed job
                log.exception("background job failed")
                if self._on_error is not None and not stopped():
                    self._on_error(error)
            finally:
                del job  # it holds its results: not kept while waiting for the next one
                self._done()
