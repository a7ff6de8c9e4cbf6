"""numba's on-disk cache keyed on every source the kernel compiles in, not only its own file.

numba checks only the defining file of a cached function (its mtime and size), so an edit
to a module the kernel inlines (a control law) would load a stale kernel. `cover` stamps
each cached function of the kernel's modules with a hash of all their sources as well.
A function is keyed once, by the first cover that reaches it: the batch kernels
(`sims.batch`) cover the scalar kernel's modules too, and re-keying those functions on
their digest made processes that import a batch kernel and processes that do not
disagree on the scalar kernel's cache (each recompiled it, over and over).
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from numba.core.dispatcher import Dispatcher

from sims.plumbing import compile_lock

# Each source's hash as first read, near its import: a kernel imported later (the batch
# kernels, on a first Monte Carlo) is keyed on the sources its process compiles from, not
# on a text edited since, under whose key it would store code of the old one.
_source_hashes: dict[str, bytes] = {}


def _source_hash(module: ModuleType) -> bytes:
    path = module.__file__
    if path not in _source_hashes:
        _source_hashes[path] = hashlib.sha256(Path(path).read_bytes()).digest()
    return _source_hashes[path]


def sources_digest(modules: tuple[ModuleType, ...]) -> str:
    """sha256 of the modules' sources (as this process first read each), in the given
    order."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(_source_hash(module))
    return digest.hexdigest()


class _Keyed(tuple):
    """numba's own source stamp and the digest a cover keyed it on. Pickled as a plain tuple
    (equal to it), so that numba's index names no class of this module."""

    def __reduce__(self) -> tuple:
        return (tuple, (tuple(self),))


def _tolerant(load_index: Callable[[], dict]) -> Callable[[], dict]:
    """numba's index loader, reading an index it cannot unpickle as an empty one (numba then
    compiles and writes it anew): an index written before this module moved named its old
    place, and numba lets that ImportError through."""

    def load() -> dict:
        try:
            return load_index()
        except (ImportError, AttributeError, pickle.UnpicklingError, EOFError):
            return {}

    return load


def cover(modules: tuple[ModuleType, ...]) -> int:
    """Key the cache of every cached numba function of `modules` not keyed yet on all
    their sources, and make its compiles one across processes (`compile_lock`); returns
    how many functions it stamped."""
    digest = sources_digest(modules)
    stamped = 0
    for module in modules:
        for value in vars(module).values():
            # numba's index check compares this stamp; not public API
            cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
            if isinstance(value, Dispatcher) and cache_file is not None:
                compile_lock.install(value)
                stamp = cache_file._source_stamp
                if not isinstance(stamp, _Keyed):  # else keyed already (or seen via an import)
                    cache_file._source_stamp = _Keyed((stamp, digest))
                    cache_file._load_index = _tolerant(cache_file._load_index)
                    stamped += 1
    return stamped


def cached_signatures(dispatcher: Dispatcher) -> list[tuple]:
    """The signatures numba's disk cache holds for `dispatcher` compiled for this CPU (its
    index, checked against the source stamp and numba's version as numba does; not public
    API): [] when there are none or the cache cannot be read."""
    try:
        index = dispatcher._cache._cache_file._load_index()
        magic = dispatcher.targetctx.codegen().magic_tuple()
    except AttributeError:
        return []
    return [key[0] for key in index if key[1] == magic]
