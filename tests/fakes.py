"""A browser tab without a browser: `FakeClient` is what a `Session` uses of a viser
client handle, backed by a real viser server's GUI and scene, and `fake_tab` opens a
session on one (its first run done) and closes it afterwards."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import viser

from app.session import Session

IDLE_TIMEOUT = 120.0  # s: generous, the first run in a process loads the compiled kernel


def wait_until(
    condition: Callable[[], object], what: str, timeout: float = IDLE_TIMEOUT, every: float = 0.02
) -> None:
    """Poll `condition` every `every` s until it holds; fail, naming `what`, after
    `timeout` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(every)


class FakeLocalStorage:
    """A tab's localStorage as `client.local_storage` reaches it; the tab runs no scripts."""

    def __init__(self):
        self.items: dict[str, str] = {}

    def set_item(self, key: str, value: str) -> None:
        self.items[key] = value

    def get_item(self, key: str, timeout: float | None = None) -> str | None:
        return self.items.get(key)

    def remove_item(self, key: str) -> None:
        self.items.pop(key, None)


class FakeClient:
    """What a Session uses of a viser ClientHandle, backed by a server's GUI and scene;
    notifications, downloads and the scripts sent to the tab are recorded."""

    def __init__(self, server: viser.ViserServer):
        self.gui, self.scene, self.client_id = server.gui, server.scene, 0
        self.camera = SimpleNamespace(fov=math.radians(75.0))  # three.js's default
        self._server = server
        self.notifications: list[tuple[str, str, str]] = []
        self.downloads: dict[str, bytes] = {}
        self.local_storage = FakeLocalStorage()
        self.scripts: list = []  # what app.sharing.page_link asked the tab to run, through the
        self._websock_connection = SimpleNamespace(queue_message=self.scripts.append)

    def atomic(self):
        return self._server.atomic()

    def add_notification(self, title, body, *, color=None, **_):
        self.notifications.append((title, body, color))

    def send_file_download(self, filename, content, **_):
        self.downloads[filename] = content


@contextlib.contextmanager
def fake_tab(server: viser.ViserServer, *, threads: int = 3, **options) -> Iterator[Session]:
    """A session on a FakeClient of `server`, its first run shown; closed (and the
    server's GUI reset) on leaving.

    Args:
        server: the viser server whose GUI and scene the tab uses.
        threads: the session's simulation pool.
        options: passed to `Session` (autoplay, ...).
    """
    executor = ThreadPoolExecutor(max_workers=threads)
    session = Session(FakeClient(server), executor, **options)
    try:
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        yield session
    finally:
        session.close()
        executor.shutdown(wait=True)
        server.gui.reset()


def local_cluster():
    """A real two-worker `distributed.LocalCluster` on 127.0.0.1 without its dashboard.
    Its scheduler keeps a small HTTP server (the health route), by default on port 8787,
    which the clusters of the suite's two processes raced for ("Port 8787 is already in
    use"): it gets a free loopback port."""
    import distributed  # here: most tests that import this module start no cluster

    return distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
    )
