"""Typed values are applied whole (never a prefix), in any notation, and a refused one
leaves the value before it in force and in its box; the idle pause speaks in human units
and spares presenter mode."""

from __future__ import annotations

import time

import pytest
from chromium import dashboard_page
from fakes import IDLE_TIMEOUT, fake_tab, wait_until

from app.views.clock import Clock
from app.widgets import typed_input
from app.widgets.controls import TYPED_DECIMALS
from app.widgets.playback_controls import human_duration


@pytest.fixture(scope="module")
def session(server):
    with fake_tab(server, autoplay=False) as tab:
        yield tab


def test_the_tab_gets_the_script_that_keeps_keystrokes_in_the_box(session):
    sources = [getattr(message, "source", None) for message in session.client.scripts]
    assert typed_input.SCRIPT in sources


def test_every_float_box_keeps_the_decimals_of_a_typed_value(session):
    for name, field in session.controls.fields.items():
        tied_beta = name == "antsmc.beta" and session.config.antsmc.beta is None
        if field.parameter.kind == "float" and not tied_beta:
            assert field.input.precision == TYPED_DECIMALS, name  # g0's was 1: 1e-9 -> 0


def test_a_value_typed_past_the_slider_end_is_in_force_and_on_the_slider(session):
    box = session.controls.handle("antsmc.g0")
    assert box.max < 500.0
    box.value = 500.0
    assert session.worker.wait_idle(IDLE_TIMEOUT)
    assert session.results["antsmc"].config.antsmc.g0 == 500.0
    assert box.min <= 500.0 <= box.max <= 1000.0
    box.value = 15.0
    assert session.worker.wait_idle(IDLE_TIMEOUT)


def test_a_value_past_the_bound_is_refused_and_widens_nothing(session):
    box = session.controls.handle("antsmc.g0")
    shown_range, runs = (box.min, box.max), session.worker.runs_started
    seen = len(session.client.notifications)
    box.value = 5000.0
    wait_until(lambda: len(session.client.notifications) > seen, "no refusal")
    title, body, color = session.client.notifications[-1]
    assert body == "antsmc.g0: must be in (0, 1000], got 5000.0" and color == "red"
    assert box.value == 15.0 and session.config.antsmc.g0 == 15.0
    assert (box.min, box.max) == shown_range
    assert session.worker.runs_started == runs


def test_a_fraction_in_an_integer_box_is_refused_not_cut_to_an_integer(session):
    box = session.controls.handle("ntsmc.q")
    before, runs = session.config.ntsmc.q, session.worker.runs_started
    seen = len(session.client.notifications)
    box.value = before + 0.5
    wait_until(lambda: len(session.client.notifications) > seen, "no refusal")
    title, body, color = session.client.notifications[-1]
    assert body == f"ntsmc.q: must be an integer in [1, 99], got {before + 0.5}"
    assert color == "red"
    assert box.value == before and session.config.ntsmc.q == before
    assert session.worker.runs_started == runs


@pytest.mark.parametrize(
    ("seconds", "said"),
    [(20, "20 s"), (0.5, "0.5 s"), (300, "5 min"), (90, "1 min 30 s"), (7200, "2 h")],
)
def test_a_duration_is_said_as_people_say_it(seconds, said):
    assert human_duration(seconds) == said


def idle_tab(server, idle_s: float):
    clock = Clock(idle_pause_s=idle_s)
    return clock, fake_tab(server, autoplay=True, clock=clock)


def test_the_idle_pause_says_how_long_nobody_used_the_tab(server):
    clock, tab = idle_tab(server, 0.5)
    try:
        with tab as session:
            wait_until(lambda: not session.playback.playing, "never paused")
            wait_until(lambda: session.client.notifications, "no notice", 5.0)
            title, body, _ = session.client.notifications[-1]
            assert title == "Playback paused"
            assert body == "Nobody used this tab for 0.5 s; press Play to go on."
    finally:
        clock.close()


def test_presenter_mode_keeps_playing_past_the_idle_pause(server):
    clock, tab = idle_tab(server, 0.5)
    try:
        with tab as session:
            session.presenter.apply(True)
            session.playback_controls.set_playing(True)
            time.sleep(2.0)  # four idle pauses
            assert session.playback.playing
            assert session.client.notifications == []
            assert session.playback_controls.play.label == "❚❚ Pause"
            session.presenter.apply(False)  # a tab left alone again pauses
            wait_until(lambda: not session.playback.playing, "never paused", 5.0)
    finally:
        clock.close()


# --- In Chromium: keys typed into the real boxes -------------------------------------------


def number_box(page, session, name: str):
    """The number box of a parameter: its own input, or the one beside its slider."""
    uuid = session.controls.handle(name)._impl.uuid
    own = page.locator(f'input[id="{uuid}"]')
    if own.count():
        return own
    return (
        page.locator(f'[id="{uuid}"]')
        .locator("xpath=..")
        .locator("input.mantine-NumberInput-input")
    )


def type_into(box, text: str, then: str = "Enter") -> None:
    box.click()
    box.press("Control+A")
    box.type(text, delay=30)
    box.press(then)


@pytest.mark.browser
def test_typed_values_apply_whole_in_any_notation_in_the_browser():
    with dashboard_page(autoplay=False) as (page, session, _):
        received: dict[str, list[float]] = {}
        for name in ("antsmc.g0", "antsmc.kappa", "dt"):
            handle = session.controls.handle(name)
            handle.on_update(
                lambda _, name=name, handle=handle: received.setdefault(name, []).append(
                    handle.value
                )
            )
        notices: list[str] = []
        notify = session.notify
        session.notify = lambda title, body, **options: (
            notices.append(body),
            notify(title, body, **options),
        )
        g0 = number_box(page, session, "antsmc.g0")
        runs = session.worker.runs_started

        type_into(g0, "5000")  # beyond g0's range: refused, no prefix ran
        wait_until(lambda: notices, "no refusal")
        assert notices == ["antsmc.g0: must be in (0, 1000], got 5000.0"]
        wait_until(lambda: g0.input_value() == "15", "the box kept the refused value")
        assert session.config.antsmc.g0 == 15.0
        assert received["antsmc.g0"] == [5000.0, 15.0]  # what it got, and our revert
        assert session.worker.runs_started == runs

        for name, text, value in (
            ("antsmc.g0", "2.5e1", 25.0),
            ("antsmc.g0", "1.2345e1", 12.345),
            ("antsmc.kappa", "1e-3", 1e-3),
            ("dt", "5e-4", 5e-4),
        ):
            received.clear()
            runs = session.worker.runs_started
            if name == "dt":
                page.get_by_text("Simulation", exact=True).click()  # open its folder
            box = number_box(page, session, name)
            type_into(box, text)
            wait_until(
                lambda name=name, value=value: session.config.get(name) == value,
                f"{text} never came into force",
            )
            assert session.worker.wait_idle(IDLE_TIMEOUT)
            assert received[name] == [value], text  # one value, not its prefixes
            assert session.worker.runs_started == runs + 1, text
            assert session.results["antsmc"].config.get(name) == value
            assert float(box.input_value()) == value

        type_into(g0, "3e1", then="Tab")  # leaving the box applies it too
        wait_until(lambda: session.config.antsmc.g0 == 30.0, "the blur applied nothing")

        # An integer's box takes the fraction whole, and the server refuses it by name
        # (the box once dropped the point: "1.5" was 1, unseen).
        page.get_by_text("Disturbance and model mismatch", exact=True).click()
        seed = number_box(page, session, "mismatch.seed")
        seed_before, notices[:] = session.config.mismatch.seed, []
        type_into(seed, "1.5")
        wait_until(lambda: notices, "no refusal of 1.5 in an integer box")
        assert notices == ["mismatch.seed: must be an integer in [0, 2.14748e+09], got 1.5"]
        wait_until(lambda: seed.input_value() == str(seed_before), "the box kept 1.5")
        assert session.config.mismatch.seed == seed_before


# A busy page: the 0 ms timers run late, after the next key presses (Chrome runs input
# before timers). react-number-format puts the caret back in such a timer after each value.
# `__lateTimersFrom(t)`: how many of them, set at page time t or before, have yet to run.
LATE_TIMERS = """() => {
    const setTimeoutNow = window.setTimeout, clearTimeoutNow = window.clearTimeout;
    const pending = new Map();  // id -> when it was set
    window.setTimeout = (f, ms, ...args) => {
        if (ms) return setTimeoutNow(f, ms, ...args);
        const id = setTimeoutNow(() => { pending.delete(id); f(...args); }, 300);
        pending.set(id, performance.now());
        return id;
    };
    window.clearTimeout = (id) => { pending.delete(id); clearTimeoutNow(id); };
    window.__lateTimersFrom = (t) => [...pending.values()].filter((set) => set <= t).length;
}"""


@pytest.mark.browser
def test_a_selection_made_right_after_a_value_is_sent_is_kept_on_a_busy_page():
    # The storm's CI failure, seen in the browser's log: Ctrl+A selected "20.2", the caret
    # timer of the value sent just before collapsed the selection, the next value was typed
    # after the old one ("20.220.3"), Enter refused it and the value before stayed in force.
    with dashboard_page(autoplay=False) as (page, session, _):
        g0 = number_box(page, session, "antsmc.g0")
        page.evaluate(LATE_TIMERS)
        type_into(g0, "25.8")
        sent = page.evaluate("performance.now()")
        g0.press("Control+A")
        page.wait_for_function(f"window.__lateTimersFrom({sent}) === 0")
        assert g0.evaluate("b => [b.selectionStart, b.selectionEnd]") == [0, 4]
        g0.type("25.9", delay=30)
        g0.press("Enter")
        wait_until(lambda: session.config.antsmc.g0 == 25.9, "25.9 was typed after 25.8")
        assert g0.input_value() == "25.9"
