"""The gate runs wait at while a child process compiles the simulation kernel.

`sims.warm_up` closes it for the child's compile and opens it after; `sims.simulate`
waits at it, so that no run compiles a second copy meanwhile.
"""

from __future__ import annotations

import threading

_open = threading.Event()  # cleared while a child compiles the kernel
_open.set()


def wait_while_compiling() -> None:
    """Block while a child process compiles the kernel (returns at once otherwise)."""
    _open.wait()


def close() -> None:
    """Runs wait from now on: a child compiles the kernel."""
    _open.clear()


def reopen() -> None:
    """Runs may go: the kernel is in the cache, or they compile it themselves."""
    _open.set()
