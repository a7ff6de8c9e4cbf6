"""The lost wake-up that froze dashboard tabs, reproduced on viser's own message buffer.

    python -m bench.viser_wakeup_race                 # viser as shipped: stalls, usually in seconds
    python -m bench.viser_wakeup_race --fixed         # with app.runtime.viser_compat: no stall
    python -m bench.viser_wakeup_race --seconds 120 --buffers 100 --switch-interval 1e-5

A server with N tabs has N per-connection buffers on one event loop, pushed to from
other threads (playback clocks, workers, callbacks). Here 4 threads push to N buffers at
random times and the loop drains each with viser's window generator. A buffer that keeps
getting messages but sends none for 2 s is stuck: its event flag is set while its
generator still waits (`app.runtime.viser_compat` explains why). A small GIL switch interval makes
the thread switch at the racy instant more often; it changes the odds, not the bug.
Exit code 1 on a stall, 0 when none happened within the time.
"""

from __future__ import annotations

import argparse
import asyncio
import random
import sys
import threading
import time

from viser import _messages
from viser.infra._async_message_buffer import AsyncMessageBuffer

from app.runtime.viser_compat import LoopSafeMessageBuffer
from sims.cli.command import bounded, calling, manual_parser, run_command

STALL_S = 2.0


async def _drain(buffer: AsyncMessageBuffer, last_window: list[float], i: int) -> None:
    async for _ in buffer.window_generator(0):
        last_window[i] = time.monotonic()


async def _race(buffer_type: type[AsyncMessageBuffer], seconds: float, n: int) -> str | None:
    loop = asyncio.get_running_loop()
    buffers = [buffer_type(loop, persistent_messages=False) for _ in range(n)]
    last_window = [time.monotonic()] * n
    last_push = [0.0] * n
    tasks = [asyncio.create_task(_drain(b, last_window, i)) for i, b in enumerate(buffers)]
    stop = threading.Event()

    def push(seed: int) -> None:
        rng = random.Random(seed)
        while not stop.is_set():
            i = rng.randrange(n)
            buffers[i].push(_messages.GuiUpdateMessage("slider", {"value": rng.random()}))
            last_push[i] = time.monotonic()
            time.sleep(rng.random() * 0.0004)

    threads = [threading.Thread(target=push, args=(s,), daemon=True) for s in range(4)]
    for thread in threads:
        thread.start()
    started = time.monotonic()
    verdict = None
    try:
        while time.monotonic() - started < seconds and verdict is None:
            await asyncio.sleep(0.5)
            stuck = [i for i in range(n) if last_push[i] - last_window[i] > STALL_S]
            if stuck:
                event = buffers[stuck[0]].message_event
                verdict = (
                    f"stalled after {time.monotonic() - started:.1f} s: {len(stuck)} of "
                    f"{n} buffers get messages but send none (event set: "
                    f"{event.is_set()}, waiters: {len(event._waiters)})"
                )
    finally:
        stop.set()
        for thread in threads:
            thread.join()
        for buffer in buffers:
            buffer.set_done()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    return verdict


def main(
    seconds: float = 60.0, buffers: int = 100, switch_interval: float = 1e-5, fixed: bool = False
) -> int:
    """Race pushing threads against viser's window generators.

    Args:
        seconds: how long to race when nothing stalls.
        buffers: connections served by the one event loop.
        switch_interval: the interpreter's GIL switch interval (s) during the race.
        fixed: use `app.runtime.viser_compat.LoopSafeMessageBuffer` instead of viser's buffer.
    """
    buffer_type = LoopSafeMessageBuffer if fixed else AsyncMessageBuffer
    previous = sys.getswitchinterval()
    sys.setswitchinterval(switch_interval)
    try:
        verdict = asyncio.run(_race(buffer_type, seconds, buffers))
    finally:
        sys.setswitchinterval(previous)
    print(f"{buffer_type.__name__}: {verdict or f'no stall in {seconds:g} s'}")
    return 1 if verdict else 0


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.viser_wakeup_race", __doc__)
    add = parser.add_argument
    add(
        "--seconds",
        type=bounded(float, 0, strict=True),
        default=60.0,
        help="how long to race when nothing stalls",
    )
    add(
        "--buffers",
        type=bounded(int, 1),
        default=100,
        metavar="N",
        help="connections served by the one event loop",
    )
    add(
        "--switch-interval",
        type=bounded(float, 0, strict=True),
        default=1e-5,
        metavar="SECONDS",
        help="the interpreter's GIL switch interval during the race",
    )
    add(
        "--fixed",
        action="store_true",
        help="use app.runtime.viser_compat.LoopSafeMessageBuffer instead of viser's buffer",
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
