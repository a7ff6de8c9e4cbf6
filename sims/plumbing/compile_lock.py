"""One compile of a kernel across processes: a process about to compile a cached numba
function for a signature first takes a lock file of that function and signature, so that a
second process wanting the same compile waits for the first and then loads the result from
numba's disk cache instead of compiling a copy of its own beside it.

Two local Dask workers starting a Monte Carlo, a dashboard and a command line started
together, the tests' processes and their warm-up: each cold kernel (15-45 s of a core) is
compiled once, not once per process. numba has no such lock of its own; `install` wraps a
dispatcher's `compile` (not public API), which numba calls only when a call's types have no
compiled version in the process, so a call of a loaded kernel never touches the lock.

The lock is `flock`'s: the system drops it when its holder ends, however it ends. A wait
longer than WAIT_S (a compile hung in another process) gives up the lock and compiles here.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path

from numba.core import sigutils
from numba.core.compiler_lock import global_compiler_lock
from numba.core.dispatcher import Dispatcher

WAIT_S = 900.0  # longer than any compile here (45 s a kernel on a quiet 2-core machine)
POLL_S = 0.05

log = logging.getLogger(__name__)


def lock_path(dispatcher: Dispatcher, args: tuple) -> Path | None:
    """The lock file of `dispatcher`'s compile for the argument types `args`: beside its
    cache index, named after it and the types (None: the function is not cached)."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None:
        return None
    signature = hashlib.sha256(repr(tuple(args)).encode()).hexdigest()[:16]
    return Path(cache_file._cache_path) / f"{cache_file._index_name}.{signature}.lock"


@contextlib.contextmanager
def held(path: Path | None, name: str) -> Iterator[None]:
    """Hold the lock file `path` (created if need be; nothing when None or not writable),
    waiting up to WAIT_S for another process that holds it."""
    fd = None
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:  # a read-only cache
            pass
    if fd is None:  # compile unlocked
        yield
        return
    try:
        deadline, said = time.monotonic() + WAIT_S, False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    log.warning("compiling %s here: another process held it over %g s",
                                name, WAIT_S)  # fmt: skip
                    break
                if not said:
                    log.info("waiting for another process's compile of %s", name)
                    said = True
                time.sleep(POLL_S)
        yield
    finally:
        os.close(fd)  # drops the lock


def install(dispatcher: Dispatcher) -> None:
    """Make `dispatcher`'s compiles take their lock file (once; idempotent)."""
    if getattr(dispatcher.compile, "_takes_lock", False):
        return
    function = dispatcher.py_func
    compile_here, name = dispatcher.compile, f"{function.__module__}.{function.__qualname__}"

    def compile(sig):
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in dispatcher.overloads:
            return compile_here(sig)
        # numba's lock first, as its own compile takes it: a compile nested in another's
        # (a callee typed by its caller) then never waits on a file with it reversed.
        with global_compiler_lock, held(lock_path(dispatcher, args), name):
            return compile_here(sig)  # loads from the disk cache what another wrote

    compile._takes_lock = True
    dispatcher.compile = compile
