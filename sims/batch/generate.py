"""`python -m sims.batch.generate`: write the generated parts of the batch kernel.

- `sims.batch.vector_laws.dynamics`: the body of `sims.robots.puma560.dynamics.dynamics` with
  the vector sin and cos (regenerate after `python -m sims.robots.puma560.generate_dynamics`);
- `sims/batch/kernel_libm.py`: `sims/batch/kernel.py` with its one dispatch line importing
  `sims.batch.libm_laws` instead of `sims.batch.vector_laws`.

A kernel for another law set is made the same way: `kernel_text(module)` is the kernel
importing its plant and law functions from `module` (see docs/batch.md).
`tests/test_batch_kernel.py` checks that the written files are current.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

from sims.robots.puma560 import dynamics as puma560_dynamics

HERE = Path(__file__).parent
DISPATCH_LINE = "from sims.batch import vector_laws as laws  # the dispatch (sims.batch.generate)"
BEGIN, END = "    # GENERATED-DYNAMICS\n", "    # END-GENERATED-DYNAMICS\n"


def dynamics_body() -> str:
    """The statements of the closed-form dynamics, np.sin / np.cos -> the vector ones."""
    source = inspect.getsource(puma560_dynamics.dynamics)
    body = source[source.index('"""', source.index('"""') + 3) + 4 :]
    return re.sub(r"\bnp\.(sin|cos)\(", r"\1(", body)


def vector_laws_text() -> str:
    text = (HERE / "vector_laws.py").read_text()
    start, stop = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[:start] + dynamics_body() + text[stop:]


def kernel_text(module: str) -> str:
    """`kernel.py` importing its plant and law functions from `module`."""
    text = (HERE / "kernel.py").read_text()
    if DISPATCH_LINE not in text:
        raise RuntimeError("sims/batch/kernel.py lost its dispatch line")
    return text.replace(DISPATCH_LINE, f"from {module.rpartition('.')[0]} import "
                        f"{module.rpartition('.')[2]} as laws  # generated: do not edit")


def main() -> None:
    (HERE / "vector_laws.py").write_text(vector_laws_text())
    (HERE / "kernel_libm.py").write_text(kernel_text("sims.batch.libm_laws"))


if __name__ == "__main__":
    main()
