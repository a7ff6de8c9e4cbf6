"""A room of tabs on one dashboard: each tab's settings, uploads and downloads are its
own. Two headless tabs (`bench.tab.Tab`, real websockets on loopback) share a
server; one changes settings, uploads a partial config and downloads its runs, and the
other never sees any of it, nor can reach the first tab's widgets by their ids.

Also the banner `python -m app --host 0.0.0.0` prints (no server needed for that).
"""

from __future__ import annotations

import asyncio

import pytest

import sims
from app.__main__ import local_addresses, room_banner
from app.server import Dashboard
from app.session import DEFAULT_PRESET
from bench.tab import GAIN, Tab

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")

WAIT_S = 120.0
UPLOAD = "Load config (JSON)"
PRESET = sims.preset(DEFAULT_PRESET)


@pytest.fixture(scope="module")
def dashboard():
    instance = Dashboard("127.0.0.1", 0, sim_threads=2, verbose=False)
    yield instance
    instance.close()


async def open_tab(dashboard: Dashboard):
    known = set(dashboard.sessions)
    tab = await Tab.open(f"ws://127.0.0.1:{dashboard.port}", timeout=WAIT_S)
    (client_id,) = set(dashboard.sessions) - known
    kinds: list[dict] = []
    apply = tab.client._apply

    def recording(message, now):  # every message this tab receives, for the checks below
        kinds.append(message)
        apply(message, now)

    tab.client._apply = recording
    return tab, dashboard.sessions[client_id], kinds


async def settled(session) -> None:
    assert await asyncio.to_thread(session.worker.wait_idle, WAIT_S)


def test_one_tab_never_changes_or_reads_another_tabs_settings_or_uploads(dashboard):
    async def scenario():
        a, session_a, seen_by_a = await open_tab(dashboard)
        b, session_b, seen_by_b = await open_tab(dashboard)
        notes_b = len(b.client.notifications)

        # A changes a gain, then uploads a partial config over it.
        await a.change(GAIN, 22.0, timeout=WAIT_S)
        runs = a.status.runs
        await a.client.upload(a.widget(UPLOAD).uuid, "secret_g1.json", b'{"antsmc": {"g1": 7.5}}')
        await a.client.wait_for(lambda: a.status.runs > runs, WAIT_S)
        await settled(session_a)
        # A downloads its runs: the file goes to A only.
        await a.client.send(
            {
                "type": "GuiUpdateMessage",
                "uuid": a.widget("Download runs (CSV)").uuid,
                "updates": {"value": True},
            }
        )
        await a.client.wait_for(
            lambda: any(m["type"] == "FileTransferStartDownload" for m in seen_by_a), WAIT_S
        )

        # B aims at A's widgets by their ids: a slider and the upload button.
        await b.client.set_value(a.widget(GAIN).uuid, 99.0)
        await b.client.upload(a.widget(UPLOAD).uuid, "evil.json", b'{"antsmc": {"g0": 1}}')
        await asyncio.sleep(1.5)  # past the dashboard's settle time for a change
        await settled(session_a)
        await settled(session_b)
        texts_b = repr(seen_by_b)
        gain_b = b.widget(GAIN).value
        await a.close()
        await b.close()
        return (
            session_a.config,
            session_b.config,
            b.client.notifications[notes_b:],
            a.client.notifications,
            seen_by_a,
            seen_by_b,
            texts_b,
            session_b.worker.runs_started,
            gain_b,
        )

    (config_a, config_b, notes_b, notes_a, seen_by_a, seen_by_b, texts_b, runs_b, gain_b) = (
        asyncio.run(asyncio.wait_for(scenario(), 4 * WAIT_S))
    )

    # A has what A asked for, and the partial upload kept A's own g0.
    assert config_a == PRESET.with_values({"antsmc.g0": 22.0, "antsmc.g1": 7.5})
    loaded = [n for n in notes_a if n.title == "Config loaded"]
    assert loaded and "antsmc.g1 applied over the current settings" in loaded[-1].body
    downloads = [m for m in seen_by_a if m["type"] == "FileTransferStartDownload"]
    assert downloads[-1]["save_immediately"] is True
    assert downloads[-1]["filename"].startswith("vo_kang_case1-sign_antsmc-smc-ntsmc_runs_")
    # B: untouched, told nothing, and sent nothing of A's.
    assert config_b == PRESET
    assert runs_b == 1
    assert notes_b == []
    assert not any(m["type"].startswith("FileTransfer") for m in seen_by_b)
    assert gain_b == PRESET.antsmc.g0
    assert "secret_g1" not in texts_b


def test_the_room_banner_warns_and_lists_this_machines_addresses():
    banner = room_banner("0.0.0.0", 8080)
    assert "WARNING" in banner and "Every device" in banner
    for address in local_addresses("0.0.0.0"):
        assert f"http://{address}:8080" in banner
        assert not address.startswith("127.")
    assert room_banner("127.0.0.1", 8080) is None
    assert "http://10.1.2.3:9000" in room_banner("10.1.2.3", 9000)
