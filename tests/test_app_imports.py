"""The app's modules import one another in layers (`app/__init__.py`, docs/layout.md): no
module reaches itself again, and a folder's modules import only their own folder's and
those of the folders below it.

Every module under `app/` (its folders included), every import of an app module (absolute
or relative, type-checking and function-level ones included)."""

from __future__ import annotations

import ast
from pathlib import Path

from numba.core.compiler_lock import global_compiler_lock

ROOT = Path(__file__).resolve().parent.parent
# The folders of `app/`, top down; the modules beside them (server, session, lecture,
# replay) sit above them all.
FOLDERS = ("widgets", "panels", "sharing", "views", "runtime")


def module_name(path: Path, root: Path) -> str:
    """`app/views/scene.py` -> "app.views.scene"; a package's `__init__.py` -> its name."""
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def local_imports(root: Path = ROOT, package: str = "app") -> dict[str, set[str]]:
    """Each module of `package` under `root` and the modules of `package` it imports."""
    modules = {module_name(path, root): path for path in (root / package).rglob("*.py")}

    def module_of(name: str) -> str | None:
        """The module `name` is, or the nearest package that holds it."""
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    imports = {}
    for name, path in modules.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found: set[str | None] = set()
        # Under numba's compiler lock: CPython 3.11's parser keeps one recursion count for
        # all threads, and numba parses source as it compiles (docs/reliability.md).
        with global_compiler_lock:
            tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found |= {module_of(a.name) for a in node.names if a.name.split(".")[0] == package}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[: len(here.split(".")) - node.level + 1]
                    source = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    source = node.module or ""
                if source.split(".")[0] != package:
                    continue
                for alias in node.names:  # a submodule by its own name, else the module
                    submodule = f"{source}.{alias.name}"
                    found.add(submodule if submodule in modules else module_of(source))
        imports[name] = {module for module in found if module not in (None, name)}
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


def circles(imports: dict[str, set[str]]) -> list[list[str]]:
    return [c for c in (circle_through(m, imports) for m in sorted(imports)) if c]


def test_no_app_module_imports_itself_through_others():
    imports = local_imports()
    # The graph is the app's: its folders' modules and the server's imports are in it.
    assert "app.session" in imports["app.server"]
    assert "app.runtime.viser_compat" in imports["app.server"]
    assert "app.views.scene" in imports
    found = circles(imports)
    assert not found, " ; ".join(" -> ".join(c) for c in found)


def folder_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in FOLDERS else None


def test_each_folder_imports_only_its_own_and_the_folders_below_it():
    upward = []
    for module, imported in sorted(local_imports().items()):
        folder = folder_of(module)
        if folder is None:
            continue
        below = FOLDERS[FOLDERS.index(folder) :]
        upward += [f"{module} -> {m}" for m in sorted(imported) if folder_of(m) not in below]
    assert not upward, "; ".join(upward)


def test_a_circle_through_a_folder_and_a_relative_import_is_found(tmp_path):
    for relative, text in {
        "pkg/__init__.py": "",
        "pkg/a.py": "from pkg.sub import b\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/b.py": "def late():\n    from .c import f\n",
        "pkg/sub/c.py": "import pkg.a\n",
        "pkg/d.py": "from pkg import a\n",
    }.items():
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_text(text)
    imports = local_imports(tmp_path, "pkg")
    assert imports["pkg.d"] == {"pkg.a"}
    assert ["pkg.a", "pkg.sub.b", "pkg.sub.c", "pkg.a"] in circles(imports)
