"""The many-tab bench's headless tab (`bench.tab.Tab`): it is open once it shows
a result and the controls it drives have arrived.

A 50-tab run delivered 147 of its 150 results: three tabs found no g0 slider. Their
status line said "done" (a first run from the cache, shown while the tab's construction
was still queued: viser serializes a queued creation message with the widget's props as
they are when it leaves) a window of messages before the controls arrived. Here a plain
viser server sends a status line that already says "done" and the g0 slider a moment
later, over a real websocket on loopback.
"""

from __future__ import annotations

import asyncio
import threading

import pytest
import viser

from app.views.summary import status_html
from bench.tab import GAIN, Tab

SLIDER_LATE_S = 1.0  # the gap between the status line and the controls


@pytest.fixture
def late_controls_server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)

    def connect(client: viser.ClientHandle) -> None:
        client.gui.add_html(status_html("done: 3 runs from the cache", 1))
        timer = threading.Timer(
            SLIDER_LATE_S, lambda: client.gui.add_slider(GAIN, 0.0, 100.0, 0.1, 15.0)
        )
        timer.daemon = True
        timer.start()

    server.on_client_connect(connect)
    yield f"ws://127.0.0.1:{server.get_port()}"
    server.stop()


def test_a_tab_is_open_once_its_controls_have_arrived(late_controls_server):
    async def scenario() -> None:
        tab = await Tab.open(late_controls_server, timeout=30.0)
        try:
            assert tab.status.runs == 1
            assert tab.widget(GAIN).value == 15.0  # LookupError before the fix
            assert tab.first_result_s >= tab.widget(GAIN).changed_at - tab.status.received_at
        finally:
            await tab.close()

    asyncio.run(scenario())
