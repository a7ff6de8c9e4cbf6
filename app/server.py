"""The viser server: one `Session` per browser tab, bound to loopback by default, with
the share tunnel disabled. What the tabs share:
- the simulation pools: a thread for every run in flight (each session has at most one
  interactive run, one task per controller, and the background work of its panels on a
  pool of its own), which wait there for their turns of the CPU
  (`app.runtime.fair_share.Turns`: a core per turn, interactive before background work, small
  runs before heavy ones, first come first served);
- a cache of finished results (`app.runtime.result_cache`): every new tab's first run is the
  same, so it is computed once;
- one clock thread that plays every tab's arm within a frame budget (`app.views.clock`).
viser calls `_connect` and `_disconnect` from its own threads (`_connect` hands the tab
to a thread of `opening_pool`, which builds its session); `sessions` is guarded by
`_lock`. A closed tab's session is dropped; a second after the last tab closed, the
garbage collector frees its cycles (widget callbacks point back at the session) and the
heap is handed back to the system (`malloc_trim`), so the server's memory returns near
idle once tabs close.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import logging
import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import viser

import sims.robots
from app.lecture import LectureHall
from app.panels import history
from app.runtime import viser_compat
from app.runtime.fair_share import Turns
from app.runtime.result_cache import ResultCache
from app.session import Session
from app.sharing.page_link import read_page_url
from app.views.clock import Clock
from sims.warm_up import FIRST_START_TEXT, KernelWarmUp, WarmUp

RECLAIM_DELAY_S = 1.0
# A reclaim's full collection holds the interpreter, over every live tab's objects, for up
# to a second under a room: it waits for a moment when no tab is being built, closed or
# answered, but for no longer than this after the tab that made it due.
RECLAIM_MAX_WAIT_S = 30.0
# How long `close` waits for the tabs being built or closed on other threads before it
# stops the pools (building or closing one takes well under a second).
CLOSE_WAIT_S = 10.0
BACKGROUND_THREADS_PER_TAB = 4  # runs in flight per tab: 2 per panel (app.runtime.background)
# What the tabs' run histories may hold together (each one's share: this / max_sessions).
HISTORY_BUDGET_BYTES = 2 * 1024**3

log = logging.getLogger(__name__)


class LocalViserServer(viser.ViserServer):
    """A ViserServer that never opens a share tunnel, with `app.runtime.viser_compat`'s fixes
    installed. The client can still send a share request; viser dispatches it to
    `request_share_url`, which refuses here."""

    def __init__(self, **options: object) -> None:
        viser_compat.install()  # before viser builds the server's message buffers
        super().__init__(**options)

    def request_share_url(self, verbose: bool = True) -> str | None:
        log.warning("share URL requested and refused: this dashboard is local only")
        return None


class Dashboard:
    """The running dashboard.

    Args:
        host: interface to bind (127.0.0.1: this machine only).
        port: TCP port; 0 picks a free one (see `port`).
        sim_threads: simulation chunks run at once, for all tabs together (default:
            the number of cores).
        max_sessions: tabs served at once; more get a notification and no controls.
            Their run histories share `HISTORY_BUDGET_BYTES` (at most
            `app.panels.history.MAX_BYTES` each).
        autoplay: new tabs start playing the arm when their first runs are done.
        idle_pause_s: a playing tab nobody touched for this long pauses (None: never).
        verbose: let viser print its banner.
        lecture: serve a lecture hall (`app.lecture`) at `port`: one presenter's tab that
            every other tab there follows; tabs of their own ("Try it myself") are then
            served at the next port (`port` of this object).
        robots: the robots a tab may choose from (`python -m app --robot`): built-in
            names, and files given there; a tab opens on the first.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        *,
        sim_threads: int | None = None,
        max_sessions: int = 32,
        autoplay: bool = True,
        idle_pause_s: float | None = 300.0,
        verbose: bool = True,
        lecture: bool = False,
        robots: Sequence[str] = sims.robots.NAMES,
    ):
        if not robots:
            raise ValueError("robots: the dashboard offers at least one")
        self.robots = tuple(robots)
        self.turns = Turns(sim_threads or os.cpu_count() or 1)
        # Threads only wait for turns: three per tab (one per controller).
        self.pool = ThreadPoolExecutor(
            max_workers=3 * max_sessions, thread_name_prefix="simulation"
        )
        # Tabs are opened (their address read, their session built) on threads of their own.
        self.opening_pool = ThreadPoolExecutor(
            max_workers=max_sessions, thread_name_prefix="opening"
        )
        # The panels' background runs wait for their turns on threads of their own.
        self.background_pool = ThreadPoolExecutor(
            max_workers=BACKGROUND_THREADS_PER_TAB * max_sessions, thread_name_prefix="background"
        )
        self.cache = ResultCache()
        self.clock = Clock(idle_pause_s=idle_pause_s, load=lambda: self.turns.waiting)
        self.max_sessions = max_sessions
        self.history_bytes = min(history.MAX_BYTES, HISTORY_BUDGET_BYTES // max_sessions)
        self.autoplay = autoplay
        self.sessions: dict[int, Session | None] = {}  # None: still being built
        self._lock = threading.Lock()  # guards `sessions`, `_reclaim_due` and `_in_hand`
        self._reclaim_due: float | None = None  # since when a reclaim is due (monotonic)
        # Tabs being built or closed outside the lock; `close` waits for them to end before
        # it stops the pools their runs and panels' jobs use.
        self._in_hand = 0
        self._hands_free = threading.Condition(self._lock)
        self._build_lock = threading.Lock()  # sessions are built one at a time
        hall_server = LocalViserServer(host=host, port=port, verbose=verbose) if lecture else None
        own_port = port if hall_server is None or not port else hall_server.get_port() + 1
        self.server = LocalViserServer(host=host, port=own_port, verbose=verbose)
        for server in filter(None, (hall_server, self.server)):
            server.gui.configure_theme(
                show_share_button=False, control_width="large", brand_color=(112, 72, 232)
            )
            server.gui.set_panel_label("Vo & Kang 2018: adaptive NTSMC")
        # Load the kernel now, not on the first run; on a first start a child process
        # compiles it, and the tabs' runs wait for it (`sims.warm_up`); then the arm
        # kernel, when a tab may choose another robot than the PUMA560.
        self._warm_up = KernelWarmUp(arm=any(name != sims.robots.DEFAULT for name in self.robots))
        if self._warm_up.compiling:
            log.info(
                "%s: tabs opened now show their first results once it is done", FIRST_START_TEXT
            )
        self._warm_up.result.add_done_callback(_log_warm_up)
        self.lecture = (
            None
            if hall_server is None
            else LectureHall(
                hall_server,
                lambda client: self._new_session(client, None),
                own_port=lambda: self.port,
                clock=self.clock,
            )
        )
        # Last: viser listens from its constructor on, and calls these for the tabs that
        # connected meanwhile (a browser reconnecting to a restarted server, at once).
        self.server.on_client_disconnect(self._disconnect)
        self.server.on_client_connect(self._connect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def wait_for_kernel(self, timeout: float | None = None) -> WarmUp:
        """Block until the simulation kernel is loaded; how it was, and how long it took."""
        return self._warm_up.result.result(timeout)

    def _connect(self, client: viser.ClientHandle) -> None:
        # The tab's slot is reserved (None) before its session is built, outside the lock:
        # tabs connecting together cannot pass the limit, and a tab that leaves meanwhile
        # removes the reservation, which tells us to close what we built.
        with self._lock:
            full = len(self.sessions) >= self.max_sessions
            if not full:
                self.sessions[client.client_id] = None
                self._in_hand += 1  # until `_open` is done with it
        if full:
            client.add_notification(
                "Dashboard full",
                f"{self.max_sessions} tabs are open; close one and reload.",
                color="red",
                with_close_button=False,
            )
            return
        # Opened on a thread of ours: viser runs this on the pool of 32 threads that also
        # runs every tab's widget callbacks, and a tab opening holds its thread for its
        # address's round trip and its turn to be built: under a room opening at once the
        # pool was all opening tabs, the 33rd tab's round trip began only as the first tab
        # was built, and the open tabs' changes waited behind them.
        self.opening_pool.submit(self._open, client, time.perf_counter())

    def _open(self, client: viser.ClientHandle, connected_at: float) -> None:
        """Build the session of a tab whose slot `_connect` reserved (`opening_pool`)."""
        try:
            self._build(client, connected_at)
        finally:
            self._done_with_one()

    def _build(self, client: viser.ClientHandle, connected_at: float) -> None:
        try:
            page_url = read_page_url(client)  # outside the build lock: one round trip
            # One tab is built at a time: built together, fifty tabs all wait for the
            # slowest; one by one, the first ones are served at once.
            with self._build_lock:
                session = self._new_session(client, page_url, connected_at)
        except Exception:
            log.exception("could not build the session of client %d", client.client_id)
            with self._lock:
                self.sessions.pop(client.client_id, None)
            client.add_notification("Could not start", "See the server log.", color="red")
            return
        with self._lock:
            still_open = client.client_id in self.sessions
            if still_open:
                self.sessions[client.client_id] = session
        if not still_open:
            session.close()

    def _new_session(
        self, client, page_url: str | None, connected_at: float | None = None
    ) -> Session:
        """A session on the shared pools, cache and clock (under `_build_lock`)."""
        return Session(
            client,
            self.pool,
            autoplay=self.autoplay,
            kernel_ready=self._warm_up.done,
            turns=self.turns,
            cache=self.cache,
            clock=self.clock,
            background_pool=self.background_pool,
            page_url=page_url,
            history_bytes=self.history_bytes,
            robots=self.robots,
            connected_at=connected_at,
        )

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is not None:
                self._in_hand += 1
        if session is not None:
            try:
                session.close()
            finally:
                self._done_with_one()
            with self._lock:
                due = self._reclaim_due is not None
                if not due:
                    self._reclaim_due = time.monotonic()
            if not due:  # one reclaim for a wave of closing tabs
                self.clock.call_later(RECLAIM_DELAY_S, self._reclaim)

    def _done_with_one(self) -> None:
        with self._lock:
            self._in_hand -= 1
            self._hands_free.notify_all()

    def _reclaim(self) -> None:
        """The clock's thread: free closed sessions and return their memory, once the room
        is quiet (or the reclaim has waited `RECLAIM_MAX_WAIT_S`). Under 50 tabs whose
        first ones leave while the last still open, a collection every second held back
        the tabs still waiting for their first results (docs/performance.md)."""
        busy = self.turns.interactive > 0
        with self._lock:
            busy = busy or self._in_hand > 0
            waited = time.monotonic() - self._reclaim_due
            if busy and waited < RECLAIM_MAX_WAIT_S:
                self.clock.call_later(RECLAIM_DELAY_S, self._reclaim)
                return
            self._reclaim_due = None
        gc.collect()
        _return_freed_memory()

    def session(self, client_id: int | None = None) -> Session:
        """A session by client id, or the only one (tests)."""
        with self._lock:
            if client_id is None:
                (session,) = self.sessions.values()
                return session
            return self.sessions[client_id]

    def close(self) -> None:
        with self._lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for session in sessions:
            if session is not None:
                session.close()
        # A tab that left as the server stops is closed on viser's thread, and one being
        # built is closed by its builder: their panels' jobs would otherwise find the pools
        # stopped under them (a traceback in the log).
        with self._lock:
            if not self._hands_free.wait_for(lambda: self._in_hand == 0, CLOSE_WAIT_S):
                log.warning("closing with %d tabs still being built or closed", self._in_hand)
        if self.lecture is not None:
            self.lecture.close()
        self._warm_up.close()
        self.clock.close()
        self.server.stop()
        self.opening_pool.shutdown(wait=False, cancel_futures=True)
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.background_pool.shutdown(wait=False, cancel_futures=True)


def _log_warm_up(result: Future[WarmUp]) -> None:
    if result.cancelled():
        return
    if result.exception() is not None:
        log.error("could not load the simulation kernel: %s", result.exception())
        return
    log.info("simulation kernel %s in %.1f s", result.result().how, result.result().seconds)


def _return_freed_memory() -> None:
    """Hand the heap pages freed by a closed tab back to the system (glibc keeps them
    otherwise, and the server's resident size would only ever grow)."""
    with contextlib.suppress(OSError, AttributeError):  # not glibc: nothing to do
        ctypes.CDLL("libc.so.6").malloc_trim(0)
