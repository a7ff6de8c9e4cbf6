"""The dashboard on every robot (issue 25): `python -m app --robot` offers the robots a tab
may choose, the Robot choice reruns with the new robot's defaults, the widgets, charts,
teach sliders and the drawn arm follow its joints, and a link carries a built-in robot
and refuses a file. The forward kinematics the scene draws tool paths with
(`sims.robots.kinematics`) is checked against the PUMA560's DH model and the planar arm's
closed form; the browser test serves two robots at once and screenshots each at
1280x720 in Presenter mode and at 1600x1000 (test-output/)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from chromium import OUTPUT, WAIT_MS, chromium_browser, wait_until
from fakes import IDLE_TIMEOUT, fake_tab

from app.__main__ import make_parser, offered_robots
from app.sharing import links
from app.sharing.links import LinkError, parse_query, preset_on, query_of
from app.views import plots
from app.views.joint_poses import joint_map
from app.views.plots import joint_pages
from app.views.staging import PUMA_STAGING, is_puma, staging
from app.widgets.controls import joint_parts
from sims import CONTROLLERS, SimulationConfig, robots, simulate
from sims.cli.command import EXIT_INVALID, run_command
from sims.robots.kinematics import tool_positions
from sims.robots.puma560 import parameters as puma560

FROM_FILES = "robots from files load only from the command line"


# --- Forward kinematics -------------------------------------------------------------------


def test_the_puma560_tool_is_its_dh_flange_on_three_and_six_joints():
    q = np.random.default_rng(0).uniform(-3.0, 3.0, size=(50, 3))
    flange = puma560.tool_positions(q)
    # Two chains of 4x4 products against the DH table's: rounding only.
    np.testing.assert_allclose(tool_positions(robots.get("puma560"), q), flange, atol=1e-12)
    six = np.column_stack([q, np.zeros_like(q)])  # the wrist at zero, as the 3-DOF arm's
    np.testing.assert_allclose(tool_positions(robots.get("puma560_6dof"), six), flange, atol=1e-12)


def test_the_planar_arm_s_tip_is_its_closed_form():
    q = np.random.default_rng(1).uniform(-3.0, 3.0, size=(50, 2))
    # planar2.urdf: the shoulder 2 m up, links of 1 m and 0.8 m turning up from +x about -y.
    x = np.cos(q[:, 0]) + 0.8 * np.cos(q.sum(axis=1))
    z = 2.0 + np.sin(q[:, 0]) + 0.8 * np.sin(q.sum(axis=1))
    expected = np.column_stack([x, np.zeros_like(x), z])
    np.testing.assert_allclose(tool_positions(robots.get("planar2"), q), expected, atol=1e-12)


def test_the_drawn_joints_follow_q_and_the_others_stand_at_their_locked_angles():
    # A URDF with movable joints a, b, c of which the robot actuates a and c, b locked.
    robot = SimpleNamespace(name="arm", joints=("a", "c"), locked={"b": 0.3})
    joints = joint_map(["a", "b", "c"], robot)
    q = np.array([[1.0, 2.0], [-1.0, -2.0]])
    np.testing.assert_array_equal(joints.drawn(q), [[1.0, 0.3, 2.0], [-1.0, 0.3, -2.0]])
    np.testing.assert_array_equal(joints.joint_angles(joints.drawn(q)), q)
    with pytest.raises(ValueError, match="not movable joints"):
        joint_map(["a", "b"], robot)


# --- The command line ---------------------------------------------------------------------


def test_the_paper_s_error_orders_are_drawn_on_the_puma560_s_log_error_chart_only():
    view = plots.View(quantity="Error", log_error=True)
    for name, drawn in (("puma560", True), ("planar2", False)):
        config = SimulationConfig.for_robot(name, duration=5.5, window_start=5.0)
        results = {law: simulate(config.with_values({"controller": law})) for law in CONTROLLERS}
        _, series = plots.chart_data(results, [], view, 0)
        labels = [s["label"] for s in series if s.get("label", "").startswith("paper:")]
        assert bool(labels) == drawn, (name, labels)


def test_robot_flags_name_the_robots_a_tab_may_choose(capsys):
    args = make_parser().parse_args(["--robot", "planar2", "--robot", "puma560_6dof"])
    assert offered_robots(args.robot) == ("planar2", "puma560_6dof")
    assert offered_robots(["planar2", "planar2"]) == ("planar2",)
    assert offered_robots([]) == robots.NAMES
    assert run_command(make_parser(), ["--robot", "nope"]) == EXIT_INVALID
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--robot" in error and "nope" in error


def test_a_bad_robot_file_stops_the_start_with_one_line(tmp_path, capsys):
    bad = tmp_path / "arm.urdf"
    bad.write_text('<robot name="arm"/>')
    assert run_command(make_parser(), ["--robot", str(bad)]) == EXIT_INVALID
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith("error: robot:")


# --- Links --------------------------------------------------------------------------------


def test_a_link_of_the_planar_arm_round_trips_with_two_values_per_joint_setting():
    config = preset_on("paper_case_2", "planar2").with_values({"initial_q": (0.5, 1.0)})
    query = query_of(config)
    assert query.startswith("preset=paper_case_2&robot=planar2&")
    assert "initial_q=0.5,1&" in query + "&"
    opened = parse_query(query)
    assert opened.config == config and opened.preset == "paper_case_2"
    # Without changes, the preset on the robot is the whole link.
    assert query_of(preset_on("paper_case_1", "puma560_6dof")) == (
        "preset=paper_case_1&robot=puma560_6dof"
    )


def test_a_link_without_a_robot_opens_the_puma560():
    link = parse_query("preset=paper_case_1&antsmc.g0=25.9")
    assert link.config.robot == robots.DEFAULT and link.config.dof == 3
    with pytest.raises(LinkError, match="puma560.*not offered"):
        parse_query("preset=paper_case_1&antsmc.g0=25.9", offered=("planar2",))


def test_per_joint_values_in_a_link_have_the_robot_s_count():
    with pytest.raises(LinkError, match=r"initial_q: must have 2 values"):
        parse_query("preset=paper_case_1&robot=planar2&initial_q=1,2,3")


def test_a_link_naming_a_robot_file_is_refused_without_reading_it(tmp_path):
    missing = tmp_path / "arm.urdf"  # no such file: refused before anything reads it
    with pytest.raises(LinkError, match=FROM_FILES) as refused:
        parse_query(f"preset=paper_case_1&robot={missing}")
    assert str(refused.value).count("\n") == 0 and "cannot read" not in str(refused.value)
    opened, error = links.open_link(f"http://x/?robot={missing}", "paper_case_1")
    assert opened.config.robot == robots.DEFAULT and FROM_FILES in str(error)


def test_a_link_may_name_a_robot_file_the_dashboard_was_started_with(tmp_path):
    for name in ("planar2.urdf", "planar2.toml"):
        shutil.copy(robots.ASSETS / "planar2" / name, tmp_path / name)
    (path,) = offered_robots([str(tmp_path / "planar2.urdf")])
    config = preset_on("paper_case_1", path)
    query = query_of(config)
    assert parse_query(query, offered=(path,)).config == config
    with pytest.raises(LinkError, match=FROM_FILES):
        parse_query(query)  # a dashboard not started with it


# --- A tab switching robots (no browser) --------------------------------------------------


def choose_robot(tab, name: str) -> None:
    """Pick a robot in the tab's Robot dropdown (its callback reruns) and wait for the run."""
    field = tab.robot_choice
    field.input.value = field._labels[name]
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    assert tab.results is not None and next(iter(tab.results.values())).config.robot == name


def drawn_tool(frames) -> np.ndarray:
    """The tool as the scene draws it: the URDF's joint frames chained (a serial chain, in
    joint-map order, ending at the tool link)."""
    pose = np.eye(4)
    for handle in frames.handles:
        step = np.eye(4)
        step[:3, :3] = viser.transforms.SO3(np.asarray(handle.wxyz)).as_matrix()
        step[:3, 3] = handle.position
        pose = pose @ step
    return pose[:3, 3]


def test_a_tab_switches_robots_and_everything_follows_its_joints(server):
    with fake_tab(server, autoplay=False) as tab:
        for name in ("planar2", "puma560_6dof", "puma560"):
            choose_robot(tab, name)
            robot = robots.get(name)
            n = robot.dof
            assert tab.config == preset_on("paper_case_1", name)  # the robot's defaults
            assert {r.q.shape[1] for r in tab.results.values()} == {n}
            assert all(len(r.metrics.max_abs_error) == n for r in tab.results.values())
            assert len(tab.charts.handles) == n
            field = tab.controls.fields["initial_q"]
            assert field.read() == tuple(robot.initial_q)
            assert len(field.handles) == len(joint_parts(n))
            assert len(tab.arm_view.sliders) == n
            assert tab.scene.robot is robot and tab.scene.arm.map.dof == n
            assert tab.presenter.joints.options[1:-1] == tuple(f"joint {j + 1}" for j in range(n))
            expected = "" if name == robots.DEFAULT else f"&robot={name}"
            assert tab.link.query == f"preset=paper_case_1{expected}"
            # Posed right: the drawn tool where the kinematics put it, the locked joints at
            # their angles.
            q = robot.initial_q + 0.3
            tab.arm_view.teaching.value = True
            tab.scene.teach(q)
            np.testing.assert_allclose(
                drawn_tool(tab.scene.arm), tool_positions(robot, q[None])[0], atol=1e-9
            )
            tab.arm_view.teaching.value = False
        assert tab.charts.handles[0].height == 175  # the PUMA560's look again


def test_presenter_mode_pages_six_joints_three_at_a_time(server):
    assert [list(page) for page in joint_pages(6)] == [[0, 1, 2], [3, 4, 5]]
    assert [len(page) for page in joint_pages(7)] == [3, 2, 2]
    with fake_tab(server, autoplay=False) as tab:
        choose_robot(tab, "puma560_6dof")
        tab.presenter.apply(True)
        assert [h.visible for h in tab.charts.handles] == [True] * 3 + [False] * 3
        tab.presenter.page.value = "Joints 4–6"  # its callback shows those
        assert [h.visible for h in tab.charts.handles] == [False] * 3 + [True] * 3
        assert [h.axes[0]["label"] for h in tab.charts.handles[3:]] == [None, None, "t (s)"]
        tab.presenter.joints.value = "joint 5"
        assert "max |e₅|" in tab.presenter._metrics.content
        choose_robot(tab, "planar2")  # fewer joints: one page, the joint choice reset
        assert [h.visible for h in tab.charts.handles] == [True, True]
        assert not tab.presenter.page.visible
        assert tab.presenter.joints.value == "worst joint"


def test_the_paper_tab_says_it_is_the_puma560_s(server):
    # (The Robustness tab's bands run on every robot: tests/test_bands_robots.py.)
    with fake_tab(server, autoplay=False) as tab:
        choose_robot(tab, "planar2")
        assert tab.wait_idle(IDLE_TIMEOUT)
        assert "PUMA560" in tab.paper._status.content
        assert all('data-verdict="waiting"' in card.content for card in tab.paper._cards.values())


def test_tuning_tunes_the_planar_arm(server):
    with fake_tab(server, autoplay=False) as tab:
        choose_robot(tab, "planar2")
        assert tab.apply_config(tab.config.with_values({"duration": 1.0, "window_start": 0.5}))
        assert tab.worker.wait_idle(IDLE_TIMEOUT)
        tab.tuning.controller.value = "Proposed ANTSMC"
        tab.tuning.trials.value = 8
        tab.tuning.start()
        assert tab.tuning.wait_idle(IDLE_TIMEOUT)
        assert "done" in tab.tuning._status.content, tab.tuning._status.content
        assert tab.tuning.fronts().get("antsmc")


def test_an_uploaded_config_naming_a_robot_file_is_refused(server, tmp_path):
    with fake_tab(server, autoplay=False) as tab:
        content = json.dumps({"robot": str(tmp_path / "arm.urdf")}).encode()
        tab.files.load_config(SimpleNamespace(name="c.json", content=content))
        title, body, color = tab.client.notifications[-1]
        assert color == "red" and FROM_FILES in body
        assert tab.config.robot == robots.DEFAULT


# --- In the browser -----------------------------------------------------------------------


def charts_box(page) -> dict:
    """The boxes of the charts shown and the window's height (px)."""
    return page.evaluate(
        """() => ({
            charts: [...document.querySelectorAll('.uplot')]
                .filter(c => c.getBoundingClientRect().height > 0)
                .map(c => c.getBoundingClientRect().bottom),
            height: window.innerHeight})"""
    )


def shown_charts(page, count: int) -> dict:
    """`charts_box` once the page shows `count` charts."""
    deadline = time.monotonic() + WAIT_MS / 1000
    while len((boxes := charts_box(page))["charts"]) != count:
        assert time.monotonic() < deadline, f"timed out waiting for {count} charts: {boxes}"
        time.sleep(0.05)
    return boxes


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_dashboard_serves_the_robots_of_its_command_line():
    from app.server import Dashboard

    args = make_parser().parse_args(["--robot", "planar2", "--robot", "puma560_6dof"])
    offered = offered_robots(args.robot)
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, robots=offered)
    try:
        with chromium_browser() as browser:
            for width, height, presenter in ((1600, 1000, False), (1280, 720, True)):
                page = browser.new_page(viewport={"width": width, "height": height})
                query = "?view.presenter=true" if presenter else ""
                page.goto(f"http://127.0.0.1:{dashboard.port}/{query}")
                page.wait_for_function(
                    "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1",
                    timeout=WAIT_MS,
                    polling="raf",
                )
                (session,) = [s for s in dashboard.sessions.values() if s is not None]
                assert session.worker.wait_idle(WAIT_MS / 1000)
                assert session.config.robot == "planar2"  # the first offered
                assert session.robot_choice.input.options == (
                    "Two-link planar arm",
                    "PUMA560 (6-DOF)",
                )
                for name in offered:
                    if name != session.config.robot:
                        choose_robot(session, name)
                    n = robots.get(name).dof
                    boxes = shown_charts(page, 3 if presenter and n > 3 else n)
                    if presenter:  # every chart shown fits the window
                        assert max(boxes["charts"]) <= boxes["height"], (name, boxes)
                    time.sleep(2.0)  # the arm plays a little
                    page.screenshot(path=OUTPUT / f"robots_{name}_{width}x{height}.png")
                page.close()
                wait_until(lambda: not dashboard.sessions, "the tab closed")
    finally:
        dashboard.close()


def test_the_puma560s_urdf_is_known_by_any_path_to_it():
    assert [is_puma(robots.get(name)) for name in ("puma560", "puma560_6dof", "planar2")] == [
        True, True, False
    ]  # fmt: skip
    puma = robots.get("puma560")
    roundabout = puma.urdf.parent / ".." / puma.urdf.parent.name / puma.urdf.name
    assert roundabout != puma.urdf
    assert staging(dataclasses.replace(puma, urdf=roundabout)) is PUMA_STAGING
