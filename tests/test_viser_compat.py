"""viser's private parts (`app.runtime.viser_compat`) are still there with the shape the dashboard
uses, so a viser upgrade that moves one fails here and not silently in a tab; the loop-safe
event keeps the flag viser reads at once; and a tab whose scripts cannot be sent still
starts, without its address."""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import inspect
import random
import typing
import uuid
import warnings
from pathlib import Path
from types import SimpleNamespace

import msgspec
import numpy as np
import pytest
import viser
import viser._assignable_props_api as viser_props
import viser.infra._infra as viser_infra
from fakes import fake_tab, wait_until
from viser import _messages
from viser.extras import ViserUrdf

import assets
import sims.robots
from app.runtime import viser_compat
from app.runtime.viser_compat import (
    LoopSafeEvent,
    LoopSafeMessageBuffer,
    SharedMeshUrdf,
    drawn_joints,
    element_id,
    run_script,
)
from app.server import Dashboard, LocalViserServer
from app.views.scene import ARM_COLOR, GHOST_COLOR, shared_urdf
from bench.tab import Tab
from bench.viser_client import ViserClient

WAIT_S = 120.0  # a first tab waits for the kernel and its first runs on a loaded machine

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")


class RecordingClient(ViserClient):
    """A headless tab that keeps every message the server sent it."""

    def __init__(self, websocket):
        self.received: list[dict] = []
        super().__init__(websocket)

    def _apply(self, message, now):
        self.received.append(message)
        return super()._apply(message, now)


async def until(condition, what: str, timeout: float = WAIT_S) -> None:
    """Poll `condition` (it may change without a message reaching the tab)."""
    deadline = asyncio.get_running_loop().time() + timeout
    while not condition():
        assert asyncio.get_running_loop().time() < deadline, what
        await asyncio.sleep(0.02)


def sent_scripts(client: RecordingClient) -> list[str]:
    return [m["source"] for m in client.received if m["type"] == "RunJavascriptMessage"]


@pytest.fixture(scope="module")
def local_server():
    instance = LocalViserServer(port=0, verbose=False)
    yield instance
    instance.stop()


# --- What `install` replaces -----------------------------------------------------------------


def test_installing_twice_leaves_one_patch():
    viser_compat.install()
    viser_compat.install()
    assert viser_compat.installed()
    assert viser_infra.AsyncMessageBuffer is LoopSafeMessageBuffer
    assert isinstance(viser_props.AssignablePropsBase._prop_hints, property)
    for module in viser_compat.ELEMENT_ID_MODULES:
        assert module._make_uuid is viser_compat.fast_element_id, module.__name__
    assert viser_compat.viser_scene_handles._set_pose_vector is viser_compat.set_pose_vector
    prepare = viser_compat.viser_infra_messages._prepare_for_serialization
    assert prepare is viser_compat.prepare_for_serialization


def test_viser_makes_its_element_ids_by_the_names_that_are_replaced():
    original = viser_compat.VISER_MAKE_UUID
    assert original.__module__ == "viser._gui_handles" and original.__name__ == "_make_uuid"
    # Each module calls it by a global of that name (`_scene_api` imports it as it calls
    # it, from `_gui_handles`), and viser's own gives a version-4 UUID's text.
    for module in viser_compat.ELEMENT_ID_MODULES:
        assert "_make_uuid()" in Path(module.__file__).read_text(), module.__name__
    scene_text = Path(viser_compat.viser_gui_handles.__file__).with_name("_scene_api.py")
    assert "from ._gui_handles import _make_uuid" in scene_text.read_text()
    assert uuid.UUID(original()).version == 4


def test_our_element_ids_are_distinct_version_4_uuids_and_a_served_widget_has_one(local_server):
    ids = [viser_compat.fast_element_id() for _ in range(10_000)]
    assert len(set(ids)) == len(ids)
    assert all(uuid.UUID(i).version == 4 and str(uuid.UUID(i)) == i for i in ids[:100])
    viser_compat.install()
    following = random.Random()  # the generator's next draw, foretold
    following.setstate(viser_compat._element_ids.getstate())
    handle = local_server.gui.add_number("id check", initial_value=1.0)
    try:
        assert element_id(handle) == str(uuid.UUID(int=following.getrandbits(128), version=4))
    finally:
        handle.remove()


def test_viser_sets_every_pose_through_the_name_that_is_replaced():
    original = viser_compat.VISER_SET_POSE_VECTOR
    assert original.__module__ == "viser._scene_handles"
    assert list(inspect.signature(original).parameters) == [
        "current", "value", "length", "queue", "make_message"
    ]  # fmt: skip
    text = Path(viser_compat.viser_scene_handles.__file__).read_text()
    assert text.count("_set_pose_vector(") >= 5  # the four setters call it by that name
    viser_compat.install()
    assert viser_compat.viser_scene_handles._set_pose_vector is viser_compat.set_pose_vector


def test_a_pose_is_close_exactly_when_numpy_says_so():
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, 1e-9, -1e-9, 1.0, 1.0 + 1e-5, 1.0 + 2e-5, np.inf, -np.inf, np.nan]
    for _ in range(5_000):
        current = rng.normal(size=4) * 10.0 ** rng.integers(-9, 3)
        value = current + rng.normal(size=4) * 10.0 ** rng.integers(-12, 0)
        for i in np.flatnonzero(rng.random(4) < 0.1):
            value[i] = rng.choice(special)
        for i in np.flatnonzero(rng.random(4) < 0.1):
            current[i] = rng.choice(special)
        expected = bool(np.allclose(value, current))
        assert viser_compat.vectors_close(tuple(value.tolist()), current) == expected


def test_a_node_given_its_own_pose_again_sends_nothing_and_a_new_one_sends_it(local_server):
    viser_compat.install()
    frame = local_server.scene.add_frame("/pose check", wxyz=(1.0, 0.0, 0.0, 0.0))
    sent: list = []
    frame._impl.api._queue_scene_message = sent.append
    try:
        frame.wxyz = (1.0, 0.0, 0.0, 1e-12)
        frame.position = (0.0, 0.0, 0.0)
        assert sent == []
        frame.wxyz = (0.0, 1.0, 0.0, 0.0)
        frame.position = np.array([0.5, 0.0, 0.0])
        assert [type(message).__name__ for message in sent] == [
            "SetOrientationMessage", "SetPositionMessage"
        ]  # fmt: skip
        assert np.array_equal(frame.wxyz, (0.0, 1.0, 0.0, 0.0))
        assert np.array_equal(frame.position, (0.5, 0.0, 0.0))
    finally:
        del frame._impl.api._queue_scene_message
        frame.remove()


def test_viser_prepares_every_field_through_the_name_that_is_replaced():
    original = viser_compat.VISER_PREPARE_FOR_SERIALIZATION
    assert original.__module__ == "viser.infra._messages"
    assert list(inspect.signature(original).parameters) == [
        "value", "annotation", "binary_buffers"
    ]  # fmt: skip
    text = Path(viser_compat.viser_infra_messages.__file__).read_text()
    # The message's fields, and the props, tuples, lists and dicts they hold, by that name.
    assert text.count("_prepare_for_serialization(") >= 6
    viser_compat.install()
    assert viser_compat.viser_infra_messages._prepare_for_serialization is (
        viser_compat.prepare_for_serialization
    )


SERIALIZED_VALUES = (
    "text", "", None, True, False, 0, 3, -7, 2.5, float("inf"), float("nan"),
    np.float32(1.5), np.float64(2.0), np.int64(4), np.bool_(True), np.str_("label"),
    (1, 2.0, "a"), [1, None, True], {"k": 1.0, "b": False}, np.arange(3.0), (np.int32(1), 2),
)  # fmt: skip
ANNOTATIONS = (
    typing.Any, str, float, int, bool, str | None, float | None,
    tuple[float, float, float], tuple[int, ...], typing.Literal["a", "b"], dict, list,
)  # fmt: skip


def _prepared(prepare, value, annotation):
    """The bytes msgpack makes of what `prepare` gives, with its binary buffers, or the
    type of the error either raises (viser lets a mismatched tuple through as it is)."""
    buffers: list = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "... does not match annotation ..."
            packed = msgspec.msgpack.encode(prepare(value, annotation, buffers))
    except (TypeError, ValueError, OverflowError) as error:
        return type(error)
    return packed, [bytes(b) for b in buffers]


def test_a_field_is_prepared_to_the_bytes_viser_gives_it():
    """Every pair of a value and a declared type, plain or not, cast or not."""
    for value in SERIALIZED_VALUES:
        for annotation in ANNOTATIONS:
            expected = _prepared(viser_compat.VISER_PREPARE_FOR_SERIALIZATION, value, annotation)
            got = _prepared(viser_compat.prepare_for_serialization, value, annotation)
            assert got == expected, (value, annotation)


def test_a_tabs_messages_are_packed_to_the_bytes_viser_packs(server):
    """The build, first result and playing frames of a tab, packed with viser's own
    preparation and with ours."""
    viser_compat.install()
    buffer = server._websock_server.get_message_buffer()
    with fake_tab(server) as tab:
        wait_until(lambda: tab.playback.playing, "the arm plays")
        messages = list(buffer.message_from_id.values())
    assert len(messages) > 400
    packed = {}
    for prepare in (
        viser_compat.VISER_PREPARE_FOR_SERIALIZATION,
        viser_compat.prepare_for_serialization,
    ):
        viser_compat.viser_infra_messages._prepare_for_serialization = prepare
        buffers: list = []
        dicts = [message.as_serializable_dict(buffers) for message in messages]
        packed[prepare] = (msgspec.msgpack.encode(dicts), [bytes(b) for b in buffers])
    viser_compat.install()
    assert (
        packed[viser_compat.VISER_PREPARE_FOR_SERIALIZATION]
        == packed[viser_compat.prepare_for_serialization]
    )


def test_viser_builds_its_buffers_from_the_name_that_is_replaced():
    buffer = viser_compat.VISER_MESSAGE_BUFFER
    assert dataclasses.is_dataclass(buffer)
    fields = [field.name for field in dataclasses.fields(buffer)]
    assert fields[:3] == ["event_loop", "persistent_messages", "message_event"]
    # Our subclass sets the event in __post_init__: viser's own would be overridden.
    assert not hasattr(buffer, "__post_init__")
    for name in ("push", "window_generator", "atomic_end", "set_done"):
        assert callable(getattr(buffer, name)), name


def test_a_served_tabs_buffers_are_loop_safe_and_a_script_reaches_it(local_server):
    async def scenario():
        url = f"ws://127.0.0.1:{local_server.get_port()}"
        async with await RecordingClient.connect(url, timeout=WAIT_S) as tab:
            # The server counts the tab once its first camera message is handled.
            await until(local_server.get_clients, "the server sees the tab")
            (handle,) = local_server.get_clients().values()
            state = local_server._websock_server._client_state_from_id[handle.client_id]
            buffers = (state.message_buffer, local_server._websock_server._broadcast_buffer)
            assert run_script(handle, "window.x = 1;")
            await until(lambda: sent_scripts(tab), "the tab gets the script")
            return buffers, sent_scripts(tab)

    buffers, scripts = asyncio.run(scenario())
    for buffer in buffers:
        assert isinstance(buffer, LoopSafeMessageBuffer)
        assert isinstance(buffer.message_event, LoopSafeEvent)
    assert scripts == ["window.x = 1;"]


def test_the_script_message_carries_only_its_source():
    message_class = _messages.RunJavascriptMessage
    assert issubclass(message_class, _messages.Message)
    assert [field.name for field in dataclasses.fields(message_class)] == ["source"]


def test_viser_s_prop_hints_are_the_hints_of_the_props_class_we_keep_per_class(local_server):
    original = viser_compat.VISER_PROP_HINTS
    assert isinstance(original, functools.cached_property)
    handle = local_server.gui.add_number("compat check", initial_value=1.0)
    try:
        assert original.func(handle) == handle._prop_hints
        assert "label" in handle._prop_hints
        handle.label = "compat checked"  # an assignment goes through the hints
        assert handle._impl.props.label == "compat checked"
    finally:
        handle.remove()


def test_the_frames_viser_urdf_drew_pair_with_their_joints(local_server):
    urdf = assets.load_urdf(load_meshes=False)
    drawn = drawn_joints(ViserUrdf(local_server, urdf, root_node_name="/compat"))
    assert len(drawn.frames) == len(drawn.joints) == len(urdf.joint_map)
    for frame, joint in zip(drawn.frames, drawn.joints, strict=True):
        assert isinstance(frame, viser.FrameHandle)
        assert frame.name.endswith("/" + joint.child)  # the frame of the joint's child link
        assert joint.axis is not None and joint.name in urdf.joint_map
    assert drawn.actuated_names == list(urdf.actuated_joint_names)


class RecordingScene:
    """A target's `scene` that keeps what a URDF drawing adds, in order: frames by name,
    meshes by name with their float32 vertices, faces, colour and opacity."""

    def __init__(self):
        self.added: list[tuple] = []

    def add_frame(self, name, show_axes=True):
        self.added.append(("frame", name, show_axes))
        return SimpleNamespace(name=name)

    def add_mesh_simple(self, name, vertices, faces, color=None, opacity=None):
        self.added.append(
            ("mesh", name, np.asarray(vertices, np.float32).tobytes(),
             np.asarray(faces, np.uint32).tobytes(), tuple(color), opacity)
        )  # fmt: skip
        return SimpleNamespace(name=name)


@pytest.mark.parametrize("robot", sims.robots.NAMES)
@pytest.mark.parametrize("color", [ARM_COLOR, GHOST_COLOR], ids=["opaque", "translucent"])
def test_the_shared_meshes_draw_what_viser_urdf_draws(robot, color):
    urdf = shared_urdf(sims.robots.get(robot).urdf)
    drawings = []
    for urdf_class in (ViserUrdf, SharedMeshUrdf, SharedMeshUrdf):  # the second from the cache
        target = SimpleNamespace(scene=RecordingScene())
        drawn = urdf_class(target, urdf, root_node_name="/arm", mesh_color_override=color)
        assert len(drawn._joint_frames) == len(urdf.joint_map)
        drawings.append(target.scene.added)
    assert any(item[0] == "mesh" for item in drawings[0])
    assert drawings[1] == drawings[0]
    assert drawings[2] == drawings[0]


# --- The flag viser reads at once --------------------------------------------------------------


def test_a_message_pushed_off_the_loop_shows_in_the_event_flag_at_once():
    # viser's push sets the flag directly "so we can read the value immediately in
    # synchronous logic"; the loop-safe event hands the set to the loop, and must still
    # say a message is waiting before the loop has run it.
    loop = asyncio.new_event_loop()
    try:
        buffer = LoopSafeMessageBuffer(loop, persistent_messages=False)
        assert not buffer.message_event.is_set()
        buffer.push(_messages.GuiUpdateMessage("x", {"value": 1.0}))  # no loop runs here
        assert buffer.message_event.is_set()
        loop.run_until_complete(asyncio.sleep(0))  # the scheduled set runs
        assert buffer.message_event.is_set()
        buffer.message_event.clear()
        assert not buffer.message_event.is_set()
    finally:
        loop.close()


def test_messages_pushed_off_the_loop_wake_it_once_and_all_reach_the_next_window():
    # viser's push hands the loop a wake-up of its own for every message (a write to the
    # loop's socket, for which the pushing thread lets go of the interpreter's lock); the
    # message event's one scheduled set is enough to wake it.
    loop = asyncio.new_event_loop()
    wakeups = []
    schedule = loop.call_soon_threadsafe

    def counted(callback, *args, **kwargs):
        wakeups.append(callback)
        return schedule(callback, *args, **kwargs)

    loop.call_soon_threadsafe = counted
    try:
        buffer = LoopSafeMessageBuffer(loop, persistent_messages=False)
        for i in range(10):  # no loop runs here: every push is off it
            buffer.push(_messages.GuiUpdateMessage(f"x{i}", {"value": float(i)}))
        assert len(wakeups) == 1

        async def first_window():
            return await anext(buffer.window_generator(0))

        window = loop.run_until_complete(asyncio.wait_for(first_window(), 5.0))
        assert [message.uuid for message in window] == [f"x{i}" for i in range(10)]
    finally:
        loop.close()


def test_messages_pushed_inside_an_atomic_block_wake_the_loop_only_at_its_end():
    # Inside `client.atomic()` the loop sends nothing from the buffer; waking it for a
    # push there made it look, find the block open and wait, and the pushing thread let go
    # of the interpreter's lock for each of those wake-ups.
    loop = asyncio.new_event_loop()
    wakeups = []
    schedule = loop.call_soon_threadsafe

    def counted(callback, *args, **kwargs):
        if getattr(callback, "__self__", None) is buffer.message_event:  # not the loop's own
            wakeups.append(callback)
        return schedule(callback, *args, **kwargs)

    loop.call_soon_threadsafe = counted
    try:
        buffer = LoopSafeMessageBuffer(loop, persistent_messages=False)
        buffer.atomic_start()
        for i in range(10):
            buffer.push(_messages.GuiUpdateMessage(f"x{i}", {"value": float(i)}))
            loop.run_until_complete(asyncio.sleep(0))  # the loop runs between pushes
        assert wakeups == []
        buffer.atomic_end()
        assert len(wakeups) == 1

        async def first_window():
            return await anext(buffer.window_generator(0))

        window = loop.run_until_complete(asyncio.wait_for(first_window(), 5.0))
        assert [message.uuid for message in window] == [f"x{i}" for i in range(10)]
        buffer.push(_messages.GuiUpdateMessage("after", {"value": 1.0}))  # outside a block
        assert len(wakeups) == 2 and buffer.message_event.is_set()
    finally:
        loop.close()


# --- A tab without scripts -----------------------------------------------------------------------


def test_a_tab_starts_without_its_address_when_no_script_can_be_sent(monkeypatch):
    def moved(**_):
        raise AttributeError("module 'viser._messages' has no attribute 'RunJavascriptMessage'")

    monkeypatch.setattr(viser_compat, "viser_messages", SimpleNamespace(RunJavascriptMessage=moved))
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    try:

        async def scenario():
            tab = await Tab.open(f"ws://127.0.0.1:{dashboard.port}", timeout=WAIT_S)
            try:
                session = dashboard.session()
                return [n.title for n in tab.client.notifications], session.page_url
            finally:
                await tab.client.close()

        titles, page_url = asyncio.run(scenario())  # opening waits for the first runs shown
        assert "Could not start" not in titles
        assert page_url is None  # no address read: the tab opens the default settings
    finally:
        dashboard.close()


def test_a_checkbox_s_element_id_is_its_handle_s_id(local_server):
    box = local_server.gui.add_checkbox("shown", True)
    assert element_id(box) == box._impl.uuid and len(element_id(box)) == 36


# --- What the lecture hall reaches into (`app.lecture`) ---------------------------------------


def test_the_halls_private_parts_have_the_shape_it_uses(local_server):
    websock = viser_compat.broadcast_connection(local_server)
    assert websock is local_server._websock_server and callable(websock.queue_message)
    # gate_incoming replaces the one dispatch of every message a tab sends: it must be the
    # instance's attribute viser calls, with (client_id, message), a coroutine.
    handler = type(websock)._handle_incoming_message
    assert list(inspect.signature(handler).parameters) == ["self", "client_id", "message"]
    assert inspect.iscoroutinefunction(handler)
    # The class's text read from its file, not `inspect.getsource`, which parses the module:
    # CPython 3.11's AST builder keeps one recursion count for every thread, and a numba
    # compile on another thread (numba parses each function's source) made that parse raise
    # "SystemError: AST constructor recursion depth mismatch" (seen in a cold CI run).
    source = Path(inspect.getsourcefile(type(websock))).read_text()
    class_text = source[source.index(f"class {type(websock).__name__}") :]
    assert "self._handle_incoming_message(" in class_text
    # broadcast_camera builds the two camera messages from a position and a look-at.
    for message, field in (
        (_messages.SetCameraPositionMessage, "position"),
        (_messages.SetCameraLookAtMessage, "look_at"),
    ):
        assert list(inspect.signature(message).parameters)[0] == field


def test_a_gated_server_hands_its_widgets_only_the_allowed_messages(local_server):
    seen: list[tuple[int, object]] = []
    websock = local_server._websock_server
    dispatch = websock._handle_incoming_message

    async def recording(client_id, message):
        seen.append((client_id, message))

    websock._handle_incoming_message = recording
    try:
        viser_compat.gate_incoming(local_server, lambda client_id, message: client_id == 7)
        for client_id in (3, 7):
            asyncio.run(websock._handle_incoming_message(client_id, "a message"))
    finally:
        websock._handle_incoming_message = dispatch
    assert seen == [(7, "a message")]
