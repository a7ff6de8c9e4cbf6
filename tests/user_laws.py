"""Helpers of the user-law tests: load laws in this process and put the tables back after,
so that the rest of the suite sees the built-ins only; write small law files."""

from __future__ import annotations

import contextlib
import textwrap
from collections.abc import Iterator
from pathlib import Path

from sims import controllers, integrator, parameters
from sims.laws import registry

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

HEADER = """
from sims.laws import param, switch

NAME = "{name}"
TITLE = "A test law"
STATES = 0
PARAMETERS = (param("k", "Gain", "k", "1/s", low=0.0, high=100.0, default=10.0, words="gain"),)
"""


@contextlib.contextmanager
def laws_loaded_here() -> Iterator[None]:
    """Whatever laws the block loads are gone from the tables after it."""
    names = ("TABLE", "ALL_CONTROLLERS", "RIVALS")
    saved = {name: getattr(controllers, name) for name in names}
    dicts = [
        controllers.BY_NAME,
        controllers.CONTROLLER_NAMES,
        controllers.COLOURS,
        controllers.CODES,
        parameters.BY_NAME,
    ]
    saved_dicts = [dict(d) for d in dicts]
    table, controller_row = parameters.PARAMETERS, parameters.BY_NAME["controller"]
    run_steps, laws = integrator.run_steps, dict(registry._laws)
    try:
        yield
    finally:
        back = {id(getattr(controllers, name)): saved[name] for name in names}
        back[id(parameters.PARAMETERS)] = table
        back[id(parameters.BY_NAME["controller"])] = controller_row
        registry._rebind(back)
        for name, value in saved.items():
            setattr(controllers, name, value)
        parameters.PARAMETERS = table
        for d, old in zip(dicts, saved_dicts):
            d.clear()
            d.update(old)
        integrator.run_steps = run_steps
        registry._laws.clear()
        registry._laws.update(laws)


def law_file(folder: Path, body: str, name: str = "testlaw", header: str = HEADER) -> Path:
    """A law file `folder/<name>.py`: the usual declarations, then `body`."""
    path = folder / f"{name}.py"
    path.write_text(header.format(name=name) + textwrap.dedent(body))
    return path
