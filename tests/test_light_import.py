"""`import rasec_opt` and `rasec-opt --help` load no heavy library; the lazy exports are complete."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import rasec_opt

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numpy", "scipy", "matplotlib", "casadi", "cvxpy", "pinocchio", "rich", "scipy.signal", "scipy.stats",
         "scipy.ndimage")


def _loaded_after(code: str) -> list[str]:
    prog = f"import sys, json\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", prog], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_and_help_load_no_heavy_library():
    assert _loaded_after("import rasec_opt") == []
    help_code = ("import contextlib, io\nfrom rasec_opt.cli import main\n"
                 "with contextlib.redirect_stdout(io.StringIO()):\n"
                 "    try:\n        main(['--help'])\n    except SystemExit:\n        pass")
    assert _loaded_after(help_code) == []


def test_a_planner_loads_no_optional_heavy_library():
    loaded = _loaded_after("from rasec_opt import Planner\np = Planner('paper_two_rings', preset='rasec')\n"
                           "p.tell(p.ask().point_mm, 0.5)\np.ask()")
    # every solver module is imported (they register themselves): none may import these at module level
    assert not {"casadi", "cvxpy", "pinocchio", "matplotlib", "scipy.signal", "scipy.stats", "scipy.ndimage"} & set(loaded), loaded


def test_every_export_resolves_and_is_listed_for_type_checkers():
    tree = ast.parse((ROOT / "rasec_opt" / "__init__.py").read_text())
    checked = {a.asname or a.name: node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
               and node.level == 1 for a in node.names}
    assert checked == rasec_opt._WHERE
    assert sorted(rasec_opt.__all__) == sorted(rasec_opt._WHERE)
    for name, module in rasec_opt._WHERE.items():
        obj = getattr(rasec_opt, name)
        assert obj is getattr(__import__(f"rasec_opt.{module}", fromlist=[name]), name)


def _untyped(qual: str, fn) -> list[str]:
    import inspect

    sig = inspect.signature(fn)
    out = [f"{qual}({n})" for n, p in sig.parameters.items() if n not in ("self", "cls")
           and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and not qual.endswith("__init__"):
        out.append(f"{qual} -> ?")
    return out


def test_every_export_is_documented_and_typed():
    """The public API (the names of ``rasec_opt``) says what it is for and what it takes: a docstring
    for every name, public method and property, and an annotation for every parameter and return."""
    import inspect

    undocumented, untyped = [], []
    for name in rasec_opt.__all__:
        obj = getattr(rasec_opt, name)
        if not (inspect.getdoc(obj) or "").strip():
            undocumented.append(name)
        if inspect.isfunction(obj):
            untyped += _untyped(name, obj)
        if not inspect.isclass(obj):
            continue
        for attr, v in vars(obj).items():
            if attr.startswith("_") and attr != "__init__":
                continue
            if isinstance(v, property):
                undocumented += [f"{name}.{attr}"] if not (inspect.getdoc(v) or "").strip() else []
                untyped += [f"{name}.{attr} -> ?"] if v.fget and "return" not in v.fget.__annotations__ else []
                continue
            fn = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
            if inspect.isfunction(fn):
                undocumented += [f"{name}.{attr}"] if attr != "__init__" and not inspect.getdoc(getattr(obj, attr)) else []
                untyped += _untyped(f"{name}.{attr}", fn)
    assert not undocumented, f"no docstring: {undocumented}"
    assert not untyped, f"not annotated: {untyped}"


def test_every_export_is_on_the_api_page():
    import re

    page = (ROOT / "docs" / "api.md").read_text()
    listed = set(re.findall(r"^::: rasec_opt\.(\w+)$", page, flags=re.MULTILINE))
    assert not set(rasec_opt.__all__) - listed, sorted(set(rasec_opt.__all__) - listed)
