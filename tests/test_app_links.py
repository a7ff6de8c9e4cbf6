"""Links that carry the settings: config -> query -> config for every kind of parameter,
the errors of bad links, and in headless Chromium a tab opened at a link, its Copy link
control, its address bar following the settings, and a reload keeping them; the view of
the README's lesson (Paper-tab Show, log |e|, presenter mode, the arms side by side x1000,
a gain) opened in a second tab from the first one's link; the preset box saying the
preset the settings are nearest to, as the link does.

Screenshots go to test-output/links_*.png.
"""

from __future__ import annotations

import html
import math
import re
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from chromium import OUTPUT, WAIT_MS, chromium_browser, click, wait_until
from fakes import FakeClient
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import sims
from app.panels.tuning import NO_CHOICE, Point
from app.runtime import limits
from app.sharing.links import (
    MAX_QUERY_CHARS,
    PLOT_NAMES,
    SIGNIFICANT_DIGITS,
    Link,
    LinkError,
    differences,
    format_value,
    nearest_preset,
    open_link,
    parse_query,
    parse_view,
    query_of,
    query_part,
    view_query,
    viser_query,
)
from app.sharing.page_link import widget_decimals
from app.views.plots import QUANTITIES, View
from app.views.scene import ONE_ARM, SIDE_BY_SIDE
from app.views.teach import LAYOUT_TITLES, MAGNIFICATIONS, ArmsView
from sims import PARAMETERS, PRESETS, ConfigError, Parameter

SAFE_QUERY = re.compile(r"^[A-Za-z0-9_.,=&-]*$")  # nothing a query needs to escape
CLOSE = 0.5 * 10.0 ** (1 - SIGNIFICANT_DIGITS)  # relative error of the digits kept


def values_of(p: Parameter) -> st.SearchStrategy:
    """Valid values of one parameter, within the dashboard's caps."""
    if p.kind == "choice":
        value = st.sampled_from(p.choices)
    elif p.kind == "bool":
        value = st.booleans()
    elif p.kind == "int":
        value = st.integers(int(p.low), int(min(p.high, 10_000)))
    else:
        high = min(p.high, limits.MAX_DURATION) if p.name == "duration" else p.high
        value = st.floats(
            p.low,
            high,
            exclude_min=p.low_open,
            exclude_max=p.high_open,
            allow_nan=False,
            allow_infinity=False,
        )
    if p.size == 3:
        value = st.tuples(value, value, value)
    return st.one_of(st.none(), value) if p.nullable else value


@st.composite
def configs(draw) -> sims.SimulationConfig:
    """A preset with a few settings changed; only combinations the dashboard runs."""
    base = sims.preset(draw(st.sampled_from(tuple(PRESETS))))
    chosen = draw(st.lists(st.sampled_from(PARAMETERS), unique=True, max_size=6))
    values = {p.name: draw(values_of(p)) for p in chosen}
    try:
        return limits.check(base.with_values(values))
    except ConfigError:
        assume(False)


def test_every_parameter_kind_is_covered_by_the_round_trips():
    kinds = {(p.kind, p.size, p.nullable) for p in PARAMETERS}
    assert {
        ("float", 1, False),
        ("int", 1, False),
        ("choice", 1, False),
        ("bool", 1, False),
        ("float", 3, False),
        ("float", 1, True),
        ("float", 3, True),
        ("int", 1, True),
    } <= kinds


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(configs())
def test_a_config_survives_its_link(config):
    query = query_of(config)
    assert SAFE_QUERY.match(query), query
    link = parse_query(query)
    assert link.config == config
    assert link.preset == nearest_preset(config)
    assert query == query_of(link.config)  # one config, one link


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(configs(), st.sampled_from(tuple(PRESETS)))
def test_a_config_survives_a_link_from_any_preset(config, preset):
    link = parse_query("?" + query_of(config, preset))
    assert (link.preset, link.config) == (preset, config)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_number_is_written_exactly_and_without_a_plus(x):
    text = format_value(x)
    assert float(text) == x and "+" not in text


def test_every_setting_changed_at_once_comes_back():
    every = {
        "controller": "ntsmc",
        "case": "sat",
        "eps": 0.3,
        "antsmc.g0": 25.9,
        "antsmc.g1": 7.0,
        "antsmc.g2": 1e-3,
        "antsmc.g3": 11.5,
        "antsmc.gamma": 0.7,
        "antsmc.beta": 0.5,
        "antsmc.upsilon": 2.5,
        "antsmc.kappa": 0.05,
        "antsmc.eta": 0.3,
        "antsmc.dead_zone": 0.01,
        "antsmc.initial_gain": 1.5,
        "smc.c": 3.0,
        "smc.phi": 3.0,
        "smc.psi": 10.0,
        "smc.eta": 0.1,
        "ntsmc.q": 5,
        "ntsmc.l": 7,
        "ntsmc.mu": 1.5,
        "ntsmc.psi": 5.0,
        "ntsmc.eta": 0.4,
        "sta.lam": 12.5,
        "sta.k1": 8.0,
        "sta.k2": 40.0,
        "ctpd.kp": 150.0,
        "ctpd.kd": 24.5,
        "disturbance.scale": 0.5,
        "mismatch.payload": 2.0,
        "mismatch.mass_error": 0.2,
        "mismatch.inertia_error": 0.1,
        "mismatch.seed": 3,
        "noise.q_std": 1e-4,
        "noise.qd_std": 1e-3,
        "noise.seed": 9,
        "trajectory.kind": "sinusoid",
        "trajectory.amplitude": (0.1, -0.2, 0.3),
        "trajectory.period": (5.0, 6.0, 7.0),
        "trajectory.offset": (0.0, 0.1, -0.1),
        "trajectory.start": (0.1, 0.1, 0.1),
        "trajectory.goal": (1.0, -1.0, 0.5),
        "trajectory.move_time": 3.0,
        "dt": 5e-4,
        "control_period": 1e-3,
        "digital": True,
        "duration": 10.0,
        "window_start": 2.0,
        "tracking_band": 0.1,
        "torque_limit": (100.0, 200.0, 50.5),
        "initial_q": (-0.4, 0.2, 0.0),
        "initial_qd": (0.1, 0.0, -0.1),
        "record_every": 2,
    }
    # The robot would change every per-joint value's count too: tests/test_app_robots.py.
    assert set(every) == {p.name for p in PARAMETERS} - {"robot"}
    base = sims.preset("paper_case_1")
    config = base.with_values(every)
    assert len(differences(config, base)) == len(PARAMETERS) - 1
    query = query_of(config, "paper_case_1")
    assert "antsmc.g0=25.9" in query and "torque_limit=100,200,50.5" in query
    assert parse_query(query).config == config


def test_a_preset_link_is_its_name_and_none_reads_back_as_none():
    assert query_of(sims.preset("paper_case_2")) == "preset=paper_case_2"
    printed = sims.preset("paper_case_1_as_printed")
    assert query_of(printed) == "preset=paper_case_1_as_printed"
    tied = parse_query("preset=paper_case_1_as_printed&antsmc.beta=none").config
    assert tied.antsmc.beta is None and tied == sims.preset("paper_case_1")
    assert query_of(tied) == "preset=paper_case_1"


def test_the_readable_example_reads_as_it_says():
    link = parse_query("?preset=paper_case_1&antsmc.g0=25.9&case=sat")
    assert link.preset == "paper_case_1"
    assert link.config == sims.preset("paper_case_1").with_values(
        {"antsmc.g0": 25.9, "case": "sat"}
    )
    assert parse_query("initial_q=0.1").config.initial_q == (0.1, 0.1, 0.1)  # as --set
    assert parse_query("antsmc.g0=2.5e%2B1").config.antsmc.g0 == 25.0  # %-encoded "+"
    assert parse_query("antsmc.g0=2.5e+1").config.antsmc.g0 == 25.0  # a "+" typed by hand


@pytest.mark.parametrize(
    "query, says",
    [
        ("antsmc.g0=-1", "antsmc.g0: must be in (0, 1000], got -1.0"),
        ("antsmc.g0=fast", "antsmc.g0: must be in (0, 1000], got 'fast'"),
        ("antsmc.gamma=1", "antsmc.gamma: must be in (0, 1), got 1.0"),
        ("duration=300", "duration: must be at most 200 s in the dashboard, got 300"),
        ("dt=1e-5", "dt: duration / dt = 2,000,000 steps exceeds the dashboard's limit"),
        ("window_start=30", "window_start: must be below the horizon duration = 20 s"),
        ("preset=paper", "preset: must be one of paper_case_1, paper_case_2"),
        ("antsmc.gg=1", "antsmc.gg: unknown parameter"),
        ("ntsmc.q=4", "ntsmc.q: must be odd, got 4"),
        ("ntsmc.q=2.5", "ntsmc.q: must be an integer in [1, 99], got '2.5'"),
        ("initial_q=1,2", "initial_q: must have 3 values"),
        ("digital=maybe", "digital: must be true or false, got 'maybe'"),
        ("case=tanh", "case: must be one of sign, sat, got 'tanh'"),
        ("antsmc.eta=", "antsmc.eta: must be in (0, 1000], got ''"),
        ("case=sat&case=sign", "case: is given twice in the link"),
    ],
)
def test_a_bad_link_names_the_parameter_and_its_range(query, says):
    with pytest.raises(LinkError) as caught:
        parse_query(query)
    assert says in str(caught.value)
    assert caught.value.parameter == says.split(":")[0]


def test_every_bad_parameter_of_a_link_is_named_at_once():
    with pytest.raises(LinkError) as caught:
        parse_query("antsmc.g0=0&case=tanh&smc.c=2")
    assert [p.parameter for p in caught.value.problems] == ["antsmc.g0", "case"]
    assert str(caught.value).count(":") == 2


def test_an_overlong_link_is_refused():
    with pytest.raises(LinkError, match=f"link: is .* more than the {MAX_QUERY_CHARS:,}"):
        parse_query("antsmc.g0=1" + "0" * MAX_QUERY_CHARS)


def test_a_tab_opens_the_default_settings_with_the_reason_when_its_link_is_bad():
    default = sims.preset("paper_case_1")
    link, error = open_link("http://127.0.0.1:8080/?antsmc.g0=-1", "paper_case_1")
    assert link.config == default and "antsmc.g0: must be in (0, 1000]" in str(error)
    for quiet in (None, "http://127.0.0.1:8080/", "http://h:1/?darkMode=&websocket=ws://h:2"):
        assert open_link(quiet, "paper_case_1") == (Link("paper_case_1", default), None)
    opened, error = open_link("http://h:1/?darkMode&preset=paper_case_2&eps=0.2#x", "paper_case_1")
    assert error is None and opened.preset == "paper_case_2" and opened.config.eps == 0.2


def test_the_query_of_a_pasted_link_and_what_viser_keeps():
    assert (
        query_part("http://h:8080/?preset=paper_case_2&eps=0.2#top")
        == "preset=paper_case_2&eps=0.2"
    )
    assert query_part("?eps=0.2") == "eps=0.2" and query_part("eps=0.2") == "eps=0.2"
    assert query_part("http://h:8080/") == "" and query_part("") == ""
    assert (
        viser_query("darkMode=&preset=paper_case_2&websocket=ws://h:1&eps=1")
        == "darkMode=&websocket=ws://h:1"
    )


@given(st.floats(allow_nan=False, allow_infinity=False), st.integers(0, 7))
def test_a_number_is_written_as_the_widget_shows_it_and_close(x, decimals):
    text = format_value(x, decimals)
    y = float(text)
    assert "+" not in text and round(y, decimals) == round(x, decimals)
    assert abs(y - x) <= CLOSE * abs(x)
    assert len(text) <= max(len(format_value(x)), 11)  # never longer; 5 digits at most


def test_a_number_the_widget_shows_coarsely_keeps_five_digits():
    assert format_value(25.938470123456789, 1) == "25.938"  # the slider shows 25.9
    assert format_value(0.0012345678, 1) == "0.0012346"  # the slider shows 0.0
    assert format_value(25.900000000000002, 1) == "25.9"  # a slider's sum of steps
    assert format_value(25.900000000000002) == "25.900000000000002"  # no widget: exact


views = st.builds(
    View,
    quantity=st.sampled_from(tuple(QUANTITIES)),
    log_error=st.booleans(),
    presenter=st.booleans(),
    time_range=st.one_of(
        st.none(),
        st.tuples(st.integers(0, 1000), st.integers(1, 1000)).map(
            lambda t: (t[0] / 10, (t[0] + t[1]) / 10)
        ),
    ),
)


@given(views)
def test_a_view_survives_its_link(view):
    query = query_of(sims.preset("paper_case_2"), view=view)
    assert SAFE_QUERY.match(query), query
    assert parse_query(query).config == sims.preset("paper_case_2")
    opened = parse_view(query)
    assert opened.problems == ()
    assert View(**{**View().__dict__, **opened.changes}) == view


def test_a_view_link_reads_as_it_says_and_the_default_view_writes_nothing():
    assert view_query(View()) == ""
    assert set(PLOT_NAMES) == {"angle", "error", "torque", "sliding", "gain"}
    opened = parse_view(
        "preset=paper_case_2&view.plot=Error&view.log=true&view.presenter=true&view.span=0,0.5"
    )
    assert opened.changes == {
        "quantity": "Error",
        "log_error": True,
        "presenter": True,
        "time_range": (0.0, 0.5),
    }


@pytest.mark.parametrize(
    "query, says",
    [
        (
            "view.plot=speed",
            "view.plot: must be one of angle, error, torque, sliding, gain, got 'speed'",
        ),
        ("view.log=yes", "view.log: must be true or false, got 'yes'"),
        ("view.span=5,2", "view.span: must be START,END in s with 0 <= START < END, got '5,2'"),
        ("view.span=1,nan", "view.span: must be START,END in s"),
        ("view.span=1", "view.span: must be START,END in s"),
        ("view.zoom=2", "view.zoom: unknown view key (known: view.plot, view.log"),
        ("view.log=true&view.log=false", "view.log: is given twice in the link"),
        ("view.arms=grid", "view.arms: must be one of one, side, got 'grid'"),
        ("view.magnify=5", "view.magnify: must be one of 1, 10, 100, 1000, got '5'"),
        ("view.magnify=1e3", "view.magnify: must be one of 1, 10, 100, 1000, got '1e3'"),
        ("view.arms=side&view.arms=one", "view.arms: is given twice in the link"),
    ],
)
def test_a_bad_view_key_is_skipped_with_its_reason_and_the_settings_still_apply(query, says):
    opened = parse_view(f"preset=paper_case_2&eps=0.2&view.presenter=true&{query}")
    (problem,) = opened.problems
    assert problem.startswith(says)
    assert opened.changes.get("presenter") is True  # the good keys still apply
    link, error = open_link(f"http://h:1/?preset=paper_case_2&eps=0.2&{query}", "paper_case_1")
    assert error is None and link.config == sims.preset("paper_case_2").with_values({"eps": 0.2})


arms_views = st.builds(
    ArmsView,
    layout=st.sampled_from((ONE_ARM, SIDE_BY_SIDE)),
    magnification=st.sampled_from(MAGNIFICATIONS),
)


@given(views, arms_views)
def test_the_compare_arms_view_survives_its_link(view, arms):
    query = query_of(sims.preset("paper_case_1"), view=view, arms=arms)
    assert SAFE_QUERY.match(query), query
    opened = parse_view(query)
    assert opened.problems == ()
    assert ArmsView(**{**ArmsView().__dict__, **opened.arms}) == arms
    assert View(**{**View().__dict__, **opened.changes}) == view


def test_the_arms_keys_read_as_they_say_and_an_old_link_asks_for_one_arm():
    assert (
        query_of(sims.preset("paper_case_1"), arms=ArmsView(SIDE_BY_SIDE, 1000))
        == "preset=paper_case_1&view.arms=side&view.magnify=1000"
    )
    assert query_of(sims.preset("paper_case_1"), arms=ArmsView()) == "preset=paper_case_1"
    assert parse_view("view.arms=Side&view.magnify=10").arms == {
        "layout": SIDE_BY_SIDE,
        "magnification": 10,
    }
    old = parse_view("preset=paper_case_2&view.plot=error&view.log=true")  # before the arms
    assert old.arms == {} and old.problems == ()


def test_the_nearest_preset_keeps_the_preferred_one_on_a_tie():
    beta = sims.preset("paper_case_1").with_values({"antsmc.beta": 0.5})  # 1 from both
    assert nearest_preset(beta) == "paper_case_1"
    assert nearest_preset(beta, "paper_case_1_as_printed") == "paper_case_1_as_printed"
    assert nearest_preset(beta, "paper_case_2") == "paper_case_1"  # not a nearest one
    assert nearest_preset(sims.preset("paper_case_2"), "paper_case_1") == "paper_case_2"


def test_a_link_of_only_view_keys_opens_the_default_settings():
    link, error = open_link("http://h:1/?view.plot=torque", "paper_case_1")
    assert error is None and link == Link("paper_case_1", sims.preset("paper_case_1"))


# A session on a fake client (tests/fakes.py), whose scripts are recorded.

SHORT = "duration=1&window_start=0.2"  # a quick first run


class ScriptedClient(FakeClient):
    """A FakeClient that records the source of each script sent to the tab."""

    def __init__(self, server):
        super().__init__(server)
        self._websock_connection = self  # where `app.sharing.page_link` queues its scripts

    def queue_message(self, message) -> None:
        self.scripts.append(message.source)


def address_scripts(client: ScriptedClient) -> list[str]:
    """The scripts that rewrote the tab's address bar."""
    return [script for script in client.scripts if "history.replaceState" in script]


@pytest.fixture
def session_at(server):
    from app.session import Session

    executor = ThreadPoolExecutor(max_workers=4)
    opened = []

    def open_session(url: str | None):
        client = ScriptedClient(server)
        session = Session(client, executor, autoplay=False, page_url=url)
        opened.append(session)
        assert session.worker.wait_idle(120.0)  # the first run in a process loads the kernel
        return session, client

    yield open_session
    for session in opened:
        session.close()
    executor.shutdown(wait=True)
    server.gui.reset()


def test_a_session_opened_at_a_link_runs_its_settings_first(session_at):
    url = f"http://127.0.0.1:8080/?preset=paper_case_2&antsmc.g0=25.9&{SHORT}&darkMode="
    session, client = session_at(url)
    expected = sims.preset("paper_case_2").with_values(
        {"antsmc.g0": 25.9, "duration": 1.0, "window_start": 0.2}
    )
    assert session.config == expected and session.runs_shown == 1
    assert session.results["antsmc"].config == expected
    assert session.controls.read("antsmc.g0") == 25.9
    assert session.files.preset.label == "Preset (modified)"
    assert session.link.query == query_of(expected) and not client.notifications

    # A change rewrites the address bar once, with the new settings and viser's darkMode.
    session.controls.handle("antsmc.g0").value = 30.0
    deadline = time.monotonic() + 5.0
    while not address_scripts(client) and time.monotonic() < deadline:
        time.sleep(0.05)
    (script,) = address_scripts(client)
    assert f"?{query_of(session.config)}&darkMode=" in script and "antsmc.g0=30&" in script


def test_a_session_opened_at_a_bad_link_runs_the_defaults_and_says_why(session_at):
    session, client = session_at(f"http://127.0.0.1:8080/?antsmc.g0=0&{SHORT}")
    assert session.config == sims.preset("paper_case_1")
    ((title, body, color),) = client.notifications
    assert (title, color) == ("Invalid link", "red")
    assert body.startswith("antsmc.g0: must be in (0, 1000], got 0.0")


def wait_for_link(session, timeout_s: float = 5.0) -> None:
    """Until the link has caught up with the widgets (its refresh on the clock ran)."""
    deadline = time.monotonic() + timeout_s
    while session.link._refresh_due and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not session.link._refresh_due


def test_a_tuning_front_point_gives_a_short_link_to_the_same_widget_values(session_at):
    session, _ = session_at(f"http://127.0.0.1:8080/?{SHORT}")
    base = session.config
    # Gains as NSGA-II draws them: every digit a float has.
    gains = {
        name: base.get(name) * (1 + 0.0123456789123 * (k + 1))
        for k, name in enumerate(
            (
                "antsmc.g0",
                "antsmc.g1",
                "antsmc.g2",
                "antsmc.g3",
                "antsmc.gamma",
                "antsmc.upsilon",
                "antsmc.kappa",
                "antsmc.eta",
            )
        )
    }
    point = Point("antsmc", gains, (1e-3, 5.0), 7)
    tuning = session.tuning
    tuning._choices = {point.label: point}
    tuning.choice.options = (NO_CHOICE, point.label)
    tuning.choice.value = point.label  # as the browser chooses it: loaded and rerun
    assert session.worker.wait_idle(120.0)
    assert all(session.config.get(name) == value for name, value in gains.items())
    wait_for_link(session)

    query = session.link.query
    written = dict(item.split("=") for item in query.split("&"))
    linked = parse_query(query).config
    for name, value in gains.items():
        decimals = widget_decimals(session.controls, name)
        assert decimals is not None
        shown = f"{value:.{decimals}f}".rstrip("0").rstrip(".")  # what the widget shows
        # No longer than the widget's text (or five digits: "-1.2345e-05"), not a float's 17.
        assert len(written[name]) <= max(len(shown), 11), (name, written[name], shown)
        assert round(linked.get(name), decimals) == round(session.controls.read(name), decimals)
        assert linked.get(name) == pytest.approx(value, rel=CLOSE)
    assert session.link._html.content.count(html.escape(query)) == 2  # button and text


def test_a_session_opened_with_view_keys_shows_that_view_and_its_link_carries_it(session_at):
    session, client = session_at(
        f"http://127.0.0.1:8080/?{SHORT}&view.plot=error&view.log=true"
        "&view.presenter=true&view.span=0.2,1"
    )
    assert session.view == View(
        quantity="Error", log_error=True, presenter=True, time_range=(0.2, 1.0)
    )
    assert session.view_controls.log_box.value
    assert session.presenter.checkbox.value and session.presenter.on
    assert not client.notifications
    wait_for_link(session)
    assert parse_view(session.link.query).changes == {
        "quantity": "Error",
        "log_error": True,
        "presenter": True,
        "time_range": (0.2, 1.0),
    }
    session.view_controls.set_view(quantity="Torque", time_range=None)  # as the Plot buttons do
    wait_for_link(session)
    assert parse_view(session.link.query).changes == {
        "quantity": "Torque",
        "log_error": True,
        "presenter": True,
    }
    assert address_scripts(client)[-1].count("view.") == 3
    assert "&view.plot=torque&view.log=true&view.presenter=true" in address_scripts(client)[-1]


def test_a_session_opened_with_a_bad_view_key_says_so_and_keeps_the_rest(session_at):
    session, client = session_at(
        f"http://127.0.0.1:8080/?{SHORT}&eps=0.2&view.plot=speed&view.log=true"
    )
    assert session.config.eps == 0.2 and session.view.log_error
    assert session.view.quantity == View().quantity
    ((title, body, color),) = client.notifications
    assert (title, color) == ("Link: view keys skipped", "yellow")
    assert body.startswith("view.plot: must be one of angle, error")


def test_a_session_opened_with_the_arms_keys_shows_them_and_its_link_follows_them(session_at):
    session, client = session_at(f"http://127.0.0.1:8080/?{SHORT}&view.arms=side&view.magnify=1000")
    assert not client.notifications
    assert session.arm_view.layout.value == LAYOUT_TITLES[SIDE_BY_SIDE]
    assert session.arm_view.magnification.value == "x1000"
    assert (session.scene.layout, session.scene.magnification) == (SIDE_BY_SIDE, 1000.0)
    wait_for_link(session)
    assert parse_view(session.link.query).arms == {"layout": SIDE_BY_SIDE, "magnification": 1000}
    session.arm_view.layout.value = LAYOUT_TITLES[ONE_ARM]  # as the browser chooses it
    wait_for_link(session)
    assert session.link.query.endswith("&view.magnify=1000")
    assert "view.arms" not in session.link.query
    assert "view.magnify=1000" in address_scripts(client)[-1]


def test_a_session_opened_at_an_old_link_shows_one_arm_unmagnified(session_at):
    session, client = session_at(f"http://127.0.0.1:8080/?{SHORT}&view.plot=error")
    assert session.arm_view.arms == ArmsView() and session.scene.layout == ONE_ARM
    assert not client.notifications and "view.arms" not in session.link.query


def test_the_preset_box_says_the_nearest_preset_as_the_link_does(session_at):
    session, _ = session_at(f"http://127.0.0.1:8080/?{SHORT}")
    files = session.files

    def box() -> tuple[str, str]:
        return files.preset.value, files.preset.label

    case_2 = sims.PRESET_TITLES["paper_case_2"]
    assert session.apply_config(session.config.with_values({"case": "sat"}))  # a Show button
    assert box() == (case_2, "Preset (modified)")  # Case 2 but for SHORT's two settings
    assert session.link.query.startswith("preset=paper_case_2&")
    session.controls.handle("case").value = "sign (Case 1)"  # as the browser switches it
    assert session.config.case == "sign"
    assert box() == (sims.PRESET_TITLES["paper_case_1"], "Preset (modified)")
    assert session.link.query.startswith("preset=paper_case_1&")

    # Chosen in the box, a preset applies (and reads unmodified); on a tie the box keeps it.
    files.preset.value = sims.PRESET_TITLES["paper_case_1_as_printed"]
    assert session.config == sims.preset("paper_case_1_as_printed")
    assert box() == (sims.PRESET_TITLES["paper_case_1_as_printed"], "Preset")
    session.controls.handle("antsmc.beta").value = 0.5  # 1 from Case 1 too
    assert box() == (sims.PRESET_TITLES["paper_case_1_as_printed"], "Preset (modified)")
    assert session.link.query == "preset=paper_case_1_as_printed&antsmc.beta=0.5"
    assert session.worker.wait_idle(120.0)


def test_a_tab_opened_at_a_link_starts_its_preset_box_at_the_preset_it_names(session_at):
    session, _ = session_at(
        f"http://127.0.0.1:8080/?preset=paper_case_1_as_printed&antsmc.beta=0.5&{SHORT}"
    )
    assert session.files.preset.value == sims.PRESET_TITLES["paper_case_1_as_printed"]
    assert session.link.query.startswith("preset=paper_case_1_as_printed&antsmc.beta=0.5&")
    session_2, _ = session_at(f"http://127.0.0.1:8080/?preset=paper_case_1&case=sat&{SHORT}")
    assert session_2.files.preset.value == sims.PRESET_TITLES["paper_case_2"]


def test_a_burst_of_changes_rewrites_the_address_bar_once_with_the_last_settings():
    from types import SimpleNamespace

    from app.sharing.page_link import ADDRESS_UPDATE_S, PageLink

    jobs, scripts = [], []
    gui = SimpleNamespace(add_html=lambda content: SimpleNamespace(content=content))
    client = SimpleNamespace(
        _websock_connection=SimpleNamespace(
            queue_message=lambda message: scripts.append(message.source)
        )
    )
    base = sims.preset("paper_case_1")
    link = PageLink(
        gui,
        client,
        base,
        call_later=lambda delay, job: jobs.append((delay, job)),
        page_url="http://h:1/?preset=paper_case_1",
    )
    for g0 in range(1, 101):
        link.show(base.with_values({"antsmc.g0": float(g0)}))
    assert [delay for delay, _ in jobs] == [ADDRESS_UPDATE_S]
    assert 'id="copy-link"' in link._html.content and "antsmc.g0=100" in link._html.content
    jobs.pop()[1]()
    (script,) = scripts
    assert '"?preset=paper_case_1&antsmc.g0=100"' in script
    link.show(base)
    link.close()
    jobs.pop()[1]()
    assert len(scripts) == 1  # nothing is sent to a closed tab


# The browser.

LINKED = {
    "case": "sat",
    "antsmc.g0": 25.9,
    "antsmc.beta": 0.5,
    "ntsmc.q": 5,
    "ntsmc.l": 7,
    "trajectory.kind": "point_to_point",
    "trajectory.goal": (0.1, -0.2, 0.3),
    "digital": True,
    "torque_limit": (150.0, 250.0, 90.0),
}


@pytest.fixture(scope="module")
def dashboard():
    """The tabs' dashboard, its arm paused: these tests are about settings and links, and a
    playing arm costs Chromium's software WebGL ~1.7 cores (`tests/chromium.py`), which the
    suite's other tests then wait for."""
    from app.server import Dashboard

    instance = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    yield instance
    instance.close()


@pytest.fixture(scope="module")
def browser():
    with chromium_browser() as chromium:
        context = chromium.new_context(viewport={"width": 1600, "height": 1000})
        context.grant_permissions(["clipboard-read", "clipboard-write"])
        yield context


def open_tab(context, dashboard, query: str):
    """A page opened at `?query`, once its first runs are shown; with its session."""
    known = set(dashboard.sessions)
    page = context.new_page()
    page.goto(f"http://127.0.0.1:{dashboard.port}/?{query}")
    page.wait_for_function(
        "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1", timeout=WAIT_MS
    )
    return page, new_session(dashboard, known)


def new_session(dashboard, before: set[int]):
    deadline = time.monotonic() + WAIT_MS / 1000
    while time.monotonic() < deadline:
        built = {i for i, s in dashboard.sessions.items() if s is not None} - before
        if built:
            return dashboard.sessions[max(built)]
        time.sleep(0.05)
    raise AssertionError("no session was created for the tab")


def shown(session, name: str):
    return session.controls.read(name)


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_a_link_opens_its_settings_copies_them_and_follows_them(dashboard, browser):
    expected = sims.preset("paper_case_2").with_values(LINKED)
    query = query_of(expected, "paper_case_1") + "&darkMode"
    page, session = open_tab(browser, dashboard, query)
    assert session.config == expected
    assert session.results["antsmc"].config == expected  # the very first run is the link's
    for name, value in LINKED.items():
        assert shown(session, name) == value, name
    assert session.controls.handle("case").value == "sat (Case 2)"
    # The page shows it: g0's field holds 25.9, the preset box says which preset.
    page.wait_for_function(
        "Array.from(document.querySelectorAll('input')).some(i => i.value === '25.9')",
        timeout=WAIT_MS,
    )
    assert session.files.preset.value == sims.PRESET_TITLES["paper_case_2"]
    assert session.files.preset.label == "Preset (modified)"
    page.screenshot(path=OUTPUT / "links_opened.png")

    page.locator("#copy-link").click()  # a real click: the clipboard wants a gesture
    page.wait_for_function(
        "document.querySelector('#copy-link').textContent === 'Link copied'", timeout=WAIT_MS
    )
    copied = page.evaluate("navigator.clipboard.readText()")
    assert copied == f"http://127.0.0.1:{dashboard.port}/?{query_of(expected)}"
    assert parse_query(query_part(copied)).config == expected

    # A change: the address bar follows (keeping viser's darkMode), and a reload keeps it.
    session.controls.handle("antsmc.g0").value = 30.0
    assert session.config.antsmc.g0 == 30.0
    page.wait_for_function("location.search.includes('antsmc.g0=30&')", timeout=WAIT_MS)
    address = page.evaluate("location.href")
    assert "darkMode" in address and parse_query(query_part(address)).config == session.config
    assert page.inner_text("#page-link") == "?" + query_of(session.config)
    page.screenshot(path=OUTPUT / "links_changed.png")
    kept = session.config
    before = set(dashboard.sessions)
    page.reload()
    page.wait_for_function(
        "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1", timeout=WAIT_MS
    )
    reloaded = new_session(dashboard, before)
    assert reloaded.config == kept and shown(reloaded, "antsmc.g0") == 30.0
    page.close()


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_a_bad_link_opens_the_default_settings_and_says_what_was_wrong(dashboard, browser):
    page, session = open_tab(browser, dashboard, "antsmc.g0=-1&case=tanh")
    assert session.config == sims.preset("paper_case_1")
    note = page.locator(".mantine-Notification-root", has_text="Invalid link")
    note.wait_for(timeout=WAIT_MS)
    text = note.inner_text()
    assert "antsmc.g0: must be in (0, 1000], got -1.0" in text
    assert "case: must be one of sign, sat, got 'tanh'" in text
    assert math.isclose(shown(session, "antsmc.g0"), 15.0)
    page.screenshot(path=OUTPUT / "links_invalid.png")
    page.close()


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_copy_link_falls_back_where_the_clipboard_api_is_missing(dashboard, browser):
    """Plain http from another machine is no secure context: no `navigator.clipboard`."""
    context = browser.browser.new_context(viewport={"width": 1600, "height": 1000})
    context.grant_permissions(["clipboard-read", "clipboard-write"])
    reader = context.new_page()
    reader.goto(f"http://127.0.0.1:{dashboard.port}/?preset=paper_case_2")
    reader.evaluate("navigator.clipboard.writeText('nothing yet')")
    context.add_init_script("delete Navigator.prototype.clipboard")
    page, session = open_tab(context, dashboard, "preset=paper_case_2&eps=0.25")
    assert page.evaluate("navigator.clipboard === undefined")
    page.locator("#copy-link").click()
    page.wait_for_function(
        "document.querySelector('#copy-link').textContent === 'Link copied'", timeout=WAIT_MS
    )
    assert (
        reader.evaluate("navigator.clipboard.readText()")
        == f"http://127.0.0.1:{dashboard.port}/?preset=paper_case_2&eps=0.25"
    )
    context.close()


# The README's lesson ("A lesson, step by step"), in the browser: its view in a link.

SHOTS = OUTPUT / "links_lesson"
LESSON_CLAIM = "c1-proposed-error-order"  # "... on the order of 10^-6 rad"


def press(page, handle) -> None:
    """A click on a viser button of the page (dispatched: a plain click would wait for
    the busy page, software WebGL, to hold still)."""
    page.locator(f'[id="{handle._impl.uuid}"]').dispatch_event("click")


def choose(page, box: str, option: str) -> None:
    click(page, page.get_by_role("combobox", name=box, exact=True))
    click(page, page.get_by_role("option", name=option, exact=True))


def show_claim(page, session, claim_id: str) -> None:
    """The Paper tab's Show button of a claim, pressed on the page, then the Plots tab."""
    page.get_by_role("tab", name="Paper").click(force=True)
    press(page, session.paper._buttons[claim_id])
    page.wait_for_function(
        "document.querySelector('#paper-shown')?.textContent.includes('Case')", timeout=WAIT_MS
    )
    page.get_by_role("tab", name="Plots").click(force=True)


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_lessons_view_comes_back_from_its_link_in_another_tab(dashboard, browser):
    SHOTS.mkdir(parents=True, exist_ok=True)
    context = browser.browser.new_context(viewport={"width": 1280, "height": 720})
    page, session = open_tab(context, dashboard, "")
    # 1. Presenter mode; 2. a Show button of the Paper tab, then the Plots tab.
    page.get_by_text("Presenter mode", exact=True).click(force=True)
    wait_until(lambda: session.presenter.on, "presenter mode")
    show_claim(page, session, LESSON_CLAIM)
    wait_until(
        lambda: session.view.log_error and session.view.time_range is not None, "the claim's view"
    )
    # 3. The arms side by side, the error x1000.
    click(page, page.get_by_text("Compare arms", exact=True))
    choose(page, "Arms", LAYOUT_TITLES[SIDE_BY_SIDE])
    choose(page, "Error magnified", "x1000")
    wait_until(lambda: session.scene.magnification == 1000.0, "the arms x1000")
    # 4. A gain, typed in its field (applied on Enter).
    field = page.locator(f'[id="{session.controls.handle("antsmc.g0")._impl.uuid}"]')
    field.locator("xpath=..").locator("input[type=text]").fill("25")
    page.keyboard.press("Enter")
    wait_until(lambda: session.config.antsmc.g0 == 25.0, "g0 = 25")
    page.wait_for_function(
        "document.querySelector('#page-link').textContent.includes('antsmc.g0=25')", timeout=WAIT_MS
    )
    page.screenshot(path=SHOTS / "teacher_1280x720.png")
    # 5. The link, handed out: a student's tab opens the same settings and view.
    link = page.inner_text("#page-link")
    assert "view.arms=side" in link and "view.magnify=1000" in link
    student, opened = open_tab(context, dashboard, query_part(link))
    assert opened.config == session.config
    assert opened.view == session.view
    assert opened.view.presenter and opened.presenter.on
    assert opened.arm_view.arms == ArmsView(SIDE_BY_SIDE, 1000) == session.arm_view.arms
    wait_until(
        lambda: opened.scene.layout == SIDE_BY_SIDE and opened.scene.magnification == 1000.0,
        "the student's arms",
    )
    click(student, student.get_by_text("Compare arms", exact=True))
    assert (
        student.get_by_role("combobox", name="Arms", exact=True).input_value()
        == LAYOUT_TITLES[SIDE_BY_SIDE]
    )
    assert (
        student.get_by_role("combobox", name="Error magnified", exact=True).input_value() == "x1000"
    )
    student.screenshot(path=SHOTS / "student_1280x720.png")
    context.close()


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_preset_box_says_case_2_after_a_case_2_show_button_as_the_link_does(dashboard, browser):
    SHOTS.mkdir(parents=True, exist_ok=True)
    page, session = open_tab(browser, dashboard, "")
    box = page.get_by_role("combobox", name=re.compile(r"^Preset( \(modified\))?$"))

    def says(preset: str) -> bool:  # the box shows the preset, unmodified
        return (
            box.input_value() == sims.PRESET_TITLES[preset]
            and page.get_by_text(re.compile(r"^Preset( \(modified\))?$")).inner_text() == "Preset"
        )

    assert says("paper_case_1")
    show_claim(page, session, "c2-proposed-error-order")
    wait_until(lambda: session.config.case == "sat", "Case 2")
    page.wait_for_function(
        "document.querySelector('#page-link').textContent.startsWith('?preset=paper_case_2&view.')",
        timeout=WAIT_MS,
    )
    wait_until(lambda: says("paper_case_2"), "the preset box at Case 2")
    page.screenshot(path=SHOTS / "preset_case_2_1600x1000.png")
    # The case switched back by hand: the box follows, unmodified.
    choose(page, "Switching function", "sign (Case 1)")
    wait_until(lambda: session.config.case == "sign", "Case 1")
    wait_until(lambda: says("paper_case_1"), "the preset box at Case 1")
    assert page.inner_text("#page-link").startswith("?preset=paper_case_1&view.")
    page.close()
