"""Every private part of viser the dashboard uses, in one place (viser 1.1.1; the
project pins `viser>=1.1.1,<1.2`). `tests/test_viser_compat.py` checks that each one is
still there with the shape used here, so an upgrade fails in CI, not in a tab:
- `viser.infra._infra.AsyncMessageBuffer`, the name `_infra` instantiates for the
  broadcast buffer and each connection's: replaced by `LoopSafeMessageBuffer` (`install`).
- `viser._assignable_props_api.AssignablePropsBase._prop_hints`: replaced by a lookup
  per class (`install`).
- `ClientHandle._websock_connection.queue_message` and `viser._messages.RunJavascriptMessage`:
  `run_script`. A failure there costs the features that run script (the address bar,
  whole typed values), never the tab.
- `ViserUrdf._joint_frames`, `_joint_map_values` and `_urdf`: `drawn_joints`.
- `ViserUrdf._add_joint_frames_and_meshes` (with `_target`, `_scale`, `_joint_frames`,
  `_meshes`) and `viser.extras._urdf._viser_name_from_frame`: `SharedMeshUrdf`.
- `viser._gui_handles._make_uuid`, the id of each GUI element, and the modules that
  import it (`_gui_api`, `_viser`; `_scene_api` imports it as it calls it): replaced by
  `fast_element_id` (`install`).
- `viser._scene_handles._set_pose_vector` (the setters of a scene node's `position` and
  `wxyz` call it by that name) and `viser._scene_api.cast_vector`: replaced by
  `set_pose_vector` (`install`).
- `viser.infra._messages._prepare_for_serialization`, called by that name for every field
  of every message sent (and by itself, for what the fields hold): replaced by
  `prepare_for_serialization` (`install`).
- A GUI handle's `_impl.uuid`, the id of its input element in the page: `element_id`
  (presenter mode's CSS lays its checkboxes out by it).
- `ViserServer._websock_server` (its `_handle_incoming_message`, the one dispatch of every
  message a tab sends to the server-wide GUI and scene) and
  `viser._messages.SetCameraPositionMessage` / `SetCameraLookAtMessage`: the lecture hall
  (`app.lecture`) drives every tab's server-wide GUI from its presenters' tabs only
  (`gate_incoming`), sends its script to all of them (`broadcast_connection`) and moves
  their cameras together (`broadcast_camera`).

The lost wake-up. `AsyncMessageBuffer.push` runs on whichever thread queues a message
(our worker, playback and callback threads) and calls `self.message_event.set()` on an
`asyncio.Event` owned by the server's event loop. asyncio objects are not thread-safe:
when that `set()` lands between the loop's check of the flag and the registration of
its waiter in `Event.wait()`, the flag is left set with a waiter nobody wakes. Every
later `set()` is then a no-op (the flag is already set), so the tab's window generator
sleeps forever: the server keeps receiving and running but sends the tab nothing but
websocket pings. `bench/viser_wakeup_race.py` reproduces it in seconds (100 buffers, 4
pushing threads, a 10 us GIL switch interval) and shows the fix: every buffer gets an
event whose `set()` from another thread is handed to the loop with
`call_soon_threadsafe`, so the flag and its waiters are only ever touched on the loop.
viser sets the flag in `push` itself, not only through the loop, so that "we can read the
value immediately in synchronous logic": `LoopSafeEvent.is_set()` is true as soon as a
set is scheduled, so such a read still sees the message.

The prop hints. Every handle viser creates evaluates `typing.get_type_hints` of its
props class once per handle (a per-instance cached property): a third of the time a new
tab's session takes to build (0.06 of 0.18 s for its ~120 handles), which fifty tabs
connecting at once wait for in turn. The hints of a class do not change, so they are
kept per class.

The element ids. viser makes each GUI element's id with `uuid.uuid4`, which reads
`os.urandom`; CPython lets go of the interpreter lock for that system call, and a
thread that lets go of it while others compute waits for its turn to get it back (up
to the 5 ms switch interval). A tab's build makes about 220 ids, one at a time under a
room of tabs, and waited that often. `fast_element_id` makes the same random version-4
UUIDs from Python's own generator (seeded from `os.urandom` once), without letting go
of the lock. The ids only have to be distinct: viser looks a tab's message up among that
tab's own elements, and the lecture hall gates what followers send by their connection,
not by the ids they see.

The poses. viser checks each position and orientation a scene node is given against the
one it has with `np.allclose`, 26 us for four floats: 4 ms of a tab's build (about 160
of them) and a dozen in every frame of every playing tab. `set_pose_vector` makes the
same check in plain Python.

The messages' fields. viser's event loop turns every message into plain data before it
packs it, field by field and through each field's contents, with a chain of about ten
type checks per value: 3.3 ms of the loop's time for the 521 messages of a tab's build (on
a quiet machine; 1.9 ms now), on the one thread every tab's messages go through. Most
values are already plain (a label, a flag, a number of the declared type);
`prepare_for_serialization` hands those back at once and leaves the rest to viser's, for
the same bytes.

The meshes of a URDF. `ViserUrdf` copies every mesh of the model (`trimesh.Trimesh.copy`,
its caches and checks included) and scales and places the copy, for every arm it draws:
two for each tab (the arm and its ghost), a third of a tab's build under a room of tabs.
The placed meshes do not depend on the tab, so `SharedMeshUrdf` makes them once per model
and scale and sends those arrays to every tab.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import logging
import math
import random
import threading
import typing
import uuid
import weakref

import numpy as np
import viser._assignable_props_api as viser_props
import viser._gui_api as viser_gui_api
import viser._gui_handles as viser_gui_handles
import viser._scene_api as viser_scene_api
import viser._scene_handles as viser_scene_handles
import viser._viser as viser_server_module
import viser.extras._urdf as viser_urdf
import viser.infra._infra as viser_infra
import viser.infra._messages as viser_infra_messages
from viser import _messages as viser_messages
from viser.extras import ViserUrdf
from viser.infra._async_message_buffer import AsyncMessageBuffer

log = logging.getLogger(__name__)

# What `install` replaces, as viser ships it (the checks compare against these).
VISER_MESSAGE_BUFFER = AsyncMessageBuffer
VISER_PROP_HINTS = viser_props.AssignablePropsBase.__dict__["_prop_hints"]
VISER_MAKE_UUID = viser_gui_handles._make_uuid
VISER_SET_POSE_VECTOR = viser_scene_handles._set_pose_vector
VISER_PREPARE_FOR_SERIALIZATION = viser_infra_messages._prepare_for_serialization
# The modules that call viser's element id maker by the name they imported (`_scene_api`
# imports it from `_gui_handles` as it calls it).
ELEMENT_ID_MODULES = (viser_gui_handles, viser_gui_api, viser_server_module)


class LoopSafeEvent(asyncio.Event):
    """An `asyncio.Event` that may be set from any thread: off its loop, `set()` is
    scheduled on the loop instead of mutating the event there and then. Sets from other
    threads before the loop runs the scheduled one share it (one wake-up of the loop,
    not one per queued message), and sets while `deferred()` is true wake nothing (the
    buffer's atomic block is open, and its end wakes the loop). `is_set()` counts a
    scheduled set."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, deferred: typing.Callable[[], bool] = lambda: False
    ):
        super().__init__()
        self._home_loop = loop
        self._deferred = deferred
        self._set_scheduled = False

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._home_loop:
            super().set()
            return
        if self._set_scheduled:  # that set runs after this thread's message was queued
            return
        if self._deferred():
            return
        self._set_scheduled = True
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody is left to wake
            self._home_loop.call_soon_threadsafe(self._set_on_loop)

    def is_set(self) -> bool:
        return self._set_scheduled or super().is_set()

    def _set_on_loop(self) -> None:
        self._set_scheduled = False
        super().set()


@dataclasses.dataclass
class LoopSafeMessageBuffer(AsyncMessageBuffer):
    """viser's message buffer with a `LoopSafeEvent` as its message event, which wakes
    the loop for no message pushed inside an atomic block (`client.atomic()`: a tab's
    build, each result shown, each frame played): the loop sends nothing from a buffer in
    such a block, and the block's end wakes it (`atomic_end`). Woken before, the loop found
    the block open, waited a window and was woken again by the next push, whose thread let
    go of the interpreter's lock for that wake-up (a write to the loop's socket) each
    time."""

    def __post_init__(self) -> None:
        # Read by the event's `set` inside `push`, under the buffer's lock: an atomic block
        # beside the push's own (`push` counts itself as one).
        self.message_event = LoopSafeEvent(self.event_loop, lambda: self.atomic_counter > 1)

    def push(self, message) -> None:
        """viser's push, waking the loop through the message event alone: viser's own
        push also hands the loop a wake-up of its own (`call_soon_threadsafe`, a write to
        its socket) for every message, and the thread lets go of the interpreter's lock
        for that write. Counted as an atomic block of one message, the push skips it, and
        the event's set (at most one scheduled at a time) wakes the loop."""
        with self.buffer_lock:
            self.atomic_counter += 1
        try:
            super().push(message)
        finally:
            with self.buffer_lock:
                self.atomic_counter -= 1
                last = self.atomic_counter == 0
            if last:
                self.message_event.set()


_element_ids = random.Random()  # seeded from os.urandom


def fast_element_id() -> str:
    """A random version-4 UUID, as `uuid.uuid4()` gives, keeping the interpreter lock."""
    return str(uuid.UUID(int=_element_ids.getrandbits(128), version=4))


@functools.cache
def _class_hints(props_class: type) -> dict[str, typing.Any]:
    return typing.get_type_hints(props_class)


def _prop_hints(handle) -> dict[str, typing.Any]:
    return _class_hints(type(handle._impl.props))


def vectors_close(value: typing.Sequence[float], current: np.ndarray) -> bool:
    """`np.allclose(value, current)` (rtol 1e-5, atol 1e-8) for a pose's few floats, in
    plain Python while both are finite: about 3 us against numpy's 26 us."""
    pairs = tuple(zip(value, current.tolist(), strict=True))
    if not all(math.isfinite(a) and math.isfinite(b) for a, b in pairs):
        return bool(np.allclose(np.asarray(value, dtype=float), current))
    return all(abs(a - b) <= 1e-8 + 1e-5 * abs(b) for a, b in pairs)


def set_pose_vector(current, value, length, queue, make_message) -> None:
    """viser's `_set_pose_vector` (every position and orientation a scene node is given:
    about 160 in a tab's build, a dozen in each frame the arm plays), with its check of an
    unchanged value by `vectors_close`."""
    value_cast = viser_scene_api.cast_vector(value, length)
    if vectors_close(value_cast, current):
        return
    current[:] = value_cast
    queue(make_message(value_cast))


PLAIN_TYPES = frozenset({str, type(None), bool, int, float})


def prepare_for_serialization(
    value: typing.Any, annotation: object, binary_buffers: list[memoryview] | None = None
) -> typing.Any:
    """viser's `_prepare_for_serialization`, which returns a plain value unchanged unless
    its field is declared a float, int or bool of another type (it then casts it): such a
    value is returned here at once, the rest goes to viser's."""
    kind = type(value)
    if kind in PLAIN_TYPES and (
        annotation is kind
        or (annotation is not float and annotation is not int and annotation is not bool)
    ):
        return value
    return VISER_PREPARE_FOR_SERIALIZATION(value, annotation, binary_buffers)


def install() -> None:
    """Make viser build every message buffer as a `LoopSafeMessageBuffer`, look up a
    handle's prop hints per class, make element ids with `fast_element_id`, check a
    pose's change with `vectors_close` and pass plain fields through
    `prepare_for_serialization`. Call it before creating a `ViserServer` (its buffers are
    built then); calling it again changes nothing."""
    viser_infra.AsyncMessageBuffer = LoopSafeMessageBuffer
    viser_props.AssignablePropsBase._prop_hints = property(_prop_hints)
    for module in ELEMENT_ID_MODULES:
        module._make_uuid = fast_element_id
    viser_scene_handles._set_pose_vector = set_pose_vector
    viser_infra_messages._prepare_for_serialization = prepare_for_serialization


def installed() -> bool:
    """Whether `install` has run: servers created now get the loop-safe buffers."""
    return viser_infra.AsyncMessageBuffer is LoopSafeMessageBuffer


_script_failure_logged = threading.Event()  # one warning per process, not one per call


def run_script(client, source: str) -> bool:
    """Run JavaScript `source` in the tab of viser client `client`, in the order of the
    messages around it (viser ships plotly.js to a tab this way). viser has no public
    call for it: this sends its private `RunJavascriptMessage`.

    Returns:
        Whether the script was queued; False (and one warning per process) when viser's
        private API is not what this module expects.
    """
    try:
        message = viser_messages.RunJavascriptMessage(source=source)
        client._websock_connection.queue_message(message)
    except Exception as error:  # a moved private API costs the script, never the caller
        if not _script_failure_logged.is_set():
            _script_failure_logged.set()
            log.warning(
                "cannot run script in viser's tabs (%s: %s): the address bar and "
                "typed values fall back to viser's own behaviour",
                type(error).__name__,
                error,
            )
        return False
    return True


class DrawnJoints(typing.NamedTuple):
    """What `ViserUrdf` drew: its joint frame handles and their URDF joints, in its
    joint-map order (its own `update_cfg` walks them the same way), and which joints move."""

    frames: list
    joints: list
    actuated_names: list[str]


def drawn_joints(viser_urdf) -> DrawnJoints:
    """The frames and joints of a `viser.extras.ViserUrdf` (private attributes)."""
    return DrawnJoints(
        list(viser_urdf._joint_frames),
        list(viser_urdf._joint_map_values),
        list(viser_urdf._urdf.actuated_joint_names),
    )


class PlacedMesh(typing.NamedTuple):
    """A URDF link's mesh scaled and placed in its link's frame, as viser sends it."""

    link: str
    vertices: np.ndarray  # (V, 3) float32
    faces: np.ndarray  # (F, 3) uint32


# The placed meshes of each live model (a yourdfpy URDF, shared by the tabs; it is not
# hashable), by its identity, collision geometry and scale; an entry goes with its model.
_PLACED: dict[tuple[int, bool, float], list] = {}
_PLACED_LOCK = threading.Lock()


def placed_meshes(urdf, scene, collision_geometry: bool, scale: float) -> list[PlacedMesh]:
    """The meshes of `scene` (the URDF's visual or collision scene) as
    `ViserUrdf._add_joint_frames_and_meshes` places them: copied, scaled, moved into their
    link's frame; made once per model, collision flag and scale."""
    key = (id(urdf), collision_geometry, scale)
    with _PLACED_LOCK:
        placed = _PLACED.get(key)
        if placed is None:
            placed = []
            for link, mesh in scene.geometry.items():
                transform = urdf.get_transform(
                    link,
                    scene.graph.transforms.parents[link],
                    collision_geometry=collision_geometry,
                )
                mesh = mesh.copy()
                mesh.apply_scale(scale)
                mesh.apply_transform(transform)
                vertices = np.asarray(mesh.vertices, dtype=np.float32)
                faces = np.asarray(mesh.faces, dtype=np.uint32)
                vertices.flags.writeable = faces.flags.writeable = False
                placed.append(PlacedMesh(link, vertices, faces))
            _PLACED[key] = placed
            weakref.finalize(urdf, _PLACED.pop, key, None)
        return placed


class SharedMeshUrdf(ViserUrdf):
    """`viser.extras.ViserUrdf` drawn in one colour (`mesh_color_override`, which it
    requires) from `placed_meshes`: the same scene nodes, frames and meshes, without a copy
    of each mesh per arm drawn."""

    def _add_joint_frames_and_meshes(
        self, scene, root_node_name: str, collision_geometry: bool, mesh_color_override
    ):
        if mesh_color_override is None:
            raise ValueError("SharedMeshUrdf draws every mesh in mesh_color_override")
        prefix = "collision" if collision_geometry else "visual"
        root = f"{root_node_name}/{prefix}".replace("//", "/")
        root_frame = self._target.scene.add_frame(root, show_axes=False)
        for joint in self._urdf.joint_map.values():
            name = viser_urdf._viser_name_from_frame(scene, joint.child, root)
            self._joint_frames.append(self._target.scene.add_frame(name, show_axes=False))
        color = tuple(mesh_color_override[:3])
        opacity = mesh_color_override[3] if len(mesh_color_override) == 4 else None
        for mesh in placed_meshes(self._urdf, scene, collision_geometry, self._scale):
            self._meshes.append(
                self._target.scene.add_mesh_simple(
                    viser_urdf._viser_name_from_frame(scene, mesh.link, root),
                    mesh.vertices,
                    mesh.faces,
                    color=color,
                    opacity=opacity,
                )
            )
        return root_frame


def element_id(handle) -> str:
    """The id viser gives a GUI input's element in the page (a checkbox's `<input>`)."""
    return handle._impl.uuid


def broadcast_connection(server):
    """What `run_script` queues to when a script is for every tab of `server`: its
    broadcast (`ViserServer._websock_server`, whose buffer keeps the message for tabs
    that connect later)."""
    return server._websock_server


def gate_incoming(server, allowed: typing.Callable[[int, object], bool]) -> None:
    """Hand the server-wide GUI and scene of `server` only the messages `allowed(client_id,
    message)` passes; the others are dropped before viser reads them. A tab's own
    (`client.gui`, its camera, its local storage) are dispatched apart and never gated."""
    websock = server._websock_server
    dispatch = websock._handle_incoming_message

    async def gated(client_id: int, message) -> None:
        if allowed(client_id, message):
            await dispatch(client_id, message)

    websock._handle_incoming_message = gated


def broadcast_camera(
    server, position: tuple[float, float, float], look_at: tuple[float, float, float]
) -> None:
    """Move the camera of every tab of `server` (and of tabs that connect later, which
    replay the broadcast), and make it the pose their "Reset View" returns to."""
    server.initial_camera.position = position
    server.initial_camera.look_at = look_at
    websock = server._websock_server
    websock.queue_message(viser_messages.SetCameraPositionMessage(tuple(position)))
    websock.queue_message(viser_messages.SetCameraLookAtMessage(tuple(look_at)))
