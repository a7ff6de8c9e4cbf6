"""The lecture hall (`python -m app --lecture`): one presenter's tab, followed by any
number of tabs, each showing what the presenter shows, read only.

The hall is a viser server of its own whose one `Session` is built on viser's
server-wide GUI and scene (`HallClient`): the presenter's settings, view, playing arm and
the Paper tab's *Show* are one set of messages, queued once into viser's broadcast
buffer and sent to every tab of the hall. A follower therefore costs what a plain viser
viewer costs: its connection and its copy of the broadcast, nothing built per tab.

Who drives: the tabs opened at the address with the token printed at start
(`?presenter=TOKEN`, checked once when a tab connects with
`app.sharing.page_link.read_page_url`). Every message another tab sends to the shared GUI
is dropped before viser reads it (`app.runtime.viser_compat.gate_incoming`), but the click
of *Try it myself*. Read only is also shown: the hall's CSS makes every control but the
plot panel's tabs inert, and each presenter's tab gets CSS of its own that undoes it and
hides what only followers need.

*Try it myself* sends that tab to the dashboard's own server (tabs of their own, next
port) at the link of the settings and view in force (`app.sharing.links`), where it opens
as an independent tab.

Threads: viser's connect and disconnect threads call `_connect` and `_disconnect`;
`_presenters` and `followers` are guarded by `_lock`. The hall's session follows
`app.session`'s rules.
"""

from __future__ import annotations

import hmac
import json
import logging
import secrets
import threading
from collections.abc import Callable
from urllib.parse import parse_qs, urlsplit

import viser
from viser import _messages as viser_messages

from app.runtime import viser_compat
from app.sharing.page_link import read_page_url
from app.views.clock import Clock

log = logging.getLogger(__name__)

TOKEN_KEY = "presenter"  # the query key of the presenter's address
HALL_CLIENT_ID = -1  # the hall's session is nobody's tab
KEEP_AWAKE_S = 30.0  # a watched hall never pauses for want of a click (`Clock.idle_pause_s`)
TRY_LABEL = "Try it myself"
FOLLOWER_NOTE = (
    '<div id="lecture-note" style="margin:0 0.75em;font-size:0.875rem">'
    "<b>Following the presenter</b>: what they show, read only. "
    f"<i>{TRY_LABEL}</i> opens a tab of your own with these settings.</div>"
)
# Every control of the hall is inert in a follower's page but the plot panel's tabs and
# *Try it myself* (`{try_id}`): the server drops their changes anyway, and a control that
# moved under the pointer would show what is not in force.
READ_ONLY_CSS = """<style id="lecture-read-only">
input, textarea, select, label, button:not([role="tab"]):not([id="{try_id}"]),
.mantine-Slider-root, .mantine-Checkbox-root, .mantine-Switch-root,
.mantine-SegmentedControl-root, .mantine-Select-root, .mantine-FileButton-root,
#copy-link {{ pointer-events: none !important; }}
</style>"""
# A presenter's own page: the controls work, and the followers' note and button are gone.
PRESENTER_CSS = """<style id="lecture-presenter">
html body input, html body textarea, html body select, html body label, html body button,
html body .mantine-Slider-root, html body .mantine-Checkbox-root,
html body .mantine-Switch-root, html body .mantine-SegmentedControl-root,
html body .mantine-Select-root, html body .mantine-FileButton-root,
html body #copy-link {{ pointer-events: auto !important; }}
div:has(> #lecture-note), div:has(> .mantine-Flex-root [id="{try_id}"]),
div:has(> [id="{try_id}"]) {{ display: none !important; }}
</style>"""


def presenter_token(page_url: str | None) -> str | None:
    """The presenter token in a page's address (`?presenter=...`), if any."""
    if not page_url:
        return None
    values = parse_qs(urlsplit(page_url).query).get(TOKEN_KEY)
    return values[0] if values else None


class HallCamera:
    """The hall's camera: every tab's, moved together (what `ArmScene` asks of a tab's
    camera: its field of view, position and look-at point)."""

    def __init__(self, server: viser.ViserServer):
        self._server = server
        self._position = tuple(server.initial_camera.position)
        self._look_at = tuple(server.initial_camera.look_at)

    @property
    def fov(self) -> float:
        return self._server.initial_camera.fov

    @property
    def position(self) -> tuple[float, float, float]:
        return self._position

    @position.setter
    def position(self, position) -> None:
        self._position = tuple(float(x) for x in position)
        viser_compat.broadcast_camera(self._server, self._position, self._look_at)

    @property
    def look_at(self) -> tuple[float, float, float]:
        return self._look_at

    @look_at.setter
    def look_at(self, look_at) -> None:
        self._look_at = tuple(float(x) for x in look_at)
        viser_compat.broadcast_camera(self._server, self._position, self._look_at)


class HallClient:
    """What a `Session` uses of its viser client, for the hall: the server-wide GUI,
    scene, camera and scripts, sent once to every tab of the hall; notifications and
    downloads go to the presenters' tabs only.

    Args:
        server: the hall's viser server.
        presenters: the presenters' tabs connected now.
    """

    client_id = HALL_CLIENT_ID

    def __init__(
        self, server: viser.ViserServer, presenters: Callable[[], list[viser.ClientHandle]]
    ):
        self._server = server
        self._presenters = presenters
        self.gui = server.gui
        self.scene = server.scene
        self.camera = HallCamera(server)
        # Where `app.runtime.viser_compat.run_script` queues a script: the broadcast.
        self._websock_connection = viser_compat.broadcast_connection(server)

    def atomic(self):
        return self._server.atomic()

    def flush(self) -> None:
        self._server.flush()

    def add_notification(self, title: str, body: str, **options) -> None:
        for client in self._presenters():
            client.add_notification(title, body, **options)

    def send_file_download(self, name: str, content: bytes, **options) -> None:
        for client in self._presenters():
            client.send_file_download(name, content, **options)


class LectureHall:
    """One presenter's tab, broadcast to every tab of the hall.

    Args:
        server: the hall's viser server (not yet serving anyone: the hall registers its
            connect callbacks on it).
        build: builds a `Session` on a client (`Dashboard`'s, with the shared pools,
            cache and clock).
        own_port: the port of the dashboard's tabs of their own (*Try it myself*).
        clock: the dashboard's clock (keeps a watched hall from pausing).
        token: the presenter token (default: a fresh random one).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        build: Callable[[object], object],
        *,
        own_port: Callable[[], int],
        clock: Clock,
        token: str | None = None,
    ):
        self.server = server
        self.token = token or secrets.token_urlsafe(16)
        self._own_port = own_port
        self._clock = clock
        self._lock = threading.Lock()  # guards `_presenters`, `followers`, `_closed`
        self._presenters: dict[int, viser.ClientHandle] = {}
        self.followers: set[int] = set()
        self._closed = False
        gui = server.gui
        # Before the session's widgets: first in the right panel.
        self._note = gui.add_html(FOLLOWER_NOTE, order=-2.0)
        self.try_button = gui.add_button(
            TRY_LABEL,
            order=-1.0,
            color="violet",
            hint="Leave the lecture: a tab of your own that starts from the settings shown now.",
        )
        self.try_button.on_click(self._try_it_myself)
        self._try_id = viser_compat.element_id(self.try_button)
        self._presenter_css = PRESENTER_CSS.format(try_id=self._try_id)
        gui.add_html(READ_ONLY_CSS.format(try_id=self._try_id))
        viser_compat.gate_incoming(server, self._allowed)
        self.session = build(HallClient(server, self.presenters))
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)
        self._clock.call_later(KEEP_AWAKE_S, self._keep_awake)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def presenter_url(self, host: str = "127.0.0.1") -> str:
        """The address that makes a tab the presenter."""
        return f"http://{host}:{self.port}/?{TOKEN_KEY}={self.token}"

    def presenters(self) -> list[viser.ClientHandle]:
        with self._lock:
            return list(self._presenters.values())

    def _allowed(self, client_id: int, message: object) -> bool:
        """Whether a tab's message may reach the hall's GUI and scene: a presenter's
        always, a follower's only as the click of *Try it myself*."""
        with self._lock:
            if client_id in self._presenters:
                return True
        return isinstance(message, viser_messages.GuiUpdateMessage) and (
            message.uuid == self._try_id
        )

    def _connect(self, client: viser.ClientHandle) -> None:
        token = presenter_token(read_page_url(client))
        presenter = token is not None and hmac.compare_digest(token, self.token)
        with self._lock:
            if self._closed:
                return
            if presenter:
                self._presenters[client.client_id] = client
            else:
                self.followers.add(client.client_id)
        if presenter:
            client.gui.add_html(self._presenter_css)
            log.info("lecture: tab %d presents", client.client_id)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._presenters.pop(client.client_id, None)
            self.followers.discard(client.client_id)

    def _try_it_myself(self, event) -> None:
        """A follower's click: its tab goes to the dashboard's own server, at the link of
        the settings and view in force."""
        if event.client is None:
            return
        query = self.session.link.query
        viser_compat.run_script(
            event.client,
            "location.href=location.protocol+'//'+location.hostname+"
            f"':{self._own_port()}/?'+{json.dumps(query)};",
        )

    def _keep_awake(self) -> None:
        """The clock's thread: a hall with tabs is watched, not abandoned."""
        with self._lock:
            if self._closed:
                return
            watched = bool(self._presenters or self.followers)
        if watched:
            self.session.playback.touch()
        self._clock.call_later(KEEP_AWAKE_S, self._keep_awake)

    def close(self) -> None:
        with self._lock:
            self._closed = True
        self.session.close()
        self.server.stop()
