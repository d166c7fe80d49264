"""Small modules with one job: every rasec_opt module is at most 450 lines, and no function takes
more than 8 parameters (values that travel together go in one small dataclass).

The known offenders below are being split; the list may only shrink: an entry that no longer
offends fails here too, so it is struck off when its function is fixed.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "rasec_opt"
MAX_LINES = 450
MAX_PARAMS = 8

#: module -> line count allowed for now (none: every module fits)
KNOWN_LONG_MODULES: dict[str, int] = {}

#: "module:function" -> its parameter count today (self and cls not counted, *args/**kwargs not counted)
KNOWN_LONG_SIGNATURES: dict[str, int] = {}


def _modules() -> list[Path]:
    return sorted(PKG.rglob("*.py"))


def _name(path: Path) -> str:
    return path.relative_to(PKG).as_posix()


def _param_count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [p.arg for p in (*a.posonlyargs, *a.args)]
    if names and names[0] in ("self", "cls"):
        names = names[1:]
    return len(names) + len(a.kwonlyargs)


def long_signatures() -> dict[str, int]:
    out = {}
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _param_count(node) > MAX_PARAMS:
                out[f"{_name(path)}:{node.name}"] = _param_count(node)
    return out


def test_every_module_is_at_most_450_lines():
    lengths = {_name(p): len(p.read_text(encoding="utf-8").splitlines()) for p in _modules()}
    too_long = {m: n for m, n in lengths.items() if n > KNOWN_LONG_MODULES.get(m, MAX_LINES)}
    assert not too_long, f"modules over {MAX_LINES} lines (split them): {too_long}"
    fixed = [m for m in KNOWN_LONG_MODULES if lengths.get(m, 0) <= MAX_LINES]
    assert not fixed, f"now at most {MAX_LINES} lines: strike {fixed} off KNOWN_LONG_MODULES"


def test_no_function_takes_more_than_8_parameters():
    found = long_signatures()
    new = {f: n for f, n in found.items() if n > KNOWN_LONG_SIGNATURES.get(f, MAX_PARAMS)}
    assert not new, f"functions with more than {MAX_PARAMS} parameters (group them in a dataclass): {new}"
    fixed = [f for f in KNOWN_LONG_SIGNATURES if f not in found]
    assert not fixed, f"now at most {MAX_PARAMS} parameters: strike {fixed} off KNOWN_LONG_SIGNATURES"


def test_the_checker_counts_parameters():
    fn = ast.parse("def f(self, a, b, /, c, *args, d, e=1, **kw): pass").body[0]
    assert _param_count(fn) == 5
