"""Every TOML example in the README and the docs parses, and loads as what it shows.

A block that is a whole problem file loads as a problem; one that is a preset loads as a
preset; a ``[phantom.random]`` fragment loads in place of the problem example's regions;
a block that names a shipped file (``# problems/NAME.toml`` or ``name = "NAME"``) holds
exactly what that file holds.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from rasec_opt.presets import load_preset
from rasec_opt.problem import problem_from_dict

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCKS = [(page, i, text) for page in PAGES
          for i, text in enumerate(re.findall(r"```toml\n(.*?)```", page.read_text(), flags=re.DOTALL))]
NAMED = re.compile(r"^#\s*(problems|solvers)/([\w.-]+)\.toml\b")


def _problem_example() -> dict:
    """The problem file of the formats page (the block with [workspace])."""
    (data,) = [d for page, _, t in BLOCKS if page.name == "formats.md"
               for d in [tomllib.loads(t)] if "workspace" in d]
    return data


def _shipped(text: str, data: dict) -> Path | None:
    m = NAMED.match(text)
    if m and (ROOT / m.group(1) / f"{m.group(2)}.toml").is_file():
        return ROOT / m.group(1) / f"{m.group(2)}.toml"
    if isinstance(data.get("name"), str) and (ROOT / "problems" / f"{data['name']}.toml").is_file():
        return ROOT / "problems" / f"{data['name']}.toml"
    return None


def _to_toml(data: dict) -> str:
    """The problem as TOML (JSON values are TOML values for the plain types the examples use)."""
    import json

    top = [f"{k} = {json.dumps(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"[{k}]\n" + "\n".join(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


def _toml_value(v) -> str:
    import json

    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)


def test_the_docs_have_toml_examples():
    pages = {p.name for p, _, _ in BLOCKS}
    assert {"formats.md", "sensors.md"} <= pages and len(BLOCKS) >= 5


@pytest.mark.parametrize(("page", "i", "text"), BLOCKS, ids=[f"{p.name}-{i}" for p, i, _ in BLOCKS])
def test_toml_example(page, i, text, tmp_path):
    where = f"{page.relative_to(ROOT)} block {i + 1}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        pytest.fail(f"{where}: not TOML: {exc}")
    shipped = _shipped(text, data)
    if shipped is not None:  # a block that names a shipped file holds what the file holds
        assert data == tomllib.loads(shipped.read_text()), f"{where} differs from {shipped.relative_to(ROOT)}"
    if "solver" in data:  # a preset
        f = tmp_path / "example.toml"
        f.write_text(text)
        load_preset(f)
    elif "workspace" in data:  # a whole problem file
        problem_from_dict(data, source=where)
    elif "random" in data.get("phantom", {}):  # a layout in place of the regions
        full = _problem_example()
        phantom = {k: v for k, v in full["phantom"].items() if k != "regions"}
        problem_from_dict({**full, "phantom": {**phantom, **data["phantom"]}}, source=where)
    elif "model" in data:  # a [model] fragment: valid keys of [model] (on a real robot's problem: no phantom)
        full = {k: v for k, v in _problem_example().items() if k != "phantom"}
        problem_from_dict({**full, "model": {**full["model"], **data["model"]}}, source=where)
    elif "image" in data.get("phantom", {}):  # an image phantom: a problem file beside an image of that name
        from PIL import Image

        full = _problem_example()
        ws = full["workspace"]["size_mm"]
        px = data["phantom"]["pixel_mm"]
        Image.new("L", (round(ws[0] / px), round(ws[1] / px)), 255).save(tmp_path / data["phantom"]["image"])
        f = tmp_path / "example.toml"
        f.write_text(_to_toml({**full, "phantom": data["phantom"]}))
        from rasec_opt.problem import load_problem

        load_problem(f)


def test_a_block_naming_a_shipped_file_is_caught_when_it_differs():
    text = (ROOT / "problems" / "paper_two_rings.toml").read_text()
    data = tomllib.loads(text)
    assert _shipped(text, data) == ROOT / "problems" / "paper_two_rings.toml"
    changed = tomllib.loads(text.replace("[0, 12]", "[0, 11]"))
    assert changed != tomllib.loads((ROOT / "problems" / "paper_two_rings.toml").read_text())
    assert _shipped("# solvers/grid_exact_hybrid.toml\nsolver = 'x'", {}) == ROOT / "solvers" / "grid_exact_hybrid.toml"
    assert _shipped("# problems/my_own.toml\nname = 'my_own'", {"name": "my_own"}) is None


def test_the_formats_page_lists_every_shipped_problem_with_its_probes():
    from rasec_opt.problem import load_problem

    rows = dict(re.findall(r"^\| `(\w+)` \| .* \| (\d+) \|$", (ROOT / "docs" / "formats.md").read_text(), flags=re.MULTILINE))
    shipped = sorted(p.stem for p in (ROOT / "problems").glob("*.toml"))
    assert sorted(rows) == shipped
    assert {name: load_problem(name).n_probes for name in shipped} == {k: int(v) for k, v in rows.items()}


def test_the_preset_example_shows_every_key():
    """The formats page's preset says "every key shown": every top-level key and every [problem] key."""
    from rasec_opt.presets import _TOP, PROBLEM_KEYS

    (text,) = [t for page, _, t in BLOCKS if page.name == "formats.md" and t.startswith("# solvers/")]
    shown = set(re.findall(r"^#?\s*(\w+)\s*=", text, flags=re.MULTILINE)) | set(re.findall(r"^\[(\w+)\]", text, flags=re.MULTILINE))
    assert (_TOP | set(PROBLEM_KEYS)) <= shown, sorted((_TOP | set(PROBLEM_KEYS)) - shown)
