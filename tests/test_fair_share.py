"""The turns of the CPU (`app.runtime.fair_share.Turns`): a freed slot wakes the one run
it is granted to, the waiting runs are served first come, first served, and the panels'
background jobs start only once no tab has interactive work (a run, a result being
shown) in progress.

Under 50 tabs about 150 runs wait for two slots; with one condition for all, each chunk's
hand-over woke every one of them to find it was not its turn (the server's largest Python
cost in a profile, docs/performance.md).
"""

from __future__ import annotations

import threading
import time
import types
from concurrent.futures import ThreadPoolExecutor

import sims
from app.runtime import fair_share
from app.runtime.background import JobRunner
from app.runtime.fair_share import INTERACTIVE, Turns
from app.runtime.worker import SimulationWorker

WAITERS = 8


def never() -> bool:
    return False


def test_a_freed_slot_wakes_only_the_run_it_is_granted_to(monkeypatch):
    wakeups: list[bool] = []

    class CountingCondition(threading.Condition):
        def wait(self, timeout=None):
            woken = super().wait(timeout)
            wakeups.append(woken)
            return woken

    # No polling in this test: a waiting run wakes only when notified.
    monkeypatch.setattr(fair_share, "POLL_S", 600.0)
    monkeypatch.setattr(
        fair_share,
        "threading",
        types.SimpleNamespace(Lock=threading.Lock, Condition=CountingCondition),
    )
    turns = Turns(1)
    holder = turns.ticket(INTERACTIVE)
    assert not turns.checkpoint(holder, never)  # it has the one slot
    tickets = [turns.ticket(INTERACTIVE) for _ in range(WAITERS)]
    served: list[int] = []

    def run(index: int) -> None:
        assert not turns.checkpoint(tickets[index], never)
        served.append(index)
        turns.leave(tickets[index])

    threads = [threading.Thread(target=run, args=(i,), daemon=True) for i in range(WAITERS)]
    for thread in threads:
        thread.start()
    deadline = time.monotonic() + 30.0
    while turns.waiting < WAITERS and time.monotonic() < deadline:
        time.sleep(0.01)
    assert turns.waiting == WAITERS
    turns.leave(holder)
    for thread in threads:
        thread.join(30.0)
    assert served == list(range(WAITERS))  # first come, first served
    assert len(wakeups) == WAITERS  # one wake-up a grant (before: 8 + 7 + ... + 1 = 36)
    assert all(wakeups)  # each one by its grant, none by a timeout


def test_background_jobs_start_after_the_tabs_interactive_work():
    turns = Turns(2)
    started: list[str] = []
    runner = JobRunner("test-background", before_job=turns.wait_quiet)
    try:
        with turns.interactive_work():
            runner.start(lambda stopped: started.append("background"))
            # Held back (not a timing figure: it never starts while the work lasts).
            assert not runner.wait_idle(0.3)
            assert started == []
            started.append("interactive done")
        assert runner.wait_idle(30.0)
        assert started == ["interactive done", "background"]
    finally:
        runner.close()


def test_a_run_and_its_result_shown_are_interactive_work():
    turns = Turns(2)
    seen: list[int] = []
    pool = ThreadPoolExecutor(3)
    config = sims.preset("paper_case_1").with_values({"duration": 6.0})
    worker = SimulationWorker(pool, turns=turns, on_result=lambda _: seen.append(turns.interactive))
    try:
        worker.submit(config, ("smc",))
        assert worker.wait_idle(120.0)
        assert seen == [1]  # while its result was being shown
        assert turns.interactive == 0
    finally:
        worker.close()
        pool.shutdown()
