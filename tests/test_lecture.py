"""The lecture hall (`python -m app --lecture`, `app.lecture`): headless tabs on real
websockets. The presenter (the tab at the address with the token) drives; a follower sees
the presenter's settings and results but cannot change them, not even by sending the
shared widgets' ids; its *Try it myself* sends it to a tab of its own that starts from the
settings in force, and that tab's changes leave the lecture alone."""

from __future__ import annotations

import asyncio
import re

import pytest

from app.lecture import TRY_LABEL, presenter_token
from app.server import Dashboard
from bench.tab import GAIN, Tab
from bench.viser_client import ViserClient

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")

WAIT_S = 120.0
REDIRECT = re.compile(r"location\.href=.*':(\d+)/\?'\+\"([^\"]*)\"")


@pytest.fixture(scope="module")
def dashboard():
    instance = Dashboard("127.0.0.1", 0, sim_threads=2, verbose=False, lecture=True)
    yield instance
    instance.close()


async def until(condition, what: str, timeout: float = WAIT_S) -> None:
    """Poll `condition` (server-side state changes without a message to the tab)."""
    deadline = asyncio.get_running_loop().time() + timeout
    while not condition():
        assert asyncio.get_running_loop().time() < deadline, what
        await asyncio.sleep(0.02)


async def hall_tab(dashboard: Dashboard, page_url: str | None = None) -> Tab:
    """A tab of the hall, once it shows a first result."""
    client = await ViserClient.connect(
        f"ws://127.0.0.1:{dashboard.lecture.port}", page_url=page_url
    )
    tab = Tab(client)
    await client.wait_for(lambda: tab.status is not None and tab.status.runs >= 1, WAIT_S)
    return tab


def test_the_presenter_token_is_read_from_the_address_only():
    assert presenter_token("http://10.0.0.2:8080/?presenter=abc&preset=x") == "abc"
    assert presenter_token("http://10.0.0.2:8080/?preset=paper_case_1") is None
    assert presenter_token(None) is None


def test_a_follower_cannot_change_settings_and_try_it_myself_starts_a_tab_of_its_own(dashboard):
    hall = dashboard.lecture

    async def scenario():
        presenter = await hall_tab(dashboard, hall.presenter_url())
        follower = await hall_tab(dashboard)
        stranger = await hall_tab(dashboard, hall.presenter_url().replace(hall.token, "x"))
        await until(
            lambda: len(hall.presenters()) == 1 and len(hall.followers) == 2,
            "the hall knows its presenter and followers",
        )

        # The presenter drives: the follower shows the same run.
        runs = follower.status.runs
        await presenter.change(GAIN, 25.0, timeout=WAIT_S)
        assert hall.session.config.antsmc.g0 == 25.0
        await follower.client.wait_for(lambda: follower.status.runs > runs, WAIT_S)
        assert follower.widget(GAIN).value == 25.0
        assert follower.status.text == presenter.status.text

        # Neither a follower nor a tab with a wrong token changes anything, whatever it
        # sends: the same widget ids, another widget, a click on a shared button.
        gain_uuid = follower.widget(GAIN).uuid
        await follower.client.set_value(gain_uuid, 40.0)
        await stranger.client.set_value(gain_uuid, 41.0)
        await follower.client.set_value(follower.widget("Horizon").uuid, 5.0)
        shown = len(presenter.client.notifications)

        # The click of Try it myself is the one message of a follower's that is taken;
        # messages of one tab are handled in order, so the ones above were seen first.
        try_uuid = follower.widget(TRY_LABEL).uuid
        await follower.client.set_value(try_uuid, True)
        await follower.client.wait_for(
            lambda: any(REDIRECT.search(s) for s in follower.client.scripts), WAIT_S
        )
        await stranger.client.set_value(try_uuid, True)
        await stranger.client.wait_for(
            lambda: any(REDIRECT.search(s) for s in stranger.client.scripts), WAIT_S
        )
        assert await asyncio.to_thread(hall.session.worker.wait_idle, WAIT_S)
        assert hall.session.config.antsmc.g0 == 25.0
        assert hall.session.config.duration != 5.0
        assert presenter.widget(GAIN).value == 25.0
        assert len(presenter.client.notifications) == shown
        assert not any(REDIRECT.search(s) for s in presenter.client.scripts)

        # Try it myself: the tab goes to the dashboard's own server at the link of the
        # settings in force, and opens there as a tab of its own with them.
        port, query = next(m.groups() for s in follower.client.scripts if (m := REDIRECT.search(s)))
        assert int(port) == dashboard.port
        own_url = f"http://127.0.0.1:{port}/?{query}"
        await follower.client.close()
        own_client = await ViserClient.connect(f"ws://127.0.0.1:{port}", page_url=own_url)
        own = Tab(own_client)
        await own_client.wait_for(lambda: own.status is not None and own.status.runs >= 1, WAIT_S)
        (session,) = dashboard.sessions.values()
        assert session.config == hall.session.config
        assert own.widget(GAIN).value == 25.0

        # ...whose changes are its own.
        await own.change(GAIN, 33.0, timeout=WAIT_S)
        assert session.config.antsmc.g0 == 33.0
        assert hall.session.config.antsmc.g0 == 25.0
        assert presenter.widget(GAIN).value == 25.0
        for tab in (presenter, stranger, own):
            await tab.close()

    asyncio.run(scenario())
