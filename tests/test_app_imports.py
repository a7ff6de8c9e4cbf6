"""The app's modules import one another in layers: no module reaches itself again."""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parent.parent / "app"


def local_imports() -> dict[str, set[str]]:
    """Each app module's imports of app modules, type-checking ones included."""
    modules = {path.stem: path for path in APP.glob("*.py")}
    imports = {}
    for name, path in modules.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                found |= (
                    {node.module.split(".")[0]}
                    if node.module
                    else {alias.name for alias in node.names}
                )
        imports[name] = found & set(modules)
    return imports


def circle_through(start: str, imports: dict[str, set[str]]) -> list[str] | None:
    """A chain of imports from `start` back to itself, None if there is none."""
    paths, seen = [[start]], set()
    while paths:
        path = paths.pop()
        for module in imports[path[-1]]:
            if module == start:
                return [*path, start]
            if module not in seen:
                seen.add(module)
                paths.append([*path, module])
    return None


def test_no_app_module_imports_itself_through_others():
    imports = local_imports()
    circles = [c for c in (circle_through(m, imports) for m in sorted(imports)) if c]
    assert not circles, " ; ".join(" -> ".join(c) for c in circles)
