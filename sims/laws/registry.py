"""A user law as a row of `sims.controllers.TABLE`, its gains a config group, its gains'
rows in `sims.parameters.PARAMETERS`, and the kernel of the loaded set of laws.

What lists controllers or parameters derives from those tables. They are tuples: the
registration rebinds the names in `sims.controllers` and `sims.parameters`, and every
module of `sims`, `app` and `bench` already imported that bound the old tuple by name
(`from sims.controllers import TABLE`), so that they all see the law. A module computes
anything else from the tables when it is imported: load laws before importing those (the
command lines do it first thing).
"""

from __future__ import annotations

import dataclasses
import sys
import threading
from types import ModuleType
from typing import Any

import numpy as np

from sims import controllers, integrator, parameters
from sims.laws import kernel_module
from sims.laws.declaration import LawFile

# Colours of user laws in the order they load, after the built-ins' (matplotlib's tab10).
COLOURS = ("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
REBOUND_PACKAGES = ("sims", "app", "bench")
BUILTIN_RUN_STEPS = integrator.run_steps

_laws: dict[int, LawFile] = {}  # by kernel code


def law_file(code: int) -> LawFile:
    """The user law of a kernel code (the generated dispatch binds its functions)."""
    return _laws[code]


def loaded() -> tuple[LawFile, ...]:
    """The user laws loaded in this process, in the order of their codes."""
    return tuple(_laws[code] for code in sorted(_laws))


def gains_class(law: LawFile) -> type:
    """A frozen dataclass of the law's gains, importable as sims.laws.registry.<name>
    (pickles of configs find it by that name in a process that loaded the law)."""
    name = f"{law.name.title().replace('_', '')}Gains"
    fields = [(p.name, float, dataclasses.field(default=p.default)) for p in law.parameters]
    made = dataclasses.make_dataclass(name, fields, frozen=True)
    made.__module__ = __name__
    made.__doc__ = f"{law.title}: the gains of the user law {law.name} ({law.path})."
    setattr(sys.modules[__name__], name, made)
    return made


def register(law: LawFile) -> controllers.Controller:
    """Add the law to the tables and make `sims.integrator.run_steps` the kernel of every
    loaded law."""
    names = tuple(p.name for p in law.parameters)
    code = len(controllers.TABLE)
    row = controllers.Controller(
        law.name,
        code,
        law.title,
        law.colour or COLOURS[len(_laws) % len(COLOURS)],
        gains_class(law),
        tuple(p.row(law.name) for p in law.parameters),
        law.tuned,
        states=law.states,
        adaptive=False,
        proposed=False,
        paper=False,
        switching=law.switching,
        pack=lambda g: np.array([getattr(g, n) for n in names]),
        check=_no_relations,
        equation=law.equation,
        user_law=law,
    )
    old = {name: getattr(controllers, name) for name in ("TABLE", "ALL_CONTROLLERS", "RIVALS")}
    controllers.register(row)
    _laws[code] = law
    old_table, old_controller_row = parameters.refresh()
    _rebind(
        {id(value): getattr(controllers, name) for name, value in old.items()}
        | {
            id(old_table): parameters.PARAMETERS,
            id(old_controller_row): parameters.BY_NAME["controller"],
        }
    )
    _build_kernel()
    return row


def _no_relations(gains: Any) -> None:
    """A user law's gains have their ranges and no relations between them."""


def _rebind(new_by_old_id: dict[int, Any]) -> None:
    for module_name, module in list(sys.modules.items()):
        if module is None or module_name.split(".")[0] not in REBOUND_PACKAGES:
            continue
        for attribute, value in list(vars(module).items()):
            if id(value) in new_by_old_id and not attribute.startswith("__"):
                setattr(module, attribute, new_by_old_id[id(value)])


def law_set() -> tuple[tuple[tuple[int, int, int, bool], ...], tuple[str, ...]]:
    """The loaded laws as `sims.laws.kernel_module.build` takes them: (code, parameters,
    states, has initial_states) per law, and their sources."""
    laws = loaded()
    shape = tuple(
        (code, len(law.parameters), law.states, law.initial is not None)
        for code, law in zip(sorted(_laws), laws)
    )
    return shape, tuple(law.source for law in laws)


def _build_kernel() -> None:
    module = kernel_module.build(*law_set())
    integrator.run_steps = module.run_steps


def arm_kernel() -> ModuleType:
    """The arm kernel of every loaded law (`sims.arm.integrator` without user laws),
    built on first use after a law loads."""
    from sims.arm import integrator as builtin

    if not _laws:
        return builtin
    shape, sources = law_set()
    with _arm_lock:  # the runs of a comparison ask at once, from their threads
        if shape not in _arm_kernels:
            _arm_kernels[shape] = kernel_module.build_arm(shape, sources)
        return _arm_kernels[shape]


_arm_kernels: dict[tuple, ModuleType] = {}
_arm_lock = threading.Lock()
