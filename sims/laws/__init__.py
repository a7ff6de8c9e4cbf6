"""User control laws: one Python file each, compiled into the simulation kernel.

    import sims.laws
    row = sims.laws.load_law("examples/nftsmc.py")   # before importing sims.study, app ...
    sims.simulate(sims.SimulationConfig(controller=row.name))

A law file declares NAME, TITLE, PARAMETERS (`param` rows), STATES and a per-joint
`control` in the subset of Python numba compiles (a function it calls: `@helper`);
docs/laws.md says how. Loading it adds a row to `sims.controllers.TABLE`, a config group
named NAME, the gains' rows to `sims.parameters.PARAMETERS`, and makes
`sims.integrator.run_steps` a generated kernel with every loaded law compiled in
(`sims.laws.kernel_module`; cached on disk). Laws are code: they load only from the
command line of whoever starts the process (`--law FILE`) or from Python, never from a
config or a link.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from collections.abc import Sequence
from pathlib import Path

from sims import controllers
from sims.controllers.switching import sig, switch
from sims.laws import kernel_module, registry
from sims.laws.declaration import LawError, LawFile, LawParameter, helper, param, read_law

__all__ = [
    "LawError",
    "LawFile",
    "LawParameter",
    "helper",
    "law_files",
    "load_law",
    "load_law_source",
    "load_laws",
    "loaded",
    "param",
    "sig",
    "switch",
    "sources",
]


def load_law(path: str | Path) -> controllers.Controller:
    """Load a law file and register it (again for a file already loaded: its row).

    Raises:
        LawError: the file cannot be read, a declaration is missing or malformed, or numba
            cannot compile the law (one line: the file, the line, numba's reason).
    """
    try:
        source = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise LawError(
            path, f"cannot read it ({getattr(error, 'strerror', None) or error})"
        ) from None
    return load_law_source(source, str(path))


def load_law_source(source: str, path: str) -> controllers.Controller:
    """Load a law from its source (what Dask workers get); `path` names it in errors."""
    digest = hashlib.sha256(source.encode()).hexdigest()
    for law in registry.loaded():
        if law.source == source:
            return controllers.controller(law.name)
    where = kernel_module.folder(source)
    copy = where / "law.py"
    kernel_module.write_once(copy, source)
    law = read_law(path, source, copy, f"sims_law_{digest[:16]}", taken=controllers.ALL_CONTROLLERS)
    return registry.register(law)


def law_files(argv: Sequence[str] | None) -> list[str]:
    """The files of every `--law FILE` (or `--law=FILE`) in a command line, wherever they
    stand: read before the command's parser is built, whose choices name the laws."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--law", action="append", default=[])
    return parser.parse_known_args(sys.argv[1:] if argv is None else list(argv))[0].law


def load_laws(paths: Sequence[str]) -> tuple[str, ...]:
    """Load the law files of a command line; their names. A bad one raises LawError, a one-line
    ConfigError."""
    return tuple(load_law(path).name for path in paths)


def loaded() -> tuple[LawFile, ...]:
    """The laws loaded in this process, in the order of their codes."""
    return registry.loaded()


def sources() -> tuple[tuple[str, str], ...]:
    """(path, source) of every loaded law: what another process needs to load the same."""
    return tuple((law.path, law.source) for law in registry.loaded())
