"""The viser server: one `Session` per browser tab, all sharing one bounded pool of
simulation threads, bound to loopback by default, with the share tunnel disabled.

Each session keeps at most one run (one task per controller) in the pool, and the pool
serves tasks first come first served, so busy tabs take turns instead of starving the
others. viser calls `_connect` and `_disconnect` from its own threads; `sessions` is
guarded by `_lock`.
"""

from __future__ import annotations

import logging
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import viser

import sims

from .session import Session

log = logging.getLogger(__name__)


class LocalViserServer(viser.ViserServer):
    """A ViserServer that never opens a share tunnel. The client can still send a
    share request; viser dispatches it to `request_share_url`, which refuses here."""

    def request_share_url(self, verbose: bool = True) -> str | None:
        log.warning("share URL requested and refused: this dashboard is local only")
        return None


class Dashboard:
    """The running dashboard.

    Args:
        host: interface to bind (127.0.0.1: this machine only).
        port: TCP port; 0 picks a free one (see `port`).
        sim_threads: size of the simulation pool shared by all tabs (default: the
            number of cores, at least 3 so one tab's three controllers run at once).
        max_sessions: tabs served at once; more get a notification and no controls.
        autoplay: new tabs start playing the arm when their first runs are done.
        verbose: let viser print its banner.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *,
                 sim_threads: int | None = None, max_sessions: int = 32,
                 autoplay: bool = True, verbose: bool = True):
        threads = sim_threads or max(3, os.cpu_count() or 1)
        self.pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="simulation")
        self.max_sessions = max_sessions
        self.autoplay = autoplay
        self.sessions: dict[int, Session | None] = {}  # None: still being built
        self._lock = threading.Lock()  # guards `sessions`
        self.server = LocalViserServer(host=host, port=port, verbose=verbose)
        self.server.gui.configure_theme(show_share_button=False, control_width="large",
                                        brand_color=(112, 72, 232))
        self.server.gui.set_panel_label("Vo & Kang 2018: adaptive NTSMC")
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        # Load (or on the very first start, compile) the kernel now, not on the first run.
        self._warm_up = self.pool.submit(
            sims.simulate, sims.SimulationConfig(duration=0.01, window_start=0.0))

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        # The tab's slot is reserved (None) before its session is built, outside the lock:
        # tabs connecting together cannot pass the limit, and a tab that leaves meanwhile
        # removes the reservation, which tells us to close what we built.
        with self._lock:
            full = len(self.sessions) >= self.max_sessions
            if not full:
                self.sessions[client.client_id] = None
        if full:
            client.add_notification("Dashboard full", f"{self.max_sessions} tabs are open; "
                                    "close one and reload.", color="red", with_close_button=False)
            return
        try:
            session = Session(client, self.pool, autoplay=self.autoplay,
                              kernel_ready=self._warm_up.done)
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

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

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
        self.server.stop()
        self.pool.shutdown(wait=False, cancel_futures=True)
