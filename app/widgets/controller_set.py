"""The "Controllers" folder: which laws of `sims.controllers.TABLE` the tab runs and shows.

One checkbox per row of the table (its title; its colour in the legend line above them),
the paper's three ticked by default. At least one stays ticked: unticking the last is
refused with a notification and the box ticks itself again.
"""

from __future__ import annotations

import html
from collections.abc import Callable

from app.views.plots import EVERY_CONTROLLER
from sims.controllers import TABLE

REFUSED_TITLE = "One controller at least"


def legend_html() -> str:
    """Each controller's title in its colour, the colour it has in every chart."""
    names = " · ".join(
        f'<span style="color:{row.colour};font-weight:600">■ {html.escape(row.title)}</span>'
        for row in TABLE
    )
    return f'<div id="controller-colours" style="font-size:0.8em">{names}</div>'


class ControllerSet:
    """The folder's widgets (build it inside the folder).

    Args:
        gui: the tab's GUI API.
        chosen: the controllers ticked at the start.
        on_change: called with the new set (in TABLE's order) after a box changed it.
        notify: shows a notification (title, body).
        user: wraps a widget callback so it counts as somebody using the tab.
    """

    def __init__(
        self,
        gui,
        chosen: tuple[str, ...],
        *,
        on_change: Callable[[tuple[str, ...]], None],
        notify: Callable[[str, str], None],
        user: Callable[[Callable[[], None]], Callable[[object], None]],
    ):
        self._on_change, self._notify = on_change, notify
        self._writing = False  # our own writes of the boxes
        gui.add_html(legend_html())
        self.boxes = {}
        for row in TABLE:
            box = gui.add_checkbox(
                row.title,
                row.name in chosen,
                hint=f"Run and show {row.title} ({row.equation}), drawn in {row.colour}.",
            )
            box.on_update(user(lambda name=row.name: self._changed(name)))
            self.boxes[row.name] = box

    @property
    def chosen(self) -> tuple[str, ...]:
        """The ticked controllers, in TABLE's order."""
        return tuple(name for name in EVERY_CONTROLLER if self.boxes[name].value)

    def show(self, chosen: tuple[str, ...]) -> None:
        """Tick exactly `chosen` without calling `on_change`."""
        self._writing = True
        try:
            for name, box in self.boxes.items():
                box.value = name in chosen
        finally:
            self._writing = False

    def _changed(self, name: str) -> None:
        if self._writing:
            return
        chosen = self.chosen
        if not chosen:
            self.show((name,))
            self._notify(
                REFUSED_TITLE,
                "The tab runs at least one controller: tick another before unticking this one.",
            )
            return
        self._on_change(chosen)
