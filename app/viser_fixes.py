"""Workarounds for viser 1.1: a lost wake-up in its message buffer that froze tabs, and
type hints recomputed for every widget and scene node a tab creates.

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

Every handle viser creates evaluates `typing.get_type_hints` of its props class once per
handle (`AssignablePropsBase._prop_hints`, a per-instance cached property): a third of
the time a new tab's session takes to build (0.06 of 0.18 s for its ~120 handles), which
fifty tabs connecting at once wait for in turn. The hints of a class do not change, so
they are kept per class.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import typing

import viser._assignable_props_api as viser_props
import viser.infra._infra as viser_infra
from viser.infra._async_message_buffer import AsyncMessageBuffer


class LoopSafeEvent(asyncio.Event):
    """An `asyncio.Event` that may be set from any thread: off its loop, `set()` is
    scheduled on the loop instead of mutating the event there and then. Sets from other
    threads before the loop runs the scheduled one share it (one wake-up of the loop,
    not one per queued message)."""

    def __init__(self, loop: asyncio.AbstractEventLoop):
        super().__init__()
        self._home_loop = loop
        self._set_scheduled = False

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._home_loop:
            super().set()
            return
        if self._set_scheduled:  # that set runs after this thread's message was queued
            return
        self._set_scheduled = True
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody is left to wake
            self._home_loop.call_soon_threadsafe(self._set_on_loop)

    def _set_on_loop(self) -> None:
        self._set_scheduled = False
        super().set()


@dataclasses.dataclass
class LoopSafeMessageBuffer(AsyncMessageBuffer):
    """viser's message buffer with a `LoopSafeEvent` as its message event."""

    def __post_init__(self) -> None:
        self.message_event = LoopSafeEvent(self.event_loop)


@functools.cache
def _class_hints(props_class: type) -> dict[str, typing.Any]:
    return typing.get_type_hints(props_class)


def _prop_hints(handle) -> dict[str, typing.Any]:
    return _class_hints(type(handle._impl.props))


def install() -> None:
    """Make viser build every message buffer as a `LoopSafeMessageBuffer`, and look up
    a handle's prop hints per class."""
    viser_infra.AsyncMessageBuffer = LoopSafeMessageBuffer
    viser_props.AssignablePropsBase._prop_hints = property(_prop_hints)
