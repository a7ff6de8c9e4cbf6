"""Load the simulation kernel before the first run; on a first start, compile it in a child
process.

numba compiles `sims.integrator.run_steps` on first use (about 8 s of one core on a quiet
machine; it writes its on-disk cache, and later starts load from there in about 0.3 s).
Compiled inside a server, the compiler holds the GIL for most of that time, so the tabs
already open stall with it, and it leaves about 90,000 objects and 85 MiB behind in the
process for good (every full garbage collection walks them). A child process compiles and
writes the cache instead; this process then loads the kernel from it, as on any later start.
While the child compiles, `sims.simulate` waits for it rather than compile a second copy.

    python -c "from sims.warm_up import main; main()"   # compile or load it, say which
    python -c "from sims.warm_up import main; main()" examples/ismc.py   # with user laws

With user laws loaded (`sims.laws`), the kernel is theirs (`sims.integrator.run_steps`, the
generated kernel of every loaded law), and the child loads the same law files first.

Every robot but the PUMA560 runs on the arm kernel (`sims.arm`, about 15 s to compile).
`KernelWarmUp(arm=True)` (the dashboard's) compiles it in a second child once the
PUMA560's kernel is in; runs on another robot wait for that one meanwhile.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path

from sims import integrator, robots
from sims.config import SimulationConfig
from sims.laws.registry import arm_kernel
from sims.plumbing import compile_wait, kernel_cache
from sims.simulation import simulate

FROM_CACHE, IN_CHILD, IN_PROCESS = (
    "loaded from cache",
    "compiled in a child process",
    "compiled in this process",
)
# Said to whoever waits on a first start: the cold compile on this project's 2-core test
# machine, busy with other work (quiet: 8-10 s).
FIRST_START_TEXT = "compiling the simulation kernel (first start only, 10-30 s)"
CHILD_TIMEOUT_S = 600.0
CHILD_COMMAND = (sys.executable, "-c", "from sims.warm_up import main; main()")
ARM_CHILD_COMMAND = (sys.executable, "-c", "from sims.warm_up import main; main(arm=True)")
ARM_ROBOT = "planar2"  # the robot whose run loads the arm kernel
_PACKAGE_ROOT = Path(__file__).resolve().parent.parent

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WarmUp:
    """How the kernel came to be loaded, and how long it took (s)."""

    how: str  # FROM_CACHE, IN_CHILD or IN_PROCESS
    seconds: float


def kernel_cached() -> bool:
    """Whether numba's cache holds the kernel compiled from the current source."""
    return bool(kernel_cache.cached_signatures(integrator.run_steps))


def arm_kernel_cached() -> bool:
    """Whether numba's cache holds the arm kernel (of the loaded laws) as its source is."""
    return bool(kernel_cache.cached_signatures(arm_kernel().run_steps))


def load_here(robot: str = robots.DEFAULT) -> str:
    """Load (or compile) the kernel `robot` runs on in this process; say which happened."""
    arm = robot != robots.DEFAULT
    run_steps = arm_kernel().run_steps if arm else integrator.run_steps
    misses = run_steps.stats.cache_misses.total()
    simulate(SimulationConfig.for_robot(robot, duration=0.01, window_start=0.0))
    return FROM_CACHE if run_steps.stats.cache_misses.total() == misses else IN_PROCESS


class KernelWarmUp:
    """Loads the kernel on a thread of its own, from its start; `done` says when it is.

    Args:
        child_command: the child that compiles the kernel when it is not cached.
        cached: says whether it is (default `kernel_cached`).
        arm: then load the arm kernel too (compiled in a child of its own if not cached);
            `arm_result` says how.
    """

    def __init__(
        self,
        child_command: Sequence[str] | None = None,
        cached: Callable[[], bool] = kernel_cached,
        arm: bool = False,
    ):
        self._child_command = list(child_command or (*CHILD_COMMAND, *loaded_law_files()))
        self._child: subprocess.Popen | None = None
        self._closed = False
        self._lock = threading.Lock()  # guards _child and _closed
        self.result: Future[WarmUp] = Future()
        self.arm_result: Future[WarmUp] = Future()
        self.compiling = not cached()
        self.arm_compiling = arm and not arm_kernel_cached()
        # Before any run can start, so none compiles a copy of its own.
        if self.compiling:
            compile_wait.close(compile_wait.PUMA560)
        if self.arm_compiling:
            compile_wait.close(compile_wait.ARM)
        self._arm = arm
        threading.Thread(target=self._run, name="kernel-warm-up", daemon=True).start()

    def done(self) -> bool:
        return self.result.done()

    def close(self) -> None:
        """Stop a child still compiling (its partial work is lost, the cache stays valid)."""
        with self._lock:
            self._closed = True
            child = self._child
        if child is not None and child.poll() is None:
            child.kill()

    def _run(self) -> None:
        self._warm(self.result, self.compiling, self._child_command, robots.DEFAULT)
        if self._arm:
            command = [*ARM_CHILD_COMMAND, *loaded_law_files()]
            self._warm(self.arm_result, self.arm_compiling, command, ARM_ROBOT)

    def _warm(self, result: Future, compiling: bool, command: list[str], robot: str) -> None:
        """Compile one kernel in a child if it is not cached, then load it here."""
        kernel = compile_wait.PUMA560 if robot == robots.DEFAULT else compile_wait.ARM
        started = time.perf_counter()
        try:
            compiled_in_child = compiling and self._compile_in_child(command, kernel)
            if self._closed:  # stopped meanwhile: compiling here is not wanted either
                result.cancel()
                return
            how = load_here(robot)
            if compiled_in_child and how == FROM_CACHE:
                how = IN_CHILD
            result.set_result(WarmUp(how, time.perf_counter() - started))
        except BaseException as error:  # noqa: BLE001 - handed to whoever waits
            result.set_exception(error)
        finally:
            compile_wait.reopen(kernel)

    def _compile_in_child(self, command: list[str], kernel: str) -> bool:
        with self._lock:
            if self._closed:
                return False
            self._child = subprocess.Popen(
                command,
                cwd=_PACKAGE_ROOT,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
        try:
            _, stderr = self._child.communicate(timeout=CHILD_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._child.kill()
            self._child.communicate()
            log.warning(
                "the kernel's compile took over %.0f s in its child process; compiling it here",
                CHILD_TIMEOUT_S,
            )
            return False
        finally:
            compile_wait.reopen(kernel)  # runs may go: it is in the cache, or they compile it
        if self._child.returncode != 0:
            if self._closed:  # `close` killed it: nothing failed, and nothing compiles here
                return False
            log.warning(
                "the kernel's child compile failed (exit %s); compiling it here: %s",
                self._child.returncode,
                stderr.decode(errors="replace")[-500:],
            )
            return False
        return True


def loaded_law_files() -> tuple[str, ...]:
    """The files of the user laws loaded here, for a child process to load them too."""
    laws = sys.modules.get("sims.laws")  # None: never imported, no law loaded
    return tuple(os.path.abspath(law.path) for law in laws.loaded()) if laws else ()


def main(arm: bool = False) -> None:
    """Compile or load the kernel (the arm kernel with `arm`), with the law files named on
    the command line."""
    if len(sys.argv) > 1:
        from sims.laws import load_laws

        load_laws(sys.argv[1:])
    started = time.perf_counter()
    how = load_here(ARM_ROBOT if arm else robots.DEFAULT)
    name = "arm kernel" if arm else "simulation kernel"
    print(f"{name} {how} in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
