"""The gates runs wait at while a child process compiles a simulation kernel.

`sims.warm_up` closes a kernel's gate for the child's compile and opens it after;
`sims.simulate` waits at the gate of the kernel it runs on (the PUMA560's closed form, or
the arm kernel of every other robot), so that no run compiles a second copy meanwhile.
"""

from __future__ import annotations

import threading

PUMA560, ARM = "puma560", "arm"  # the kernels
_open = {PUMA560: threading.Event(), ARM: threading.Event()}  # cleared while one compiles
for _gate in _open.values():
    _gate.set()


def wait_while_compiling(kernel: str = PUMA560) -> None:
    """Block while a child process compiles `kernel` (returns at once otherwise)."""
    _open[kernel].wait()


def close(kernel: str = PUMA560) -> None:
    """Runs on `kernel` wait from now on: a child compiles it."""
    _open[kernel].clear()


def reopen(kernel: str = PUMA560) -> None:
    """Runs on `kernel` may go: it is in the cache, or they compile it themselves."""
    _open[kernel].set()
