"""The generated pages (docs/solvers.md's solver table, docs/index.md's layer table) come from this
checkout's package and are current: a stale page, or a generator that reads another installed
rasec_opt, fails here."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from script_module import load_script

import rasec_opt

ROOT = Path(__file__).resolve().parent.parent
GENERATORS = ["gen_solvers.py", "gen_layers.py"]


def _load(name: str):
    return load_script(f"docs/{name}")


def test_the_tests_import_this_checkout():
    assert Path(rasec_opt.__file__).resolve().parent == ROOT / "rasec_opt"


@pytest.mark.parametrize("gen", GENERATORS)
def test_the_page_is_current_and_generated_from_this_checkout(gen, tmp_path):
    # a decoy rasec_opt first on PYTHONPATH: a generator that imported it would fail
    decoy = tmp_path / "rasec_opt"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise ImportError('the decoy rasec_opt was imported, not the checkout')\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    r = subprocess.run([sys.executable, str(ROOT / "docs" / gen), "--check"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, f"docs page of {gen} is stale (run `python docs/{gen}`) or unreadable: {r.stderr[-800:]}"


@pytest.mark.parametrize("gen", GENERATORS)
def test_a_stale_page_is_seen(gen):
    mod = _load(gen)
    page = mod.PAGE.read_text()
    assert mod.render(page) == page
    # one row of the generated table changed by hand
    row = "| `rasec` | no |" if gen == "gen_solvers.py" else "| `rasec_opt/layers.py` |"
    assert row in page
    stale = page.replace(row, row.replace("`", "`x", 1))
    assert mod.render(stale) != stale
