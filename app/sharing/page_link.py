"""The tab's address bar: read when the tab connects, kept in step with its settings, and
the "Copy link" control that hands the settings to somebody else.

viser 1.1.1 tells the server nothing about the page's address (the websocket URL is the
page's without its query, and no message carries `location`), and has no public call
that runs script in a tab. Two pieces together do it:
- `app.runtime.viser_compat.run_script`, viser's private message that runs a script in the tab,
  in the order of the messages around it. Where it fails, the tab keeps working without
  its address: no link is read and the address bar is left alone.
- the public `client.local_storage`, whose `get_item` answers the server. To read the
  address, the server writes a marker under a fresh key, a script finds that entry
  (whatever prefix viser gives its keys) and overwrites it with `location.href`, and
  `get_item` reads it back. The three messages are handled in order by the tab.
The copy is done in the tab, in the click on an HTML button (`gui.add_html` content is
set as innerHTML: `<script>` does not run there, inline handlers do), because the
clipboard takes writes only during a user's gesture; where `navigator.clipboard` is
missing (plain http from another machine) it falls back to `document.execCommand`.

Threads: `read_page_url` blocks its caller (viser's connect thread) for one round trip.
`PageLink.show`, `show_view` and `show_arms` may be called from any thread; the address
bar is rewritten from the clock's thread, at most every `ADDRESS_UPDATE_S`, always with
the latest settings and view (Chromium ignores `history.replaceState` beyond about 200
calls in 10 s).
"""

from __future__ import annotations

import html
import json
import logging
import threading
import uuid
from collections.abc import Callable

from app.runtime.viser_compat import run_script
from app.sharing.links import query_of, query_part, viser_query
from app.views.plots import View
from app.views.teach import ArmsView
from sims import SimulationConfig

log = logging.getLogger(__name__)

READ_TIMEOUT_S = 5.0  # a tab answers within a frame or two (56-520 ms under load); then: no link
ADDRESS_UPDATE_S = 0.25

# Runs as the button's onclick: `this` is the button.
_COPY_SCRIPT = (
    "const b=this,link=location.origin+location.pathname+b.dataset.query;"
    "const say=ok=>{b.textContent=ok?'Link copied':'Select the link below and copy it';};"
    "const old=()=>{const t=document.createElement('textarea');t.value=link;"
    "document.body.appendChild(t);t.select();let ok=false;"
    "try{ok=document.execCommand('copy');}catch(e){}t.remove();return ok;};"
    "if(navigator.clipboard&&window.isSecureContext){"
    "navigator.clipboard.writeText(link).then(()=>say(true),()=>say(old()));}"
    "else{say(old());}"
)
_BUTTON_STYLE = (  # close to viser's own buttons beside it
    "display:block;width:calc(100% - 1.5em);margin:0 0.75em;padding:0.45em;border:0;"
    "border-radius:4px;cursor:pointer;font:inherit;font-size:0.875rem;font-weight:600;"
    "color:white;background:rgb(112,72,232)"
)
_LINK_STYLE = (
    "display:block;margin:4px 0.75em 0;font-size:0.75em;word-break:break-all;"
    "user-select:all;opacity:0.8"
)


def read_page_url(client, timeout_s: float = READ_TIMEOUT_S) -> str | None:
    """The address of the page the tab shows (`location.href`), or None when the tab does
    not answer in `timeout_s`, keeps no local storage (a private window may refuse it), or
    cannot be sent the script that reads it (`app.runtime.viser_compat.run_script`).

    Args:
        client: the viser client handle of a connected tab.
        timeout_s: how long to wait for the tab.

    Returns:
        The address, e.g. "http://127.0.0.1:8080/?preset=paper_case_2".
    """
    key = f"page-url-{uuid.uuid4().hex}"
    client.local_storage.set_item(key, key)
    sent = run_script(
        client,
        (
            f"const key={json.dumps(key)};"
            "for(const k of Object.keys(localStorage)){"
            "if(k.endsWith(key)&&localStorage.getItem(k)===key){"
            "localStorage.setItem(k,location.href);}}"
        ),
    )
    if not sent:
        client.local_storage.remove_item(key)
        return None
    try:
        value = client.local_storage.get_item(key, timeout=timeout_s)
    except (RuntimeError, TimeoutError) as error:
        log.warning("tab %d: could not read its address (%s)", client.client_id, error)
        return None
    client.local_storage.remove_item(key)
    return None if value in (None, key) else value


def widget_decimals(controls, name: str) -> int | None:
    """The decimals the widget of parameter `name` shows (`precision` of viser's number,
    slider and vector widgets), None for a widget without (or a parameter without one)."""
    fields = getattr(controls, "fields", {})
    return getattr(fields[name].input, "precision", None) if name in fields else None


class PageLink:
    """The Copy link control of one tab, and its address bar.

    Args:
        gui: the tab's GUI API; the control is added at its current container.
        client: the viser client handle of the tab.
        config: the settings in force when the tab opens.
        call_later: runs a job on another thread after a delay (`Clock.call_later`).
        page_url: the address the tab opened (`read_page_url`); viser's own query
            parameters in it (`darkMode`, ...) stay in the address bar.
        decimals: the decimals the widget of a parameter shows (`widget_decimals`): the
            link's numbers are written as short as the widgets allow (`app.sharing.links`).
            Not called before the first `show`, which may come before the widgets.
        preset: the preset a link of a config starts from (the one the tab's preset box
            says, `PresetsAndFiles.preset_for`); None: the nearest (`app.sharing.links`).
    """

    def __init__(
        self,
        gui,
        client,
        config: SimulationConfig,
        *,
        call_later: Callable[[float, Callable[[], None]], None],
        page_url: str | None = None,
        decimals: Callable[[str], int | None] | None = None,
        preset: Callable[[SimulationConfig], str] | None = None,
    ):
        self._client = client
        self._call_later = call_later
        self._decimals = decimals
        self._preset = preset or (lambda _config: None)
        # Only an address that was read is rewritten (and keeps viser's parameters).
        self._tracks_address = page_url is not None
        self._kept = viser_query(query_part(page_url or ""))
        self._lock = threading.Lock()  # guards the fields below
        self._config, self._view, self._arms = config, View(), ArmsView()
        self.query = query_of(config, self._preset(config))
        self._refresh_due = False  # a refresh is scheduled
        self._address_shown: str | None = None  # the query last put in the address bar
        self._closed = False
        self._html = gui.add_html(self._content())

    def show(self, config: SimulationConfig) -> None:
        """`config` is in force: the control copies it, and the address bar follows."""
        self._follow(config=config)

    def show_view(self, view: View) -> None:
        """`view` is shown: the link carries it too."""
        self._follow(view=view)

    def show_arms(self, arms: ArmsView) -> None:
        """The arms show `arms` (the "Compare arms" folder): the link carries it too."""
        self._follow(arms=arms)

    def _query(self) -> str:
        """Under `_lock`: the link of the settings, view and arms shown."""
        return query_of(
            self._config,
            self._preset(self._config),
            view=self._view,
            arms=self._arms,
            decimals=self._decimals,
        )

    def _follow(self, **changes) -> None:
        with self._lock:
            shown = (
                changes.get("config", self._config),
                changes.get("view", self._view),
                changes.get("arms", self._arms),
            )
            if self._closed or shown == (self._config, self._view, self._arms):
                return
            self._config, self._view, self._arms = shown
            query = self._query()
            if query != self.query:
                self.query = query
                self._html.content = self._content()
            # Again once the widgets are written (a slider may change its decimals).
            schedule = not self._refresh_due
            self._refresh_due = True
        if schedule:
            self._call_later(ADDRESS_UPDATE_S, self._refresh)

    def _refresh(self) -> None:
        """The clock's thread: the link of the latest settings, view and arms, as the
        widgets now show them, in the control and the address bar."""
        with self._lock:
            self._refresh_due = False
            if self._closed:
                return
            query = self._query()
            if query != self.query:
                self.query = query
                self._html.content = self._content()
            if not self._tracks_address or query == self._address_shown:
                return
            self._address_shown = query
        search = "?" + "&".join(part for part in (query, self._kept) if part)
        run_script(
            self._client,
            f"history.replaceState(history.state,'',"
            f"location.pathname+{json.dumps(search)}+location.hash);",
        )

    def _content(self) -> str:
        search = "?" + self.query
        return (
            f'<button id="copy-link" type="button" style="{_BUTTON_STYLE}" '
            f'data-query="{html.escape(search)}" '
            f'onclick="{html.escape(_COPY_SCRIPT)}">Copy link</button>'
            f'<code id="page-link" style="{_LINK_STYLE}">{html.escape(search)}</code>'
        )

    def close(self) -> None:
        """The tab is gone: nothing more is sent."""
        with self._lock:
            self._closed = True
