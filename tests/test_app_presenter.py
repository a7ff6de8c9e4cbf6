"""A projector: widget labels that say what a control is in words beside its symbol, a
settle time that says why it is missing, and a presenter mode whose larger text still
fits the three joints' charts and the metrics table in a 1280x720 window."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page
from fakes import IDLE_TIMEOUT, fake_tab

import sims
from app.views.plots import PRESENTER_AXIS_FONTS, QUANTITIES, JointCharts, View, chart_axes
from app.views.presenter import PRESENTER_CHART_HEIGHTS, PRESENTER_PLOT_PANEL_WIDTH, PresenterMode
from app.views.summary import EVERY_JOINT, JOINT_CHOICES, WORST_JOINT, metrics_html, settle_reason
from app.widgets.controls import ParameterControls
from sims import PARAMETERS, simulate_all
from sims.controllers import ALL_CONTROLLERS
from sims.metrics import SETTLE_TOLERANCE
from sims.presets import paper_case_1

WIDGET_LABEL_CHARACTERS = 16  # what the control panel's label column shows on one line


@pytest.fixture
def gui(server):
    yield server.gui
    server.gui.reset()


def test_every_symbol_has_words_beside_it_on_its_widget():
    with_symbol = [p for p in PARAMETERS if p.symbol]
    assert len(with_symbol) > 20
    for p in with_symbol:
        symbol, _, words = p.widget_label.partition(" ")
        assert symbol == p.symbol, p.name
        assert sum(c.isalpha() for c in words) >= 4, p.name  # a word, not another symbol
        assert len(p.widget_label) <= WIDGET_LABEL_CHARACTERS, p.widget_label
    assert sims.parameters.parameter("antsmc.upsilon").widget_label == "Υ surface gain"
    assert sims.parameters.parameter("mismatch.payload").widget_label == "Payload at the flange"


def test_the_widgets_show_the_symbol_and_its_words(gui):
    controls = ParameterControls(gui, sims.SimulationConfig(), lambda name: None)
    assert controls.handle("antsmc.upsilon").label == "Υ surface gain"
    assert controls.handle("antsmc.g0").label == "g₀ frac. error"
    for name, field in controls.fields.items():
        if name != "antsmc.beta":
            assert field.input.label == field.parameter.widget_label, name


def test_the_tied_beta_says_tied_once_and_its_box_shows_the_step_digits(gui):
    config = sims.SimulationConfig()
    assert config.antsmc.beta is None  # tied to gamma, Eq. (7)
    controls = ParameterControls(gui, config, lambda name: None)
    field = controls.fields["antsmc.beta"]
    assert field.none_box.label == "β: tied to γ"
    assert field.input.label == "β rate exp."  # no value, no second "tied to γ"
    assert field.input.value == pytest.approx(config.antsmc.effective_beta)
    assert field.input.precision == 3  # "0.333" fits the box; "0.3333333" was cut
    free = config.with_values({"antsmc.beta": 0.6})
    controls.show(free)
    assert field.input.label == "β rate exp., free"
    assert not field.input.disabled and field.input.value == 0.6


@pytest.fixture(scope="module")
def short_runs():
    """One second of paper Case 1: nobody has settled below the tolerance yet."""
    return simulate_all(paper_case_1().with_values({"duration": 1.0, "window_start": 0.5}))


def test_a_missing_settle_time_says_why_with_the_metrics_tolerance(short_runs):
    unsettled = [r for r in short_runs.values() if r.metrics.settle_time is None]
    assert unsettled, "a second is too short to settle"
    for result in unsettled:
        last_error = np.max(np.abs(result.tracking_error[-1]))
        assert last_error >= SETTLE_TOLERANCE  # what "never" means in sims.metrics
    text, reason = settle_reason(unsettled[0])
    assert text == "never < 1e-3 rad" and SETTLE_TOLERANCE == 1e-3
    assert "t = 1 s" in reason
    table = metrics_html(short_runs)
    assert table.count('class="settle-reason"') == len(unsettled)
    assert "never &lt; 1e-3 rad" in table


def test_a_diverged_run_has_no_settle_time_because_it_diverged(short_runs):
    run = short_runs["smc"]
    diverged = dataclasses.replace(
        run,
        status="diverged",
        diverged_at=0.42,
        metrics=dataclasses.replace(run.metrics, settle_time=None),
    )
    assert settle_reason(diverged) == ("diverged", "diverged at t = 0.42 s: no settle time")


def test_a_settled_run_shows_its_settle_time():
    runs = simulate_all(paper_case_1().with_values({"duration": 3.0, "window_start": 2.0}))
    settled = runs["antsmc"].metrics.settle_time
    assert settled is not None and settled < 3.0
    assert f">{settled:.3g}</td>" in metrics_html(runs)


def test_presenter_axes_carry_larger_fonts_and_room():
    normal, presenter = chart_axes(View(), 1, None), chart_axes(View(presenter=True), 1, None)
    assert "font" not in normal[1]
    assert presenter[1]["font"] == PRESENTER_AXIS_FONTS["font"]
    assert presenter[1]["size"] > normal[1]["size"]


def test_presenter_mode_switches_on_and_back(gui):
    charts = JointCharts(gui)
    panel = gui.add_panel()
    metrics = gui.add_html("<table id='metrics-table'></table>")
    shown: list[bool] = []
    mode = PresenterMode(
        gui,
        charts=charts,
        plot_panel=panel,
        plot_panel_width=620,
        metrics=metrics,
        results=lambda: None,
        set_presenter=shown.append,
        lock=threading.RLock(),
    )
    mode.checkbox.value = True  # as the tab's checkbox does (callbacks run on assignment)
    assert mode.on and shown == [True]
    assert tuple(h.height for h in charts.handles) == PRESENTER_CHART_HEIGHTS
    assert [h.legend["show"] for h in charts.handles] == [True, False, False]
    assert not metrics.visible and mode._metrics.visible
    assert mode._metrics.content == metrics.content
    metrics.content = "<table id='metrics-table'><tr><td>new</td></tr></table>"
    mode.metrics_changed()
    assert "new" in mode._metrics.content
    mode.checkbox.value = False
    assert not mode.on and shown == [True, False]
    assert all(h.height == 175 for h in charts.handles) and metrics.visible


# The browser check: the dashboard in headless Chromium (tests/chromium.py).


@pytest.fixture(scope="module")
def page_1280x720():
    """A 1280x720 tab on a fresh dashboard, once its first runs are shown; its session."""
    with dashboard_page(width=1280, height=720) as (page, session, _):
        yield page, session


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_presenter_mode_fits_the_charts_and_metrics_in_1280x720(page_1280x720):
    page, session = page_1280x720
    box = page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]')
    box.dispatch_event("click")  # a click would wait for the busy 3D page to hold still
    page.wait_for_function(
        """heights => !!document.querySelector('#presenter-style')
            && !!document.querySelector('#metrics-table')
            && JSON.stringify([...document.querySelectorAll('.uplot canvas')]
                              .map(c => c.clientHeight)) === JSON.stringify(heights)""",
        arg=list(PRESENTER_CHART_HEIGHTS),
        timeout=WAIT_MS,
        polling="raf",
    )
    found = page.evaluate("""() => {
        const box = e => { const r = e.getBoundingClientRect();
                           return [r.left, r.top, r.right, r.bottom]; };
        const font = s => parseFloat(getComputedStyle(document.querySelector(s)).fontSize);
        return {charts: [...document.querySelectorAll('.uplot')].map(box),
                metrics: box(document.querySelector('#metrics-table')),
                scrolled: [scrollX, scrollY],
                fonts: [font('.uplot .u-title'), font('#metrics-table'), font('#sim-status')]};
    }""")
    OUTPUT.mkdir(exist_ok=True)
    page.screenshot(path=OUTPUT / "presenter_1280x720.png")
    assert found["scrolled"] == [0, 0]
    assert len(found["charts"]) == 3
    for left, top, right, bottom in [*found["charts"], found["metrics"]]:
        assert 0 <= left < right <= 1280 and 0 <= top < bottom <= 720, found
    assert found["fonts"] == [17, 15, 17], found  # normal: 14, 12 and 13.6 px
    assert session.view.presenter
    assert all(h.axes[1]["font"] == PRESENTER_AXIS_FONTS["font"] for h in session.charts.handles)

    box.dispatch_event("click")  # and back: the normal charts, the metrics under them
    page.wait_for_function(
        """() => !document.querySelector('#presenter-style')
            && [...document.querySelectorAll('.uplot canvas')].every(c => c.clientHeight == 175)
            && document.querySelector('#metrics-table')?.getBoundingClientRect().left < 620""",
        timeout=WAIT_MS,
        polling="raf",
    )
    assert not session.view.presenter


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
@pytest.mark.parametrize(
    "controllers, joints, font",
    [
        (ALL_CONTROLLERS[:4], WORST_JOINT, 15),
        (ALL_CONTROLLERS, WORST_JOINT, 14),
        (ALL_CONTROLLERS, "joint 3", 14),
        (ALL_CONTROLLERS, EVERY_JOINT, 12),
    ],
)
def test_with_four_or_five_controllers_the_presenter_metrics_are_legible_in_their_panel(
    page_1280x720, controllers, joints, font
):
    # Five controllers' every-joint table took 11.5 px to keep to its panel: type nobody
    # reads from the back of a room. One joint's table (the worst by default) keeps 14 px.
    page, session = page_1280x720
    paper_three = session.controllers
    session.set_controllers(controllers)
    box = page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]')
    box.dispatch_event("click")
    try:
        wait_for(lambda: session.presenter.on, "presenter mode")
        session.presenter.joints.value = joints
        page.wait_for_function(
            """([n, heights, width, joints]) => !!document.querySelector('#presenter-style')
                && document.querySelector('#metrics-table')?.classList.contains(joints)
                && document.querySelectorAll('#metrics-table tr:first-child th').length == n
                && JSON.stringify([...document.querySelectorAll('.uplot canvas')]
                                  .map(c => c.clientHeight)) === JSON.stringify(heights)
                && [...document.querySelectorAll('.uplot')].every(
                    c => c.getBoundingClientRect().right <= width)""",
            arg=[
                len(controllers) + 1,
                list(PRESENTER_CHART_HEIGHTS),
                PRESENTER_PLOT_PANEL_WIDTH,
                joints.replace(" ", "-"),
            ],
            timeout=WAIT_MS,
            polling="raf",
        )  # the charts laid out for Presenter mode
        found = page.evaluate("""() => {
            const table = document.querySelector('#metrics-table');
            const r = table.getBoundingClientRect(), block = table.closest('.metrics-block');
            return {box: [r.left, r.top, r.right, r.bottom], scrolled: [scrollX, scrollY],
                    overflow: block.scrollWidth - block.clientWidth,
                    // the block's right padding: where the panel's scrollbar lies over it
                    margin: block.getBoundingClientRect().right - r.right,
                    font: parseFloat(getComputedStyle(table).fontSize),
                    rows: table.querySelectorAll('tr').length,
                    wrapped: [...table.querySelectorAll('td.number')].filter(c => {
                        const text = document.createRange();
                        text.selectNodeContents(c);
                        return text.getClientRects().length > 1; }).length};
        }""")
        OUTPUT.mkdir(exist_ok=True)
        page.screenshot(
            path=OUTPUT / f"presenter_1280x720_{len(controllers)}_{joints.replace(' ', '_')}.png"
        )
        left, top, right, bottom = found["box"]
        assert found["scrolled"] == [0, 0] and found["overflow"] <= 0, found
        assert found["margin"] >= 12, found  # the numbers clear of the scrollbar
        assert 0 <= left < right <= 1280 and 0 <= top < bottom <= 720, found
        assert found["font"] == font and found["wrapped"] == 0, found  # a number on one line
        every = joints == EVERY_JOINT
        table = metrics_html(session.results, joints=joints, compact=True)
        assert found["rows"] == table.count("<tr>")
        assert (found["rows"] > 10) == every, found  # one row per metric unless every joint
    finally:
        session.presenter.joints.value = WORST_JOINT
        box.dispatch_event("click")
        session.set_controllers(paper_three)


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_five_controllers_with_an_overlay_fit_the_plots_tab_beside_a_wide_3d_view(page_1280x720):
    # The 3D view was 312 px wide, and with five controllers' view checkboxes and an
    # overlay's legend the third chart, its time axis label with it, ran past 720 px.
    page, session = page_1280x720
    paper_three = session.controllers
    session.history.history.transient_s = 0.0  # every run is kept, however fast
    session.set_controllers(ALL_CONTROLLERS)
    assert session.worker.wait_idle(WAIT_MS / 1000)
    first = session.history.history.latest
    assert session.apply_config(session.config.with_values({"antsmc.g0": 25.0}))
    assert session.worker.wait_idle(WAIT_MS / 1000)
    session.history.run.value = first.name
    session.history.shown.value = True
    box = page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]')
    box.dispatch_event("click")
    try:
        wait_for(lambda: session.presenter.on, "presenter mode")
        session.view_controls.set_view(quantity="Error", log_error=True)
        page.wait_for_function(
            """([heights, label]) => !!document.querySelector('#presenter-style')
                && [...document.querySelectorAll('.uplot .u-legend')].some(
                    l => l.textContent.includes(label))
                && JSON.stringify([...document.querySelectorAll('.uplot canvas')]
                                  .map(c => c.clientHeight)) === JSON.stringify(heights)""",
            arg=[list(PRESENTER_CHART_HEIGHTS), first.name],
            timeout=WAIT_MS,
            polling="raf",
        )
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        found = page.evaluate("""() => {
            const scene = [...document.querySelectorAll('canvas')].find(c => !c.closest('.uplot'));
            return {charts: [...document.querySelectorAll('.uplot')].map(c => {
                        const r = c.getBoundingClientRect(); return [r.top, r.bottom]; }),
                    scene: scene.getBoundingClientRect().width,
                    scrolled: [scrollX, scrollY],
                    panel: document.querySelector('.uplot').closest(
                        '[style*="overflow"], .mantine-ScrollArea-viewport')?.scrollTop ?? 0};
        }""")
        OUTPUT.mkdir(exist_ok=True)
        page.screenshot(path=OUTPUT / "presenter_1280x720_five_overlay.png")
        assert found["scrolled"] == [0, 0] and found["panel"] == 0, found
        assert len(found["charts"]) == 3, found
        assert all(0 <= top < bottom <= 720 for top, bottom in found["charts"]), found
        assert found["scene"] >= 360, found  # was 312
    finally:
        box.dispatch_event("click")
        session.history.shown.value = False
        session.set_controllers(paper_three)


def wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_MS / 1000
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_the_worst_joint_s_metrics_are_the_largest_of_the_three(short_runs):
    run = short_runs["smc"]
    worst = metrics_html({"smc": run}, joints=WORST_JOINT, compact=True)
    second = metrics_html({"smc": run}, joints="joint 2", compact=True)
    assert "max |e| (rad)" in worst and "max |e₁|" not in worst
    assert "max |e₂| (rad)" in second and "max |e₁|" not in second
    largest = max(run.metrics.max_abs_error)
    assert largest >= 0.01  # one second in: written with three digits, no exponent
    assert f">{largest:.3g}</td>" in worst
    assert f">{run.metrics.max_abs_error[1]:.3g}</td>" in second
    assert ">SMC</th>" in worst and "Conventional" not in worst  # the short names
    assert "alarms" not in worst and "alarms" in metrics_html({"smc": run})
    assert JOINT_CHOICES[0] == WORST_JOINT
    with pytest.raises(ValueError, match="joints must be one of"):
        metrics_html({"smc": run}, joints="joint 4")


def test_every_presenter_y_axis_has_two_or_three_labelled_ticks_in_its_range(server):
    # At 96 px a chart's y axis often carried one label ("0"): uPlot spaces ticks at
    # least 30 px apart on 54 px of axis.
    with fake_tab(server, threads=5, autoplay=False) as session:
        assert session.apply_config(
            session.config.with_values({"duration": 2.0, "window_start": 0.5})
        )
        session.set_controllers(ALL_CONTROLLERS)
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        session.presenter.apply(True)
        for quantity in QUANTITIES:
            for log_error in (False, True) if quantity == "Error" else (False,):
                session.view_controls.set_view(quantity=quantity, log_error=log_error)
                for joint, handle in enumerate(session.charts.handles):
                    where = (quantity, log_error, joint)
                    y_axis, (low, high) = handle.axes[1], handle.scales["y"]["range"]
                    ticks, labels = y_axis.get("splits", []), y_axis.get("values", [])
                    assert 2 <= len(ticks) <= 3 and len(labels) == len(ticks), where
                    assert all(low <= t <= high for t in ticks), (where, ticks, low, high)
                    assert len(set(labels)) == len(labels), (where, labels)
                    drawn = np.concatenate([np.asarray(d, float) for d in handle.data[1:]])
                    drawn = drawn[np.isfinite(drawn)]
                    assert low <= drawn.min() and drawn.max() <= high, where  # nothing cut
        session.presenter.apply(False)
        assert "splits" not in session.charts.handles[0].axes[1]  # uPlot's own, normally
