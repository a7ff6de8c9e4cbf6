"""The batch kernel's plant and law functions with libm math: the scalar kernel's own
(`sims.integrator`, `sims.controllers.kernel`), so that `sims.batch.kernel_libm` computes
every run exactly as `sims.integrator.run_steps` does, bit for bit."""

from __future__ import annotations

import sys

from sims.controllers.kernel import control, sampled_state_rates, state_rates
from sims.integrator import KERNEL_MODULES
from sims.integrator import _acceleration as acceleration
from sims.integrator import _rk4_combine as rk4_combine
from sims.integrator import _stage as stage
from sims.robots.puma560.dynamics import dynamics

FLAGS: set[str] = set()  # run_steps' own: no fast-math (sims.plumbing.vector3)
RECORD_OPTIONS: dict = {}  # the metrics' accumulation compiled apart, as `sims.metrics` does it
VECTOR = False
SOURCES = (sys.modules[__name__], *KERNEL_MODULES)  # what a kernel on these compiles from

__all__ = ["FLAGS", "RECORD_OPTIONS", "SOURCES", "VECTOR", "acceleration", "control", "dynamics",
           "rk4_combine", "sampled_state_rates", "stage", "state_rates"]  # fmt: skip
