"""A workaround for a viser 1.1 bug that froze tabs: a lost wake-up in its message buffer.

`viser.infra._async_message_buffer.AsyncMessageBuffer.push` runs on whichever thread
queues a message (our worker, playback and callback threads) and calls
`self.message_event.set()` on an `asyncio.Event` owned by the server's event loop.
asyncio objects are not thread-safe: when that `set()` lands between the loop's check of
the flag and the registration of its waiter in `Event.wait()`, the flag is left set with a
waiter nobody wakes. Every later `set()` is then a no-op (the flag is already set), so the
tab's window generator sleeps forever: the server keeps receiving and running but sends
the tab nothing but websocket pings. `bench/viser_wakeup_race.py` reproduces it in
seconds (100 buffers, 4 pushing threads, a 10 us GIL switch interval) and shows the fix.

The fix gives every buffer an event whose `set()` from another thread is handed to the
loop with `call_soon_threadsafe`, so the flag and its waiters are only ever touched on
the loop. It is installed by replacing the `AsyncMessageBuffer` name that
`viser.infra._infra` instantiates for the broadcast buffer and for each connection; it
must run before the `ViserServer` is created (`app.server` calls `install()` on import).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses

import viser.infra._infra as viser_infra
from viser.infra._async_message_buffer import AsyncMessageBuffer


class LoopSafeEvent(asyncio.Event):
    """An `asyncio.Event` that may be set from any thread: off its loop, `set()` is
    scheduled on the loop instead of mutating the event there and then."""

    def __init__(self, loop: asyncio.AbstractEventLoop):
        super().__init__()
        self._home_loop = loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._home_loop:
            super().set()
            return
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody is left to wake
            self._home_loop.call_soon_threadsafe(super().set)


@dataclasses.dataclass
class LoopSafeMessageBuffer(AsyncMessageBuffer):
    """viser's message buffer with a `LoopSafeEvent` as its message event."""

    def __post_init__(self) -> None:
        self.message_event = LoopSafeEvent(self.event_loop)


def install() -> None:
    """Make viser build every message buffer as a `LoopSafeMessageBuffer`."""
    viser_infra.AsyncMessageBuffer = LoopSafeMessageBuffer
