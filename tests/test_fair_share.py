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


def test_a_waiting_run_and_a_waiting_job_look_at_their_stop_a_few_times_a_second():
    # Each look takes the turns' lock and the interpreter's. At 20 looks a second, the
    # 30-50 runs and jobs waiting under 50 tabs woke 600-1,000 times a second, and the
    # tabs' builds waited for the locks they took (docs/performance.md). A busy machine
    # looks less often, never more.
    turns = Turns(1)
    holder = turns.ticket(INTERACTIVE)
    assert not turns.checkpoint(holder, never)  # it has the one slot
    looks = {"run": 0, "job": 0}
    done = threading.Event()

    def counted(kind: str):
        def stop() -> bool:
            looks[kind] += 1
            return done.is_set()

        return stop

    waiter = turns.ticket(INTERACTIVE)
    run = threading.Thread(target=turns.checkpoint, args=(waiter, counted("run")), daemon=True)
    job = threading.Thread(target=turns.wait_quiet, args=(counted("job"),), daemon=True)
    with turns.interactive_work():  # the job waits for it to end
        run.start()
        job.start()
        time.sleep(2.0)
        seen = dict(looks)
        done.set()
        run.join(5.0)
        job.join(5.0)
    assert not run.is_alive() and not job.is_alive()  # each saw its stop
    assert seen["run"] <= 10, seen  # at most 4 a second, and the first
    assert seen["job"] <= 10, seen
