"""What every tab derives alike from one run is made once (`app.views.per_run`): the kept
form, the arm's poses and the tool's paths, shared read only by the tabs that show the
run, and gone with it."""

from __future__ import annotations

import gc

import numpy as np
import pytest
import viser
from viser.extras import ViserUrdf

import sims
from app.views import per_run
from app.views.scene import TRACE_POINTS, JointFrames, PoseTrack, shared_urdf, tool_path
from sims.robots.kinematics import tool_positions


class Run:
    """Stands for a result: any object that can be referred to weakly."""


def test_a_thing_is_made_once_per_run_and_key_and_goes_with_its_run():
    made: list[str] = []

    def make(what: str):
        made.append(what)
        return [what]

    run, other = Run(), Run()
    first = per_run.once(run, "a", lambda: make("a"))
    assert per_run.once(run, "a", lambda: make("again")) is first
    assert per_run.once(run, "b", lambda: make("b")) == ["b"]
    assert per_run.once(other, "a", lambda: make("other")) == ["other"]
    assert made == ["a", "b", "other"]
    assert per_run.made(run, "a") is first
    del run
    gc.collect()
    assert per_run.made(other, "a") == ["other"]
    assert per_run.made(other, "b") is None
    assert len([key for key in per_run._MADE if key[1] in ("a", "b")]) == 1  # other's


@pytest.fixture(scope="module")
def two_tabs_frames():
    server = viser.ViserServer(port=0, verbose=False)
    urdf = shared_urdf()
    arms = [ViserUrdf(server, urdf, root_node_name=f"/tab{i}/arm") for i in range(2)]
    yield [JointFrames(arm) for arm in arms]
    server.stop()


@pytest.fixture(scope="module")
def run():
    return sims.simulate(sims.SimulationConfig(duration=1.0, window_start=0.5))


def test_two_tabs_playing_one_run_share_its_track_and_paths_which_equal_their_own(
    two_tabs_frames, run
):
    first, second = two_tabs_frames
    track = PoseTrack.of(run, first, 1.0)
    assert PoseTrack.of(run, second, 1.0) is track
    own = PoseTrack(run, second, 1.0)
    for name in ("times", "angles", "arm", "ghost"):
        np.testing.assert_array_equal(getattr(track, name), getattr(own, name))
        assert not getattr(track, name).flags.writeable  # shared: read only
    magnified = PoseTrack.of(run, first, 100.0)
    assert magnified is not track
    np.testing.assert_array_equal(magnified.arm, PoseTrack(run, first, 100.0).arm)
    robot = run.config.robot_model
    path = tool_path(robot, run, "q")
    assert tool_path(robot, run, "q") is path  # the second tab's
    stride = max(1, len(run.time) // TRACE_POINTS)  # this run is finite throughout
    expected = tool_positions(robot, run.q[::stride]).astype(np.float32)
    np.testing.assert_array_equal(path, expected)  # shape included
    assert not path.flags.writeable
    assert tool_path(robot, run, "q_des") is not path
