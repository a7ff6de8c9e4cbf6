"""How the dashboard's simulations share the cores: turns of one kernel chunk each.

A run calls `Turns.checkpoint` between chunks of steps (`sims.simulate` consults its
`cancel` callback before every chunk). At most `slots` runs hold a turn at once; when a
run's chunk is done and others wait, it hands its slot on and queues again. Who goes next:
1. interactive runs (a tab's rerun after a change) before background work (robustness
   bands, tuning, the other case for the claims);
2. among interactive runs, those that have used less than `quantum_chunks` chunks before
   heavy ones past it, so a long horizon cannot hold the cores while a small change waits;
3. then first come, first served by the time the run started: under load the tabs are
   answered in the order they asked, not all slowed down together.
Chunks are 4096 RK4 steps (a few ms), so a freed core is taken within one chunk.

Turns order the kernel's chunks; the Python around them (a result's charts, claims and
history) shares one interpreter lock with every tab. So a tab's interactive work, from
its run's start to its result shown (`interactive_work`), also holds back the panels'
background jobs: each starts once no tab has interactive work left (`wait_quiet`). A
change then waits for the other tabs' changes only, never for the background work of
the room, however many tabs sit watching.

Threads: any pool thread may call `checkpoint` and `leave`; `_lock` guards the state. A
waiting run sleeps on its own ticket's condition (on that lock), and a freed slot wakes
only the run it is granted to: with one condition for all, every grant woke every waiting
run (150 of them under 50 tabs), and those wake-ups were the server's largest Python cost
(docs/performance.md, "Where a tab's cost goes").
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

INTERACTIVE, BACKGROUND = 0, 1
# A waiting run (or background job) checks this often whether it was cancelled. A
# cancelled run that waits holds only its thread: granted a turn, it checks first and passes
# the turn on. Every check takes the turns' lock and the interpreter's: at 0.05 s, the 30-50
# runs and jobs waiting under 50 tabs woke 600-1,000 times a second, and the tabs' builds
# waited for the lock they took (docs/performance.md, "Six more cuts").
POLL_S = 0.5


@dataclass(eq=False)
class Ticket:
    """One run's place in the queue."""

    priority: int
    order: int  # when the run started
    wake: threading.Condition = field(repr=False)  # on the turns' lock: its grant only
    chunks: int = 0  # chunks run so far
    holding: bool = False
    granted: bool = field(default=False, repr=False)


class Turns:
    """Turns of the CPU for simulation chunks.

    Args:
        slots: chunks that may run at once (the number of cores).
        quantum_chunks: chunks after which an interactive run counts as heavy.
    """

    def __init__(self, slots: int, *, quantum_chunks: int = 25):
        self.slots = max(1, slots)
        self.quantum_chunks = quantum_chunks
        self._lock = threading.Lock()
        self._quiet = threading.Condition(self._lock)  # no interactive work left
        self._interactive = 0  # tabs' interactive work in progress
        self._free = self.slots
        self._waiting: list[Ticket] = []
        self._order = itertools.count()

    def ticket(self, priority: int = INTERACTIVE) -> Ticket:
        with self._lock:
            return Ticket(priority, next(self._order), threading.Condition(self._lock))

    def checkpoint(self, ticket: Ticket, stop: Callable[[], bool]) -> bool:
        """Between chunks: keep the slot if nobody waits, else queue for the next turn.

        Returns:
            True if `stop()` said the run should stop (then it holds no slot).
        """
        with self._lock:
            if ticket.holding:
                ticket.chunks += 1
                if not self._waiting:
                    return stop()
                self._release(ticket)
            self._waiting.append(ticket)
            self._grant()
            while not ticket.granted:
                if stop():
                    self._waiting.remove(ticket)
                    return True
                ticket.wake.wait(POLL_S)
            ticket.granted, ticket.holding = False, True
        if stop():
            self.leave(ticket)
            return True
        return False

    def leave(self, ticket: Ticket) -> None:
        """The run is over: give back its slot, if it holds one."""
        with self._lock:
            if ticket in self._waiting:
                self._waiting.remove(ticket)
            if ticket.holding:
                self._release(ticket)
                self._grant()

    @contextlib.contextmanager
    def interactive_work(self) -> Iterator[None]:
        """A tab's interactive work, its run and the showing of its result: background
        jobs wait for the end of all of it (`wait_quiet`)."""
        with self._lock:
            self._interactive += 1
        try:
            yield
        finally:
            with self._lock:
                self._interactive -= 1
                if not self._interactive:
                    self._quiet.notify_all()

    def wait_quiet(self, stop: Callable[[], bool]) -> None:
        """Block until no tab has interactive work in progress, or `stop()` says so."""
        with self._lock:
            while self._interactive and not stop():
                self._quiet.wait(POLL_S)

    @property
    def interactive(self) -> int:
        """Tabs' interactive work in progress (`interactive_work`)."""
        with self._lock:
            return self._interactive

    @property
    def waiting(self) -> int:
        with self._lock:
            return len(self._waiting)

    @property
    def busy(self) -> int:
        """Slots held right now."""
        with self._lock:
            return self.slots - self._free

    def _rank(self, ticket: Ticket) -> tuple[int, bool, int]:
        return ticket.priority, ticket.chunks >= self.quantum_chunks, ticket.order

    def _release(self, ticket: Ticket) -> None:
        ticket.holding = False
        self._free += 1

    def _grant(self) -> None:
        while self._free and self._waiting:
            chosen = min(self._waiting, key=self._rank)
            self._waiting.remove(chosen)
            chosen.granted = True
            self._free -= 1
            chosen.wake.notify()


def run_in_turns(
    turns: Turns,
    priority: int,
    simulate: Callable,
    config,
    progress,
    should_stop: Callable[[], bool],
):
    """`simulate(config, progress, cancel)` taking turns with the other runs."""
    ticket = turns.ticket(priority)
    try:
        return simulate(config, progress, lambda: turns.checkpoint(ticket, should_stop))
    finally:
        turns.leave(ticket)
