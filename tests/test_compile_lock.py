"""One compile across processes (`sims.plumbing.compile_lock`): a process that wants a
kernel another process is compiling waits for it and loads the kernel from numba's disk
cache instead of compiling its own copy."""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from numba import types

from sims.plumbing import compile_lock

ROOT = Path(__file__).resolve().parent.parent
KERNEL = textwrap.dedent(
    """
    from numba import njit

    from sims.plumbing import compile_lock


    @njit(cache=True)
    def plus_one(x):
        return x + 1


    compile_lock.install(plus_one)
    """
)
CALLER = textwrap.dedent(
    """
    import json, logging, sys
    logging.basicConfig(stream=sys.stderr, level=logging.INFO)
    import lock_demo
    assert lock_demo.plus_one(1) == 2
    stats = lock_demo.plus_one.stats
    print(json.dumps([len(stats.cache_hits), len(stats.cache_misses)]))
    """
)


def _wait_for_line(process: subprocess.Popen, text: str, timeout_s: float = 120.0) -> None:
    """Read the process's stderr until a line holds `text` (the test fails if it ends or
    says nothing of the kind for `timeout_s`: a guard, not a measure)."""
    with selectors.DefaultSelector() as selector:
        selector.register(process.stderr, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        while selector.select(max(0.0, deadline - time.monotonic())):
            line = process.stderr.readline()
            if text in line:
                return
            if not line:
                break
    raise AssertionError(f"the caller never said {text!r}")


def test_a_second_process_waits_for_the_compile_and_loads_it_from_the_cache(tmp_path):
    (tmp_path / "lock_demo.py").write_text(KERNEL)
    sys.path.insert(0, str(tmp_path))
    try:
        import lock_demo
    finally:
        sys.path.remove(str(tmp_path))
    path = compile_lock.lock_path(lock_demo.plus_one, (types.int64,))
    assert path is not None and path.parent == tmp_path / "__pycache__"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    with compile_lock.held(path, "plus_one"):  # as a process compiling it would
        caller = subprocess.Popen([sys.executable, "-c", CALLER], env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
        try:
            _wait_for_line(caller, "waiting for another process's compile of lock_demo.plus_one")
            # This process compiles (numba's own compile, not the locked one: the lock is
            # held here) and writes the cache, then lets the caller go on.
            type(lock_demo.plus_one).compile(lock_demo.plus_one, (types.int64,))
        except BaseException:
            caller.kill()
            raise
    out, err = caller.communicate(timeout=120)
    assert caller.returncode == 0, err
    hits, misses = json.loads(out)
    assert (hits, misses) == (1, 0)  # loaded what this process compiled, compiled nothing


def test_a_function_with_no_cache_compiles_unlocked():
    from numba import njit

    @njit
    def twice(x):
        return 2 * x

    compile_lock.install(twice)
    compile_lock.install(twice)  # once is enough: no second wrapper
    assert compile_lock.lock_path(twice, (types.int64,)) is None
    assert twice(3) == 6
