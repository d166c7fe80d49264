"""The import graph of rasec_opt follows the layer order of rasec_opt/layers.py."""

from __future__ import annotations

import ast
from pathlib import Path

from rasec_opt.layers import LAYERS, flow_line, layer_of, markdown_table

PKG = Path(__file__).resolve().parent.parent / "rasec_opt"
DOCS_INDEX = PKG.parent / "docs" / "index.md"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(target module, imported names, line) of every import in a module, lazy ones included."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            if node.module is None:  # from . import x: each x is a module
                out += [(f"{target}.{n}", [], node.lineno) for n in names]
            else:
                out.append((target, names, node.lineno))
    return [(t, n, ln) for t, n, ln in out if t == "rasec_opt" or t.startswith("rasec_opt.")]


MODULES = _modules()
GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _resolve(target: str) -> str:
    """The module a dotted target names (an attribute import resolves to its module)."""
    while target not in MODULES and "." in target:
        target = target.rsplit(".", 1)[0]
    return target


def test_every_module_has_a_layer():
    missing = [m for m in MODULES if m != "rasec_opt" and layer_of(m) is None]
    assert not missing, f"modules without a layer in rasec_opt/layers.py: {missing}"
    listed = {mod for _, mods in LAYERS for mod in mods}
    present = {m.split(".")[1] for m in MODULES if m != "rasec_opt"}
    assert listed == present, f"rasec_opt/layers.py lists modules not in the tree: {sorted(listed - present)}"


def _upward(graph) -> list[str]:
    bad = []
    for mod, imps in graph.items():
        if mod == "rasec_opt":
            continue
        mine = layer_of(mod)
        for target, _, line in imps:
            t = _resolve(target)
            theirs = layer_of(t)
            if theirs is None or theirs > mine:
                bad.append(f"{mod}:{line}: {mod} (layer {mine + 1}) imports "
                           f"{t} (layer {None if theirs is None else theirs + 1})")
    return bad


def test_imports_only_downward():
    bad = _upward(GRAPH)
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_no_import_cycle():
    edges = {m: sorted({_resolve(t) for t, _, _ in imps} - {m}) for m, imps in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in edges.get(m, []):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                cyc = visit(n)
                if cyc:
                    return cyc
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            cyc = visit(m)
            assert cyc is None, "import cycle: " + " -> ".join(cyc)


def test_no_private_names_across_modules():
    bad = []
    for mod, imps in GRAPH.items():
        for target, names, line in imps:
            if _resolve(target) != mod:
                bad += [f"{mod}:{line}: {n} from {target}" for n in names if n.startswith("_")]
    assert not bad, "private names imported from another module:\n" + "\n".join(bad)


def test_the_checker_sees_an_upward_import():
    fake = {"rasec_opt.planner": [("rasec_opt.metrics", ["prf1"], 1), ("rasec_opt.gp", ["GridGP"], 2)]}
    assert _upward(fake) == ["rasec_opt.planner:1: rasec_opt.planner (layer 5) imports rasec_opt.metrics (layer 6)"]


def test_docs_index_shows_the_table():
    assert markdown_table() in DOCS_INDEX.read_text(), (
        "docs/index.md: the module table differs from rasec_opt/layers.py; run `python docs/gen_layers.py`"
    )


def test_readme_shows_the_layer_order():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    start = readme.index("<!-- layers:start")
    block = readme[start:readme.index("<!-- layers:end -->")].split("\n")[1:]
    assert "\n".join(block).strip() == flow_line(), "README's layer line is stale: copy rasec_opt.layers.flow_line()"
