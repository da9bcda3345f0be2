"""Code provenance for rerun triggers: Snakemake notices edits to a rule's script but not to
the library modules that script imports, so every rule takes the hash of those modules as a
param. `code_for(script)` finds them from the script's import statements (parsed, followed
transitively), so the list cannot drift from the code."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

SRC = Path(__file__).resolve().parent

_IMPORTS: dict[tuple[str, bytes], frozenset[str]] = {}


def module_file(name: str, root: Path = SRC) -> Path | None:
    """The file of module `name` (dotted, starting with the package `root` names, e.g.
    "webcam3d.sync.search"): its package's __init__.py or its .py file (a package wins,
    as in Python's import system); None when the package has no such module."""
    parts = name.split(".")
    if parts[0] != root.name:
        return None
    base = root.joinpath(*parts[1:])
    for f in (base / "__init__.py", base.with_suffix(".py") if len(parts) > 1 else None):
        if f is not None and f.is_file():
            return f
    return None


def _module_name(path: Path, root: Path) -> tuple[str, bool] | None:
    """(dotted name, is a package) of a file inside `root`, or None for a file outside it."""
    try:
        rel = path.resolve().relative_to(root.resolve())
    except ValueError:
        return None
    parts = [root.name, *rel.with_suffix("").parts]
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _from_base(node: ast.ImportFrom, here: tuple[str, bool] | None) -> str | None:
    """Absolute module name of a `from X import ...` statement (relative ones resolved
    against the file's package); None for a relative import outside the package."""
    if node.level == 0:
        return node.module
    if here is None:
        return None
    name, is_package = here
    package = name.split(".") if is_package else name.split(".")[:-1]
    if node.level - 1 >= len(package):
        return None
    package = package[: len(package) - (node.level - 1)]
    return ".".join(package + ([node.module] if node.module else []))


def _with_parents(name: str) -> set[str]:
    """"a.b.c" -> {"a", "a.b", "a.b.c"}: importing a module runs its packages' __init__."""
    parts = name.split(".")
    return {".".join(parts[: i + 1]) for i in range(len(parts))}


def imported_modules(path: Path, root: Path = SRC) -> frozenset[str]:
    """Names of the modules of package `root` that the file at `path` imports directly:
    every import statement, also inside functions; `from P import x` counts P.x when that
    is a module; the packages holding each module count too. Parsed once per content."""
    path = Path(path)
    data = path.read_bytes()
    key = (f"{root}|{path.resolve()}", hashlib.sha256(data).digest())
    if key not in _IMPORTS:
        here = _module_name(path, root)
        names: set[str] = set()
        for node in ast.walk(ast.parse(data, filename=str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and (base := _from_base(node, here)):
                names.add(base)
                names.update(f"{base}.{a.name}" for a in node.names if a.name != "*")
        ours = {n for n in names if n.split(".")[0] == root.name and module_file(n, root)}
        _IMPORTS[key] = frozenset(p for n in ours for p in _with_parents(n) if module_file(p, root))
    return _IMPORTS[key]


def reached_files(script: str | Path, root: Path = SRC) -> list[Path]:
    """The files of package `root` that `script` reaches through imports, transitively,
    sorted by path (the script itself only when it is one of them)."""
    seen: dict[str, Path] = {}
    todo = [Path(script)]
    while todo:
        for name in imported_modules(todo.pop(), root):
            if name not in seen:
                seen[name] = f = module_file(name, root)
                todo.append(f)
    return sorted(seen.values())


def code_for(script: str | Path, root: Path = SRC) -> str:
    """Short hash of the path (relative to `root`'s parent) and source of every module of
    package `root` that `script` reaches (reached_files)."""
    h = hashlib.sha256()
    for f in reached_files(script, root):
        h.update(f.relative_to(root.parent).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()[:16]

