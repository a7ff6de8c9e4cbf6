"""The many-tab benches' headless tab (`Tab`: a viser client that speaks the browser's wire
protocol and reads the status line) and how a tab is driven: g0 changes, each timed from
sending it to its finished result (`drive`, `TabReport`)."""

from __future__ import annotations

import asyncio
import dataclasses
import html
import random
import re
import statistics
import time

from sims.parameters import parameter

from .viser_client import ViserClient, Widget

GAIN = parameter("antsmc.g0").widget_label  # the label of its slider
# Labels of the horizon and step widgets: 400,000 steps, the dashboard's largest run
# (app.runtime.limits.MAX_STEPS).
HEAVY_SETTINGS = (("Horizon", 200.0), ("Integration step", 5e-4))
STATUS = re.compile(r'id="sim-status" data-runs="(\d+)"[^>]*>(.*?)</div>', re.S)


@dataclasses.dataclass(frozen=True)
class Status:
    """The tab's status line: runs shown so far, and its text ("done: 3 runs in ...")."""

    runs: int
    text: str
    received_at: float  # perf_counter when the frame that carried it arrived


def _status_of(widget: Widget) -> Status | None:
    match = STATUS.search(str(widget.props.get("content", "")))
    if match is None:
        return None
    return Status(int(match.group(1)), html.unescape(match.group(2)), widget.changed_at)


class Tab:
    """One dashboard tab driven over its websocket. Open with `await Tab.open(url)`."""

    def __init__(self, client: ViserClient):
        self.client = client
        self.first_result_s: float | None = None
        self._status_uuid: str | None = None

    @classmethod
    async def open(
        cls, url: str, *, timeout: float = 120.0, needs: tuple[str, ...] = (GAIN,)
    ) -> Tab:
        """Connect, and wait until the first runs are shown and the widgets labelled
        `needs` have arrived: the tab is open once it shows a result and can be driven.

        The status line alone does not say so. viser serializes a queued message when it
        leaves, and a widget's creation message holds the widget's live props: a tab whose
        first run came from the cache while its construction was still queued receives a
        status line that says "done" in the first window of messages, and the controls in
        the windows after it (128 messages a window). Driving it then found no g0 slider.
        """
        started = time.perf_counter()
        tab = cls(await ViserClient.connect(url, timeout=timeout))

        def opened() -> bool:
            status = tab.status
            return status is not None and status.runs >= 1 and all(map(tab.has, needs))

        try:
            await tab.client.wait_for(opened, timeout)
        except BaseException:
            await tab.client.drop()
            raise
        arrivals = (tab.status.received_at, *(tab.widget(label).changed_at for label in needs))
        tab.first_result_s = max(arrivals) - started
        return tab

    @property
    def status(self) -> Status | None:
        if self._status_uuid is None:
            for widget in self.client.widgets.values():
                if widget.kind == "GuiHtmlMessage" and _status_of(widget) is not None:
                    self._status_uuid = widget.uuid
                    break
            else:
                return None
        widget = self.client.widgets.get(self._status_uuid)
        return None if widget is None else _status_of(widget)

    def widget(self, label: str) -> Widget:
        return self.client.find(label)

    def has(self, label: str) -> bool:
        """Whether a widget labelled `label` has arrived."""
        return any(widget.label == label for widget in self.client.widgets.values())

    async def set(self, label: str, value) -> None:
        """Change a widget by its label, without waiting for anything."""
        await self.client.set_value(self.widget(label).uuid, value)

    async def change(self, label: str, value, *, timeout: float = 120.0) -> float:
        """Change a widget and wait for the run it causes; return the time (s) from
        sending the change to the frame that showed the result (or the error)."""
        before = self.status
        sent = time.perf_counter()
        await self.set(label, value)

        def answered() -> bool:
            now = self.status
            return now.runs > before.runs or (
                now.text.startswith("error") and now.received_at > sent
            )

        await self.client.wait_for(answered, timeout)
        return self.status.received_at - sent

    async def close(self) -> None:
        await self.client.close()

    async def drop(self) -> None:
        await self.client.drop()


@dataclasses.dataclass
class TabReport:
    index: int
    heavy: bool
    first_result_s: float | None = None
    latencies_s: list[float] = dataclasses.field(default_factory=list)
    values: list[float] = dataclasses.field(default_factory=list)  # the g₀ sent, in order
    final_status: str = ""
    error: str = ""


def gain_values(index: int, changes: int, start: float = 15.0) -> list[float]:
    """g₀ values for one tab, within the slider's range, each different from the one
    before (starting from the default, 15): an unchanged value starts no run."""
    rng = random.Random(index)
    values = [start]
    for _ in range(changes):
        value = round(rng.uniform(5.0, 60.0), 1)
        values.append(value if value != values[-1] else value + 0.1)
    return values[1:]


async def drive(
    url: str, index: int, *, changes: int, heavy: bool, timeout: float, think_s: float = 0.2
) -> TabReport:
    """One tab's life: open, (apply heavy settings,) change g₀ `changes` times, close."""
    report = TabReport(index, heavy)
    rng = random.Random(index)
    try:
        tab = await Tab.open(url, timeout=timeout)
    except Exception as error:  # e.g. a full dashboard sends no controls
        report.error = f"open: {type(error).__name__}: {error}"
        return report
    try:
        report.first_result_s = tab.first_result_s
        if heavy:
            for label, value in HEAVY_SETTINGS:
                await tab.change(label, value, timeout=timeout)
        for value in gain_values(index, changes):
            await asyncio.sleep(rng.uniform(0.0, think_s))  # users do not click in lockstep
            report.latencies_s.append(await tab.change(GAIN, value, timeout=timeout))
            report.values.append(value)
        report.final_status = tab.status.text
    except Exception as error:
        report.error = f"{type(error).__name__}: {error}"
    finally:
        await tab.close()
    return report


def stats(values: list[float]) -> dict | None:
    """Count, median, 90th percentile and worst of `values` (s)."""
    if not values:
        return None
    ordered = sorted(values)
    return {
        "count": len(ordered),
        "median_s": statistics.median(ordered),
        "p90_s": ordered[min(len(ordered) - 1, int(0.9 * len(ordered)))],
        "worst_s": ordered[-1],
    }
