"""A minimal headless viser client: the websocket half of a browser tab, for load tests.

It speaks viser's wire protocol (viser 1.1, `viser/infra/_infra.py`,
`client/src/WebsocketClientWorker.ts`):
- The client opens a websocket with the subprotocol `viser-v<version>`; the server closes
  any other version. It then sends a `ViewerCameraMessage`: the server counts a client
  as connected, and runs its `on_client_connect` callbacks, only after the first one.
- Every client message is one msgpack map whose `type` names the message class, e.g.
  `{"type": "GuiUpdateMessage", "uuid": ..., "updates": {"value": 20.0}}`.
- The server sends windows of messages: two little-endian uint64 sizes (msgpack, then
  its zstd-compressed length), the zstd-compressed msgpack `{"messages": [...], ...}`,
  then raw binary buffers (meshes, plot data), which this client skips.

It keeps what a test reads: the GUI widgets by uuid (message type, label, value, props),
notifications, the theme, the scripts the server asked it to run, and when each widget
last changed. It runs no script, but one: given a `page_url`, it answers the dashboard's
read of the page's address (`app.sharing.page_link.read_page_url`) as a tab at that
address would.
"""

from __future__ import annotations

import asyncio
import math
import re
import time
import uuid as uuid_module
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec
import viser
import websockets
import zstandard

# The script `app.sharing.page_link.read_page_url` sends, and the key it looks for.
ADDRESS_READ = re.compile(r'const key="([^"]+)";.*location\.href', re.S)
UPLOAD_CHUNK_BYTES = 512 * 1024  # what the browser's upload button sends per part

CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (1.35, -1.55, 1.25),
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 800,
    "image_width": 1200,
    "look_at": (0.1, 0.0, 0.6),
    "up_direction": (0.0, 0.0, 1.0),
}


def decode_window(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server frame (binary buffers are left as placeholders)."""
    size = int.from_bytes(frame[0:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed], max_output_size=size
    )
    return msgspec.msgpack.decode(inner)["messages"]


@dataclass
class Widget:
    """One GUI element as the client knows it."""

    kind: str  # the creating message's type, e.g. "GuiSliderMessage"
    uuid: str
    value: Any
    props: dict[str, Any]
    changed_at: float = field(default_factory=time.perf_counter)

    @property
    def label(self) -> str | None:
        return self.props.get("label")


@dataclass(frozen=True)
class Notification:
    title: str
    body: str
    color: Any
    received_at: float


class ViserClient:
    """One connection to a viser server. Create with `await ViserClient.connect(url)`.

    All state is written by the receiving task on the client's event loop; read it from
    that loop (in `wait_for` predicates, or between awaits).
    """

    def __init__(self, websocket, page_url: str | None = None):
        self._websocket = websocket
        self.page_url = page_url
        self.scripts: list[str] = []  # the source of every RunJavascriptMessage, in order
        self.widgets: dict[str, Widget] = {}
        self.notifications: list[Notification] = []
        self.theme: dict[str, Any] | None = None
        self.share_urls: list[str | None] = []  # every ShareUrlUpdated the server sent
        # What the server stored in the tab's localStorage. Like a browser, the client
        # answers reads from it; unlike one, it runs no script the server sends.
        self.local_storage: dict[str, str] = {}
        self.frames = 0
        self.bytes_received = 0
        self.closed = False
        self._changed = asyncio.Condition()
        self._receiver = asyncio.create_task(self._receive())

    @classmethod
    async def connect(
        cls, url: str, *, timeout: float = 30.0, page_url: str | None = None
    ) -> ViserClient:
        """Open a connection and announce the camera, as a browser tab does; `page_url`:
        the address the tab says it shows (None: it tells none)."""
        websocket = await asyncio.wait_for(
            websockets.connect(
                url,
                subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")],
                max_size=None,
                compression=None,
                open_timeout=timeout,
            ),
            timeout,
        )
        client = cls(websocket, page_url) if page_url is not None else cls(websocket)
        await client.send(CAMERA)
        return client

    async def send(self, message: dict[str, Any]) -> None:
        await self._websocket.send(msgspec.msgpack.encode(message))

    async def set_value(self, uuid: str, value: Any) -> None:
        """Change a widget's value, as the browser does when the user edits it."""
        widget = self.widgets.get(uuid)
        if widget is not None:
            widget.value = value
        await self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    async def upload(
        self, uuid: str, filename: str, content: bytes, mime_type: str = "application/json"
    ) -> None:
        """Send a file through an upload button, in parts as the browser does."""
        transfer = str(uuid_module.uuid4())
        parts = math.ceil(len(content) / UPLOAD_CHUNK_BYTES)
        await self.send(
            {
                "type": "FileTransferStartUpload",
                "source_component_uuid": uuid,
                "transfer_uuid": transfer,
                "filename": filename,
                "mime_type": mime_type,
                "part_count": parts,
                "size_bytes": len(content),
            }
        )
        for i in range(parts):
            part = content[i * UPLOAD_CHUNK_BYTES : (i + 1) * UPLOAD_CHUNK_BYTES]
            await self.send(
                {
                    "type": "FileTransferPart",
                    "source_component_uuid": uuid,
                    "transfer_uuid": transfer,
                    "part_index": i,
                    "content": part,
                }
            )

    def find(self, label: str, kind: str | None = None) -> Widget:
        """The one widget with this label (and message type, if given)."""
        found = [
            w
            for w in self.widgets.values()
            if w.label == label and (kind is None or w.kind == kind)
        ]
        if len(found) != 1:
            raise LookupError(f"{len(found)} widgets labelled {label!r}")
        return found[0]

    async def wait_for(self, predicate: Callable[[], Any], timeout: float) -> Any:
        """Wait until `predicate()` is truthy (checked after every frame); return it.

        Raises:
            TimeoutError: `timeout` (s) passed first.
            ConnectionError: the server closed the connection first.
        """

        def ready():
            value = predicate()
            if not value and self.closed:
                raise ConnectionError("the server closed the connection")
            return value

        async with self._changed:
            await asyncio.wait_for(self._changed.wait_for(ready), timeout)
        return predicate()

    async def close(self) -> None:
        """Close the connection cleanly (a tab being closed)."""
        await self._websocket.close()
        await self._stop_receiving()

    async def drop(self) -> None:
        """Cut the connection without a closing handshake (a network failure)."""
        self._websocket.transport.abort()
        await self._stop_receiving()

    async def __aenter__(self) -> ViserClient:
        return self

    async def __aexit__(self, *_) -> None:
        if not self.closed:
            await self.close()

    async def _stop_receiving(self) -> None:
        self._receiver.cancel()
        await asyncio.gather(self._receiver, return_exceptions=True)
        self.closed = True

    async def _receive(self) -> None:
        try:
            async for frame in self._websocket:
                self.frames += 1
                self.bytes_received += len(frame)
                now = time.perf_counter()
                for message in decode_window(frame):
                    reply = self._apply(message, now)
                    if reply is not None:
                        await self.send(reply)
                async with self._changed:
                    self._changed.notify_all()
        except websockets.ConnectionClosed:
            pass
        finally:
            self.closed = True
            async with self._changed:
                self._changed.notify_all()

    def _apply(self, message: dict[str, Any], now: float) -> dict[str, Any] | None:
        """Take in one message from the server; returns the answer it asks for, if any."""
        kind = message["type"]
        if kind.startswith("LocalStorage"):
            return self._local_storage(kind, message)
        if kind == "GuiUpdateMessage":
            widget = self.widgets.get(message["uuid"])
            if widget is not None:
                for name, value in message["updates"].items():
                    if name == "value":
                        widget.value = value
                    else:
                        widget.props[name] = value
                widget.changed_at = now
        elif kind.startswith("Gui") and "props" in message and "container_uuid" in message:
            self.widgets[message["uuid"]] = Widget(
                kind, message["uuid"], message.get("value"), dict(message["props"]), now
            )
        elif kind == "GuiRemoveMessage":
            self.widgets.pop(message["uuid"], None)
        elif kind == "ResetGuiMessage":
            self.widgets.clear()
        elif kind in ("NotificationShowMessage", "NotificationUpdateMessage"):
            props = message["props"]
            self.notifications.append(
                Notification(props["title"], props["body"], props["color"], now)
            )
        elif kind == "ThemeConfigurationMessage":
            self.theme = message
        elif kind == "ShareUrlUpdated":
            self.share_urls.append(message["share_url"])
        elif kind == "RunJavascriptMessage":
            self.scripts.append(message["source"])
            self._answer_address_read(message["source"])
        return None

    def _answer_address_read(self, source: str) -> None:
        """The page-address read's script: its marker entry becomes `page_url`."""
        read = ADDRESS_READ.match(source)
        if read is None or self.page_url is None:
            return
        key = read.group(1)
        for name, value in list(self.local_storage.items()):
            if name.endswith(key) and value == key:
                self.local_storage[name] = self.page_url

    def _local_storage(self, kind: str, message: dict[str, Any]) -> dict[str, Any] | None:
        if kind == "LocalStorageSetItemMessage":
            self.local_storage[message["key"]] = message["value"]
        elif kind == "LocalStorageRemoveItemMessage":
            self.local_storage.pop(message["key"], None)
        elif kind == "LocalStorageClearMessage":
            self.local_storage.clear()
        elif kind == "LocalStorageGetItemRequestMessage":
            return {
                "type": "LocalStorageGetItemResponseMessage",
                "error": None,
                "value": self.local_storage.get(message["key"]),
                "request_uuid": message["request_uuid"],
            }
        return None
