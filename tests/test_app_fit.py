"""Presenter mode at 1280x720 (issue 15, bug 3): every plot view of the lesson fits the
window with the three arms side by side at x1000, a run history overlay and the Monte
Carlo bands on: each chart, its one-line title and its legend inside the viewport, no
legend row wrapping out of it, one legend entry per overlay's controller and per band;
and the 3D view shows the three arms, each arm's whole playback and its label inside the
canvas with the labels apart; so do five arms (every controller of the table chosen) at
1280x720 in presenter mode and at 1600x1000. Headless Chromium; screenshots of each view
in test-output/."""

from __future__ import annotations

import time

import numpy as np
import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page, wait_until

from app.panels.robustness import view_key
from app.views.plots import View, chart_title
from app.views.scene import SIDE_BY_SIDE, side_camera
from app.views.teach import LAYOUT_TITLES
from sims import CONTROLLERS
from sims.controllers import ALL_CONTROLLERS
from sims.robots.puma560.parameters import tool_positions

WIDTH, HEIGHT = 1280, 720
# viser's labels (viser/client/src/label): 12 CSS px text in this font stack, padded by
# 0.2 of a line (taken as 1.2 em) in both directions.
LABEL_FONT = (
    '12px -apple-system, BlinkMacSystemFont, "Segoe UI", "Roboto", '
    '"Helvetica Neue", Arial, sans-serif'
)
LABEL_LINE_PX = 1.2 * 12
LABEL_PAD_PX = 0.2 * LABEL_LINE_PX
SHOULDER_M = 0.7  # m: the shoulder's height over the arm's base
# The arm's pedestal and shoulder, the part that never moves: a box around them (m).
PEDESTAL_CORNERS = np.array(
    [(x, y, z) for x in (-0.15, 0.15) for y in (-0.15, 0.15) for z in (0.0, SHOULDER_M)]
)
MIN_PEDESTAL_SHARE = 0.06  # of the canvas height: an arm seen, not a speck
VIEWS = {
    "angle": ("Angle", False),
    "error": ("Error", False),
    "log_error": ("Error", True),
    "torque": ("Torque", False),
    "sliding": ("Sliding s", False),
    "gain": ("Gain Ψ̂", False),
}


def runs_shown(page) -> int:
    return int(page.evaluate("Number(document.querySelector('#sim-status')?.dataset.runs)"))


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
@pytest.mark.parametrize("width, height, presenter", [(1280, 720, True), (1600, 1000, False)])
def test_five_arms_and_their_labels_fit_the_3d_view(width, height, presenter):
    # Before the tests of `lesson`: Playwright's sync API runs one browser at a time, and
    # the module's fixture keeps its own open until the module ends.
    with dashboard_page(width=width, height=height) as (page, session, _):
        if presenter:
            page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]').dispatch_event("click")
            wait_until(lambda: session.view.presenter, "presenter mode")
            page.wait_for_function("!!document.querySelector('#presenter-style')", timeout=WAIT_MS)
        session.set_controllers(ALL_CONTROLLERS)
        assert session.worker.wait_idle(WAIT_MS / 1000)
        session.arm_view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
        session.arm_view.magnification.value = "x1000"
        assert_arms_fit(
            page,
            session,
            ALL_CONTROLLERS,
            f"fit_five_arms_{width}x{height}{'_presenter' if presenter else ''}.png",
        )


@pytest.fixture(scope="module")
def lesson():
    """Presenter mode on at 1280x720, three arms side by side at x1000, the first run
    overlaid on a second, and the bands of 10 plants."""
    with dashboard_page(width=WIDTH, height=HEIGHT) as (page, session, _):
        page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]').dispatch_event("click")
        wait_until(lambda: session.view.presenter, "presenter mode")
        session.arm_view.layout.value = LAYOUT_TITLES[SIDE_BY_SIDE]
        session.arm_view.magnification.value = "x1000"
        session.history.history.transient_s = 0.0  # the test changes g₀ faster than a user
        session.history.show_current()
        assert session.apply_config(session.config.with_values({"antsmc.g0": 25.0}))
        wait_until(lambda: runs_shown(page) >= 2, "the second run")
        assert session.worker.wait_idle(WAIT_MS / 1000)
        session.robustness.plants.value = 10
        session.robustness.enabled.value = True
        time.sleep(0.05)
        assert session.robustness.wait_idle(WAIT_MS / 1000)
        yield page, session


def show_view(page, session, quantity: str, log_error: bool) -> View:
    """Show a plot view and wait until the page's three chart titles are its titles."""
    session.view_controls.set_view(quantity=quantity, log_error=log_error)
    view = session.view
    titles = [chart_title(view, joint) for joint in range(3)]
    page.wait_for_function(
        """titles => JSON.stringify([...document.querySelectorAll('.uplot .u-title')]
                                    .map(t => t.textContent)) === JSON.stringify(titles)""",
        arg=titles,
        timeout=WAIT_MS,
        polling="raf",
    )
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return view


LAYOUT_JS = """() => {
    const box = e => { const r = e.getBoundingClientRect();
                       return [r.left, r.top, r.right, r.bottom]; };
    const shown = e => getComputedStyle(e).display !== 'none';
    return {
        charts: [...document.querySelectorAll('.uplot')].map(box),
        titles: [...document.querySelectorAll('.uplot .u-title')].map(
            t => [t.scrollWidth, t.clientWidth, t.getBoundingClientRect().height]),
        legends: [...document.querySelectorAll('.uplot .u-legend')].filter(
            l => l.getBoundingClientRect().height > 0).map(l => ({
                box: box(l),
                rows: [...l.querySelectorAll('.u-series')].filter(shown).map(
                    r => r.textContent.trim())})),
        scrolled: [scrollX, scrollY],
    };
}"""


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
@pytest.mark.parametrize("name", VIEWS)
def test_every_plot_view_fits_1280x720_in_presenter_mode(lesson, name):
    page, session = lesson
    view = show_view(page, session, *VIEWS[name])
    found = page.evaluate(LAYOUT_JS)
    OUTPUT.mkdir(exist_ok=True)
    page.screenshot(path=OUTPUT / f"fit_presenter_{name}.png")
    assert found["scrolled"] == [0, 0]
    assert len(found["charts"]) == 3 and len(found["legends"]) == 1, found
    legend = found["legends"][0]
    for left, top, right, bottom in [*found["charts"], legend["box"]]:
        assert 0 <= left < right <= WIDTH and 0 <= top < bottom <= HEIGHT, found
    title_px = found["titles"][0][2]
    for scroll_width, client_width, height in found["titles"]:
        assert scroll_width <= client_width, found  # the whole title shows...
        assert height == title_px  # ...on one line, as the first's
    rows = legend["rows"]
    overlay = session.history.history.entries[0].name
    # The overlay's lines one entry each, as the current run's (issue 22, point 6).
    current = [row for row in rows if row in {name.upper() for name in CONTROLLERS}]
    assert current and [row for row in rows if overlay in row] == [
        f"{overlay} · {row}" for row in current
    ], rows
    assert sum(row.endswith(" p5-p95") for row in rows) == (3 if view_key(view) else 0), rows
    assert not any(row.endswith((" p5", " worst")) for row in rows), rows


def project(points: np.ndarray, camera, width: float, height: float) -> np.ndarray:
    """Pixel positions (N, 2) in a canvas of these CSS px of world points (N, 3), as
    three.js's perspective camera at the client's reported pose draws them."""
    position, look_at = np.asarray(camera.position), np.asarray(camera.look_at)
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(forward, camera.up_direction)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    offset = points - position
    depth = offset @ forward
    assert np.all(depth > 0), "behind the camera"
    half_height = np.tan(camera.fov / 2)  # fov: vertical, rad
    half_width = half_height * width / height
    x = width / 2 * (1 + (offset @ right) / depth / half_width)
    y = height / 2 * (1 - (offset @ up) / depth / half_height)
    return np.column_stack([x, y])


def assert_arms_fit(page, session, names: tuple[str, ...], screenshot: str) -> None:
    """Every arm of `names` side by side, each one's whole playback and its label, inside
    the 3D canvas as the client's camera draws them, the labels apart."""
    scene = session.scene
    wait_until(
        lambda: all(
            name in scene.side
            and scene.side[name].root.visible
            and scene.side[name].label.text.endswith("error x1000")
            for name in names
        ),
        "the arms and their labels",
    )
    assert scene.side_names == names
    camera = session.client.camera
    wait_until(
        lambda: np.allclose(camera.position, side_camera(len(names), camera.fov)[0], atol=1e-3),
        "the client at the side-by-side camera",
    )
    # viser's own notice of software WebGL covers the far end of the row: closed for the
    # screenshot (the projection below does not depend on it).
    page.evaluate("""() => { for (const n of document.querySelectorAll('[role=alert]'))
        if (n.textContent.includes('WebGL')) n.querySelector('button')?.click(); }""")
    page.wait_for_timeout(1000)  # the arms' meshes drawn, the panels at their widths
    OUTPUT.mkdir(exist_ok=True)
    page.screenshot(path=OUTPUT / screenshot)
    canvas = page.evaluate("""() => { const c = [...document.querySelectorAll('canvas')]
        .find(c => !c.closest('.uplot')); const r = c.getBoundingClientRect();
        return [r.left, r.top, r.width, r.height]; }""")
    _, _, width, height = canvas
    labels, pedestals = [], []
    for name in names:
        side = scene.side[name]
        base = np.asarray(side.root.position)
        # Every pose the arm takes in the playback: its flange, its base and shoulder.
        flange = tool_positions(side.track.angles[:, :3]) + base
        drawn = project(np.vstack([flange, base, base + (0, 0, SHOULDER_M)]), camera, width, height)
        assert drawn[:, 0].min() >= 0 and drawn[:, 0].max() <= width, (name, canvas)
        assert drawn[:, 1].min() >= 0 and drawn[:, 1].max() <= height, (name, canvas)
        pedestal = project(base + PEDESTAL_CORNERS, camera, width, height)
        pedestals.append((*pedestal.min(axis=0), *pedestal.max(axis=0)))
        text_px = page.evaluate(
            """([font, text]) => { const c = document.createElement(
            'canvas').getContext('2d'); c.font = font; return c.measureText(text).width; }""",
            [LABEL_FONT, side.label.text],
        )
        ((x, y),) = project((base + side.label.position)[None, :], camera, width, height)
        half = (text_px + LABEL_PAD_PX) / 2
        tall = LABEL_LINE_PX + LABEL_PAD_PX
        top = y - tall if side.label.anchor.startswith("bottom") else y
        labels.append((x - half, top, x + half, top + tall))
    for left, top, right, bottom in labels:
        assert 0 <= left < right <= width and 0 <= top < bottom <= height, (labels, canvas)
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            assert apart(a, b), ("labels overlap", labels)
        for pedestal in pedestals:
            assert apart(a, pedestal), ("a label lies on an arm", labels, pedestals)
    # Each arm seen about the same size, none tiny: a row going away from the camera drew
    # the far arms' pedestals at a third of the near one's height.
    heights = [bottom - top for _, top, _, bottom in pedestals]
    assert min(heights) >= 0.8 * max(heights), heights
    assert min(heights) >= MIN_PEDESTAL_SHARE * height, (heights, canvas)


def apart(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Whether two boxes (left, top, right, bottom) do not overlap."""
    return a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_three_arms_and_their_labels_fit_the_3d_view_in_presenter_mode(lesson):
    page, session = lesson
    assert_arms_fit(page, session, CONTROLLERS, "fit_presenter_three_arms.png")
