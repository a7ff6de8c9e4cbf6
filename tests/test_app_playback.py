"""What keeps the dashboard interactive while the arm plays: precomputed poses that equal
the URDF's own kinematics, one clock with a frame budget and an idle pause, the CPU turns
that let a small run pass a heavy one, and the loop-safe message event that keeps a
tab's messages flowing (the frozen-tab bug)."""

from __future__ import annotations

import asyncio
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from viser import _messages
from viser.extras import ViserUrdf

from app.runtime.fair_share import BACKGROUND, INTERACTIVE, Turns, run_in_turns
from app.runtime.viser_compat import LoopSafeEvent, LoopSafeMessageBuffer
from app.views.clock import Clock
from app.views.scene import JointFrames, Playback, PoseTrack, shared_urdf
from bench.viser_wakeup_race import main as race

WAIT_S = 30.0


# --- Poses ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def frames():
    server = viser.ViserServer(port=0, verbose=False)
    viser_urdf = ViserUrdf(server, shared_urdf(), root_node_name="/arm")
    yield JointFrames(viser_urdf), viser_urdf
    server.stop()


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    return viser.transforms.SO3(wxyz).as_matrix()


def test_precomputed_joint_orientations_equal_the_urdf_kinematics(frames):
    joint_frames, viser_urdf = frames
    assert joint_frames.names == ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
    rng = np.random.default_rng(0)
    angles = rng.uniform(-3.0, 3.0, size=(20, 6))
    ours = joint_frames.orientations(angles)
    urdf = viser_urdf._urdf
    joints = list(viser_urdf._joint_map_values)
    for row, wxyz in zip(angles, ours, strict=True):
        urdf.update_cfg(row)
        for k, i in enumerate(joint_frames.actuated):
            expected = urdf.get_transform(joints[i].child, joints[i].parent)[:3, :3]
            # Rounding only: a quaternion product against a 4x4 matrix product.
            np.testing.assert_allclose(_rotation(wxyz[k]), expected, atol=1e-12)


def test_a_pose_track_holds_the_last_finite_pose_of_a_diverged_run(frames):
    joint_frames, _ = frames
    t = np.linspace(0.0, 2.0, 201)
    q = np.column_stack([np.sin(t), np.cos(t), t])
    q[150:] = np.nan  # diverged at t = 1.5 s
    result = SimpleNamespace(time=t, q=q, q_des=np.zeros_like(q))
    track = PoseTrack(result, joint_frames)
    assert np.all(np.isfinite(track.arm))
    rows = np.searchsorted(t, track.times)  # the sample each playback frame shows
    last = int(np.flatnonzero(rows < 150)[-1])
    held = joint_frames.orientations(np.append(q[rows[last]], np.zeros(3))[None, :])[0]
    np.testing.assert_array_equal(track.arm[last:], np.broadcast_to(held, track.arm[last:].shape))


# --- The clock -----------------------------------------------------------------------------


def test_the_frame_budget_is_shared_and_drops_under_load():
    clock = Clock(max_fps=15.0, frame_budget=60.0, loaded_fps=4.0, busy_fps=2.0)
    try:
        playback = Playback(lambda t: None)
        assert clock.fps(playback, playing=1, waiting=0) == 15.0
        assert clock.fps(playback, playing=30, waiting=0) == 2.0
        assert clock.fps(playback, playing=1, waiting=5) == 4.0
        busy = Playback(lambda t: None, busy=lambda: True)
        assert clock.fps(busy, playing=1, waiting=0) == 2.0
    finally:
        clock.close()


def test_a_playing_tab_renders_at_its_rate_and_an_idle_one_pauses():
    rendered, paused = [], threading.Event()
    clock = Clock(max_fps=20.0, idle_pause_s=0.6)
    playback = Playback(rendered.append, on_idle=paused.set)
    playback.duration, playback.playing = 100.0, True
    try:
        clock.add(playback)
        assert paused.wait(WAIT_S)
        assert not playback.playing
        # About 20 frames a second for 0.6 s; a loaded machine may draw fewer, never more.
        assert 2 <= len(rendered) <= 0.6 * 20 + 3, len(rendered)
        count = len(rendered)
        time.sleep(0.3)
        assert len(rendered) == count  # paused and nothing to redraw: no frames
    finally:
        clock.close()


def test_a_delayed_job_runs_once_after_its_delay():
    ran = []
    clock = Clock()
    try:
        asked = time.monotonic()
        clock.call_later(0.2, lambda: ran.append(time.monotonic() - asked))
        deadline = time.monotonic() + WAIT_S
        while not ran:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(0.2)
        assert len(ran) == 1 and ran[0] >= 0.2
    finally:
        clock.close()


# --- CPU turns -----------------------------------------------------------------------------


def chunked_run(chunks: int, log: list, name: str, gate: threading.Event | None = None):
    """A stand-in for sims.simulate: `chunks` chunks of 5 ms of work, checking cancel
    before each like the kernel's loop; with a `gate`, the chunks after the first wait
    for it (the run keeps its turn meanwhile)."""

    def simulate(config, progress, cancel):
        for chunk in range(chunks):
            if cancel():
                return "cancelled"
            if chunk and gate is not None:
                assert gate.wait(WAIT_S)
            time.sleep(0.005)
            log.append(name)
        return "ok"

    return simulate


def wait_until(predicate) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert time.monotonic() < deadline
        time.sleep(0.001)


def test_a_small_run_passes_a_heavy_one_after_the_heavy_ones_quantum():
    turns = Turns(1, quantum_chunks=5)
    log: list[str] = []
    with ThreadPoolExecutor(4) as pool:
        heavy = pool.submit(
            run_in_turns,
            turns,
            INTERACTIVE,
            chunked_run(200, log, "heavy"),
            None,
            None,
            lambda: False,
        )
        wait_until(lambda: len(log) >= 10)  # the heavy run is past its quantum
        small = pool.submit(
            run_in_turns,
            turns,
            INTERACTIVE,
            chunked_run(4, log, "small"),
            None,
            None,
            lambda: False,
        )
        assert small.result(WAIT_S) == "ok"
        done_at = len(log)
        assert heavy.result(WAIT_S) == "ok"
    # The small run's four chunks came right after it asked, one heavy chunk at most
    # in between (the one running when it asked).
    assert log[:done_at].count("small") == 4
    assert log[done_at - 5 : done_at].count("heavy") <= 1


def test_interactive_runs_go_before_background_work_and_runs_otherwise_queue_in_order():
    turns = Turns(1)
    log: list[str] = []
    # The first run holds the turn until both others wait: on a loaded machine it could
    # otherwise end before the background run asks, which then never waits (this test
    # hung so, polling for a waiting run).
    release = threading.Event()
    with ThreadPoolExecutor(4) as pool:
        first = pool.submit(
            run_in_turns,
            turns,
            INTERACTIVE,
            chunked_run(3, log, "first", release),
            None,
            None,
            lambda: False,
        )
        wait_until(lambda: log)
        background = pool.submit(
            run_in_turns,
            turns,
            BACKGROUND,
            chunked_run(3, log, "background"),
            None,
            None,
            lambda: False,
        )
        wait_until(lambda: turns.waiting == 1)
        second = pool.submit(
            run_in_turns,
            turns,
            INTERACTIVE,
            chunked_run(3, log, "second"),
            None,
            None,
            lambda: False,
        )
        wait_until(lambda: turns.waiting == 2)
        release.set()
        for future in (first, background, second):
            assert future.result(WAIT_S) == "ok"
    assert log == ["first"] * 3 + ["second"] * 3 + ["background"] * 3


def test_a_run_cancelled_while_waiting_for_its_turn_gives_up_its_place():
    turns = Turns(1)
    log: list[str] = []
    stop = threading.Event()
    with ThreadPoolExecutor(4) as pool:
        running = pool.submit(
            run_in_turns, turns, INTERACTIVE, chunked_run(40, log, "a"), None, None, lambda: False
        )
        wait_until(lambda: log)
        waiting = pool.submit(
            run_in_turns, turns, INTERACTIVE, chunked_run(40, log, "b"), None, None, stop.is_set
        )
        stop.set()
        assert waiting.result(WAIT_S) == "cancelled"
        assert running.result(WAIT_S) == "ok"
    assert "b" not in log
    assert turns.waiting == 0 and turns.busy == 0


# --- The frozen tab: viser's lost wake-up ----------------------------------------------------


def test_the_loop_safe_event_set_from_another_thread_wakes_its_waiter():
    async def scenario():
        loop = asyncio.get_running_loop()
        event = LoopSafeEvent(loop)
        waiter = asyncio.create_task(event.wait())
        await asyncio.sleep(0)
        threading.Thread(target=event.set).start()
        await asyncio.wait_for(waiter, WAIT_S)
        assert event.is_set()

    asyncio.run(scenario())


def test_viser_builds_its_message_buffers_loop_safe():
    server = viser.ViserServer(port=0, verbose=False)
    try:
        assert isinstance(server._websock_server._broadcast_buffer, LoopSafeMessageBuffer)
        buffer = server._websock_server._broadcast_buffer
        assert isinstance(buffer.message_event, LoopSafeEvent)
        buffer.push(_messages.GuiUpdateMessage("x", {"value": 1.0}))  # from this thread
    finally:
        server.stop()


def test_the_fixed_buffers_never_stall_under_the_race_that_froze_tabs():
    # viser's own buffer stalls here within seconds to a minute (bench/viser_wakeup_race.py);
    # with the fix, no buffer may ever stop sending while it gets messages.
    assert race(seconds=8.0, buffers=100, switch_interval=1e-5, fixed=True) == 0
