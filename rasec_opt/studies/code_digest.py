"""Which code a solver's episodes run, as a digest: a study's kept episodes are reused
only while it is unchanged (:mod:`.cells`).

What counts: the problem files, the presets, and the modules an episode's task
(:mod:`rasec_opt.bench_task`) and the solver's own module import, followed import by
import (read with :mod:`ast`, as ``tests/test_layers.py`` reads them; imports under
``if TYPE_CHECKING:`` never run and are left out), with the packages' ``__init__``
files on the way and every module of a registry package that imports all of its own
(the robots). The solvers' package imports all solvers only to register them; of
those only the episode's own solver and what it imports count. A change to ``route``
then leaves the kept episodes of RASEC or ``grid_exact`` valid, a change to the
planner or the GP starts every cell afresh, and a change to the benchmark's tables or
figures none. ``tests/test_shapes_run.py`` checks, with a profiler, that every module
an episode calls into is counted.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["code_digest", "solver_digest", "solver_digest_now", "solver_files"]

_ROOT = Path(__file__).resolve().parents[2]
#: where an episode starts (the task a worker runs) besides the solver's own module
_ROOTS = ("rasec_opt.bench_task", "rasec_opt.version")
#: packages whose ``__init__`` imports every module of theirs by name only to register them (the
#: facade's lazy names; the solvers, of which the episode's own is a root): not followed
_REGISTERS_ONLY = ("rasec_opt", "rasec_opt.solvers")
_DATA = ("problems", "solvers")


def _skip(rel: str) -> bool:
    return "__pycache__" in rel or rel.endswith(".pyc") or rel.startswith("rasec_opt/studies/")


def _module_file(root: Path, dotted: str) -> Path | None:
    base = root / dotted.replace(".", "/")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return base.with_suffix(".py") if base.with_suffix(".py").is_file() else None


def _imports(path: Path, dotted: str) -> set[str]:
    """Every ``rasec_opt`` module (or name in one) that ``path`` imports, anywhere in it."""
    pkg = dotted if path.name == "__init__.py" else dotted.rpartition(".")[0]
    out: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names}
    return {m for m in out if m == "rasec_opt" or m.startswith("rasec_opt.")}


def _runtime_nodes(tree: ast.AST):
    """Every node but those under ``if TYPE_CHECKING:`` (imports for the type checker, never run)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                todo += child.orelse
            else:
                todo.append(child)


def _dotted(root: Path, p: Path) -> str:
    rel = p.relative_to(root).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def solver_files(module: str | None, root: Path | None = None) -> list[Path]:
    """The files the episodes of the solver in ``module`` (e.g. ``rasec_opt.solvers.route``) depend
    on, sorted; ``module`` None: every file of the library but the studies."""
    root = Path(root or _ROOT)
    lib = sorted(p for p in (root / "rasec_opt").rglob("*.py") if not _skip(p.relative_to(root).as_posix()))
    if module is None:
        files = set(lib)
    else:
        files = set()
        todo = [module, *_ROOTS]
        seen: set[str] = set()
        while todo:
            m = todo.pop()
            f = None if m in seen else _module_file(root, m)
            seen.add(m)
            if f is None:
                continue  # a name inside a module, not a module; or seen
            files.add(f)
            parts = m.split(".")
            todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # the packages on the way run too
            todo += _imports(f, m)
            if f.name == "__init__.py" and m not in _REGISTERS_ONLY and "import_module(" in f.read_text("utf-8"):
                todo += [_dotted(root, p) for p in lib if p.parent == f.parent]  # a registry importing them all
    data = [p for top in _DATA for p in (root / top).rglob("*") if p.is_file() and not _skip(p.as_posix())]
    return sorted(files | set(data))


def _digest(root: Path, files: list[Path]) -> str:
    h = hashlib.sha256()
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def code_digest(root: Path | None = None) -> str:
    """16 hex digits of SHA-256 over every file any episode may depend on (paths and bytes)."""
    root = Path(root or _ROOT)
    return _digest(root, solver_files(None, root))


def solver_digest_now(solver: str, root: Path | None = None) -> str:
    """The digest of the files the episodes of registered solver ``solver`` depend on
    (:func:`solver_files`), read from the files now."""
    from ..solvers import solver_class

    root = Path(root or _ROOT)
    return _digest(root, solver_files(solver_class(solver).__module__, root))


#: :func:`solver_digest_now`, read once per process (the code this process and its workers run)
solver_digest = lru_cache(maxsize=64)(solver_digest_now)
