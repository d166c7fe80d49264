"""Every ```python block of the README and the docs pages, and every example, runs as written.

A block runs in a fresh folder, after the set-up its page shows before it (the command
that writes the file it reads). A block whose first line is a comment
``# not runnable: <reason>`` is skipped with that reason. The README's block is
``examples/robot_loop.py``, run with its own checks in ``tests/test_readme_example.py``.
"""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

from rasec_opt.cli import main
from rasec_opt.robots import base as robots_base
from rasec_opt.solvers import base

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
SHOWN = {p.read_text() for p in EXAMPLES}

#: what a page's text has the reader run before its blocks (scaled down: fewer probes)
SETUP = {
    "json.md": [["run", "paper_two_rings", "--solver", "rasec", "--seed", "1", "--json", "out/run.json",
                 "--probes", "10"]],
}


def _blocks() -> list:
    out = []
    for page in PAGES:
        for k, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.DOTALL)):
            if code in SHOWN:
                continue
            first = code.lstrip().splitlines()[0] if code.strip() else ""
            marks = []
            if first.startswith("# not runnable:"):
                marks = [pytest.mark.skip(reason=first[len("# not runnable:"):].strip())]
            out.append(pytest.param(page.name, code, id=f"{page.name}-{k}", marks=marks))
    return out


BLOCKS = _blocks()


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """A fresh folder; solvers and robot models an example registers are forgotten afterwards."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    monkeypatch.setattr(robots_base, "_REGISTRY", dict(robots_base._REGISTRY))
    return tmp_path


def test_the_pages_show_python():
    assert len(BLOCKS) >= 1 and any(name == "json.md" for name, _ in (b.values for b in BLOCKS))


@pytest.mark.parametrize(("page", "code"), BLOCKS)
def test_doc_block_runs(page, code, scratch, capsys):
    for argv in SETUP.get(page, []):
        assert main(argv) == 0, capsys.readouterr().err
    script = scratch / f"snippet_{page.replace('.', '_')}.py"
    script.write_text(code)
    runpy.run_path(str(script), run_name="__main__")


@pytest.mark.parametrize("path", [p for p in EXAMPLES if p.name != "robot_loop.py"], ids=lambda p: p.name)
def test_example_runs(path, scratch, capsys):
    g = runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    assert out.strip(), "an example prints what it did"
    if path.name == "custom_solver.py":
        # the solver keeps the limits it promises, and the planner built it by name with its option
        assert g["result"].violations["steps"] == 0 and g["result"].violations["any"] == 0
        assert g["planner"].solver.w == 0.5
    if path.name == "custom_robot_sensor.py":
        # the resumed session is the user's robot and sensor: every lost contact (each 9th of 30)
        # recorded but out of the map, every step within M = 8 mm and N = 6 deg of the turntable
        planner = g["planner"]
        assert planner.n == 30 and planner.problem.robot_config.model == "turntable"
        assert type(planner.sensor).__name__ == "LostContactSensor" and planner.sensor.soft_when == "low"
        assert list(planner.screen.left_out) == [8, 17, 26]
        assert all(s.travel_mm <= 8.0 + 1e-9 and s.rotation_deg <= 6.0 + 1e-9 for s in planner.steps)
        assert 2.0 <= g["best"].cut_mm[1] <= 8.0, "the cut lies in the soft band around y = 5 mm"


def _keys(d: dict, *paths: str) -> set[str]:
    out = set(d)
    for path in paths:
        sub = d
        for part in path.split("."):
            sub = sub[part][0] if isinstance(sub[part], list) else sub[part]
        out |= set(sub)
    return out


def test_the_json_page_names_every_key_run_and_bench_write(scratch, capsys):
    """Every key of `run --json` (and of its tables) and every column of bench's results.json is
    on the JSON outputs page, so the page is the whole schema."""
    import json

    from rasec_opt.bench import ROW_KEYS

    page = (ROOT / "docs" / "json.md").read_text()
    run, bench = page.split("## `rasec-opt run --json`", 1)[1].split("## `rasec-opt bench`", 1)
    run += bench.split("## The estimated region", 1)[1] + (ROOT / "docs" / "planner.md").read_text()
    assert main(["run", "paper_two_rings", "--robot", "ur5", "--solver", "grid_exact", "--probes", "30",
                 "--json", "out/run.json"]) == 0, capsys.readouterr().err
    d = json.loads((scratch / "out" / "run.json").read_text())
    assert d["incision"]["recommended"] and d["incision"]["zones"], "a run with a cut, to see every key"
    keys = _keys(d, "model", "violations", "incision", "incision.recommended", "incision.zones", "region",
                 "region.grid")
    missing = sorted(k for k in keys if f'"{k}"' not in run and f"`{k}`" not in run)
    assert not missing, f"docs/json.md does not name these keys of run --json: {missing}"
    bench = bench.split("## `rasec-opt reproduce --json`", 1)[0]
    missing = sorted(k for k in ROW_KEYS if f"`{k}`" not in bench  # `f1_mean`/`_std` names f1_std too
                     and f"`{k.removesuffix('_std')}_mean`/`_std`" not in bench)
    assert not missing, f"docs/json.md does not name these columns of results.json: {missing}"


def test_the_docstring_examples_run():
    """The `>>>` examples of the API reference (the Planner's, among others) run as shown."""
    import doctest
    import importlib

    modules = sorted(p for p in (ROOT / "rasec_opt").rglob("*.py") if ">>>" in p.read_text())
    attempted = 0
    for path in modules:
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
        assert result.failed == 0, name
        attempted += result.attempted
    assert attempted >= 5
