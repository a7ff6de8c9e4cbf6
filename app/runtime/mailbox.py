"""A thread with a one-slot mailbox: the newest item waits there, an older one is replaced.

`SimulationWorker` (a tab's runs) and `JobRunner` (a panel's background job) are both
one: any thread puts into the mailbox, closes it or waits for it to go idle; only the
mailbox's own thread takes from it. `_cond` guards the slot and the flags.
"""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

Item = TypeVar("Item")


class MailboxThread(Generic[Item]):
    """The mailbox and its flags; a subclass's `_loop` takes the items and calls `_done`
    after each. The thread starts with the first item put: a panel whose jobs never run
    costs no thread, and a tab's build starts none for its panels (a thread's start waits
    for the new thread to take the interpreter's lock, under a room of tabs a wait behind
    every busy thread)."""

    def __init__(self, name: str):
        self._cond = threading.Condition()
        self._pending: Item | None = None
        self._busy = False  # an item taken and not yet done
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def _put(self, item: Item) -> bool:
        """Under `_cond` (taken here too): `item` replaces the pending one; False once closed."""
        with self._cond:
            if self._closed:
                return False
            self._pending = item
            if self._thread.ident is None:  # not started yet (`start` returns once it has)
                self._thread.start()
            self._cond.notify_all()
            return True

    def _take(self) -> Item | None:
        """The mailbox's thread: wait for an item and take it; None once closed."""
        with self._cond:
            self._cond.wait_for(lambda: self._closed or self._pending is not None)
            if self._closed:
                return None
            item, self._pending = self._pending, None
            self._busy = True
            return item

    def _done(self) -> None:
        with self._cond:
            self._busy = False
            self._cond.notify_all()

    @property
    def busy(self) -> bool:
        with self._cond:
            return self._busy or self._pending is not None

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until nothing is pending or running; False if `timeout` (s) passed first."""
        with self._cond:
            return self._cond.wait_for(
                lambda: self._closed or (self._pending is None and not self._busy), timeout
            )

    def close(self, timeout: float | None = 5.0) -> None:
        """Stop: the pending item is dropped and the thread ends after its current one."""
        with self._cond:
            self._closed = True
            self._pending = None
            self._cond.notify_all()
            started = self._thread.ident is not None
        if started and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _loop(self) -> None:
        raise NotImplementedError
