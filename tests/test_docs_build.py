"""The documentation site builds in strict mode (a broken link or a missing docstring fails here too)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from script_module import load_script

ROOT = Path(__file__).resolve().parent.parent


def test_docs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    warnings = [ln for ln in res.stderr.splitlines() if "WARNING" in ln or "ERROR" in ln]
    assert res.returncode == 0, "\n".join(warnings) or res.stderr[-2000:]


#: a code path a page names: a file in this checkout (a module, a test, a script, a shipped file)
_CODE_PATH = re.compile(r"(?<![\w/.-])((?:rasec_opt|tests|benchmarks|examples|docs|problems|solvers|regions|robots|"
                        r"studies|ur5)/(?:[\w-]+/)*[\w-]+\.(?:py|toml|png|npy))\b")


def _named_paths() -> list[tuple[str, int, str]]:
    out = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text()
        for m in re.finditer(r"`([^`\n]+)`", text):
            for path in _CODE_PATH.findall(m.group(1)):
                if any(part.split(".")[0].isupper() for part in path.split("/")):
                    continue  # a placeholder: solvers/NAME.toml
                out.append((page.name, text[:m.start()].count("\n") + 1, path))
    return out


def test_every_code_path_a_page_names_exists():
    """A module moved or renamed leaves no page pointing at the old file (`solvers/x.py` may be
    a module of the package, `rasec_opt/solvers/x.py`, or a preset folder's file)."""
    named = _named_paths()
    missing = [f"{page}:{line}: {path}" for page, line, path in named
               if not (ROOT / path).is_file() and not (ROOT / "rasec_opt" / path).is_file()]
    assert len(named) > 50 and not missing, missing


def test_every_script_a_page_names_loads():
    """A benchmark script the docs tell the reader to run still imports what it uses (a helper
    renamed in the package breaks the script, not its own tests)."""
    scripts = sorted({path for _, _, path in _named_paths() if path.startswith("benchmarks/") and path.endswith(".py")})
    assert len(scripts) > 15
    for path in scripts:
        load_script(path)
