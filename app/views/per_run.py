"""What every tab derives alike from one run, made once while the run lives.

A room of tabs opening at once all show the same first run (`app.runtime.result_cache`),
and each tab derived the same things from it: its kept form (`app.views.kept_runs`), the
arm's poses on the playback grid (`app.views.scene.PoseTrack`) and the tool's paths. Each
is kept here by the run's identity and what else it depends on, and goes with the run (a
result is a frozen dataclass of arrays: it cannot be hashed, but it can be referred to
weakly). What is kept must not change once made: the tabs share it.
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

from sims import SimulationResult

T = TypeVar("T")

_MADE: dict[tuple[int, Hashable], Any] = {}
_LOCK = threading.Lock()


def made(result: SimulationResult, key: Hashable) -> Any | None:
    """What `once` made of `result` for `key`, if it did."""
    with _LOCK:
        return _MADE.get((id(result), key))


def once(result: SimulationResult, key: Hashable, make: Callable[[], T]) -> T:
    """`make()`, the first time it is asked of this run for `key`; after that, what it
    made then. Made outside the lock: two tabs asking at once may both make it, and both
    get the first one kept."""
    entry = (id(result), key)
    with _LOCK:
        if entry in _MADE:
            return _MADE[entry]
    value = make()
    with _LOCK:
        if entry not in _MADE:
            _MADE[entry] = value
            weakref.finalize(result, _MADE.pop, entry, None)
        return _MADE[entry]
