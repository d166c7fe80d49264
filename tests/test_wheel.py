"""The wheel as the README builds it (``python -m build``), installed in a fresh venv, run outside the repo.

The venv sees the system's site-packages (numpy, casadi, ... are not downloaded
again); the wheel is installed into the venv itself and the test checks that
``rasec_opt`` is imported from there, not from this checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "CITATION.cff", "rasec_opt", "problems", "solvers")


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RASEC_OPT_PATH", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    return env


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    res = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} exited {res.returncode}:\n{res.stdout}\n{res.stderr}"
    return res


def _copy_sources(src):
    """A clean copy of the project's sources at ``src``: no stale build/ or egg-info from the checkout."""
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for name in SOURCES:
        s = ROOT / name
        (shutil.copytree(s, src / name, ignore=ignore) if s.is_dir() else shutil.copy2(s, src / name))
    return src


def _solver_names() -> list[str]:
    """The solvers this checkout registers, in a fresh process (tests may register toy ones)."""
    code = "import json, rasec_opt; print(json.dumps(rasec_opt.solver_names()))"
    env = {**_env(), "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    """(venv bin folder, a working folder outside the repo) with the freshly built wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = _copy_sources(tmp / "src")
    dist = tmp / "dist"
    # the README's command (sdist, then the wheel from the sdist); the build backend comes from the package index
    _run([sys.executable, "-m", "build", "--outdir", str(dist), str(src)], cwd=tmp)
    (whl,) = dist.glob("rasec_opt-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False, symlinks=True).create(env_dir)
    bindir = env_dir / "bin"
    # the venv's python runs the system pip, installing into the venv (its sys.prefix)
    _run([str(bindir / "python"), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall",
          "--no-index", str(whl)], cwd=tmp)
    work = tmp / "work"
    work.mkdir()
    return bindir, work, whl


def test_wheel_ships_problems_and_presets(wheel_venv):
    import zipfile

    bindir, work, whl = wheel_venv
    names = set(zipfile.ZipFile(whl).namelist())
    for folder, prefix, pattern in (("problems", "rasec_opt/_data/problems/", "*"),
                                    ("solvers", "rasec_opt/_data/solvers/", "*.toml")):
        want = {prefix + p.name for p in (ROOT / folder).glob(pattern) if p.is_file()}
        assert want and want <= names, sorted(want - names)
    # every module of the package, subpackages included (the UR5 model, multistep)
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "rasec_opt").rglob("*.py")
               if "__pycache__" not in p.parts}
    assert modules - names == set(), sorted(modules - names)
    # the release files: the typing marker, the licence and the citation
    dist_info = f"rasec_opt-{whl.name.split('-')[1]}.dist-info"
    assert "rasec_opt/py.typed" in names
    for f in ("LICENSE", "CITATION.cff"):
        assert f"{dist_info}/licenses/{f}" in names, sorted(n for n in names if n.startswith(dist_info))
        assert zipfile.ZipFile(whl).read(f"{dist_info}/licenses/{f}") == (ROOT / f).read_bytes()
    code = ("import json, rasec_opt, rasec_opt.datafiles as d; "
            "print(json.dumps([rasec_opt.__file__, str(d.shipped_dir('problems')), str(d.shipped_dir('solvers'))]))")
    mod, probs, sols = json.loads(_run([str(bindir / "python"), "-c", code], cwd=work).stdout)
    venv_root = bindir.parent.resolve()
    for p in (mod, probs, sols):
        assert Path(p).resolve().is_relative_to(venv_root), p
    code = "import json, rasec_opt; print(json.dumps(rasec_opt.solver_names()))"
    assert json.loads(_run([str(bindir / "python"), "-c", code], cwd=work).stdout) == _solver_names()
    listed = json.loads(_run([str(bindir / "rasec-opt"), "presets", "--json"], cwd=work).stdout)
    assert {r["name"] for r in listed} == {p.stem for p in (ROOT / "solvers").glob("*.toml")}
    # every shipped problem loads there, image phantoms included (the listing loads each file)
    listed = json.loads(_run([str(bindir / "rasec-opt"), "problems", "--json"], cwd=work).stdout)
    assert {r["name"] for r in listed} == {p.stem for p in (ROOT / "problems").glob("*.toml")}


def test_wheel_runs_the_main_commands(wheel_venv):
    bindir, work, _ = wheel_venv
    cli = str(bindir / "rasec-opt")
    out = _run([cli, "run", "paper_two_rings", "--probes", "5"], cwd=work).stdout
    assert out.startswith("paper_two_rings · rasec · seed 0 · 5 probes")
    out = _run([cli, "bench", "paper_two_rings", "--trials", "1", "--solver", "rasec", "-q",
                "--out", str(work / "bench")], cwd=work).stdout
    assert "paper_two_rings" in out and (work / "bench" / "results.json").is_file()
    rows = json.loads((work / "bench" / "results.json").read_text())
    assert [(r["problem"], r["solver"]) for r in rows] == [("paper_two_rings", "rasec")]
    out = _run([str(bindir / "python"), str(ROOT / "examples" / "robot_loop.py")], cwd=work).stdout
    assert "39 probes" in out and "cut at" in out


def test_wheel_as_a_new_user_meets_it(wheel_venv):
    """--version, python -m rasec_opt, a listing cut by head, and the README's example, all outside the repo."""
    import tomllib

    bindir, work, whl = wheel_venv
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert whl.name.startswith(f"rasec_opt-{version}-")
    cli, py = str(bindir / "rasec-opt"), str(bindir / "python")
    assert _run([cli, "--version"], cwd=work).stdout.strip() == f"rasec-opt {version}"
    assert _run([py, "-c", "import rasec_opt; print(rasec_opt.__version__)"], cwd=work).stdout.strip() == version
    out = _run([py, "-m", "rasec_opt", "--help"], cwd=work).stdout
    assert out.startswith("usage: rasec-opt") and "reproduce" in out
    # as typed in a shell; pipefail makes the pipeline's code rasec-opt's own
    res = subprocess.run(["bash", "-c", f"set -o pipefail; {cli} problems | head -1"], cwd=work, env=_env(),
                         capture_output=True, text=True, timeout=300, check=False)
    assert (res.returncode, res.stderr, len(res.stdout.splitlines())) == (0, "", 1)
    # the README's own example block, as a user would paste it into a file
    from test_readme_example import readme_example

    (work / "readme_example.py").write_text(readme_example())
    out = _run([py, "readme_example.py"], cwd=work).stdout
    assert "39 probes" in out and "cut at" in out


def test_wheel_finds_a_users_own_folders(wheel_venv):
    bindir, work, _ = wheel_venv
    mine = work / "mine"
    (mine / "problems").mkdir(parents=True)
    text = (ROOT / "problems" / "paper_single_ring.toml").read_text()
    (mine / "problems" / "my_ring.toml").write_text(text.replace('name = "paper_single_ring"', 'name = "my_ring"'))
    cli = str(bindir / "rasec-opt")
    out = _run([cli, "run", "my_ring", "--probes", "3", "--problems-dir", str(mine / "problems")], cwd=work).stdout
    assert out.startswith("my_ring · rasec")
    env = {**_env(), "RASEC_OPT_PATH": str(mine)}
    res = subprocess.run([cli, "problems", "--json"], cwd=work, env=env, capture_output=True, text=True, timeout=120, check=False)
    names = [r["name"] for r in json.loads(res.stdout)]
    assert "my_ring" in names and "paper_two_rings" in names


def test_editable_install_reads_the_top_level_folders(tmp_path):
    src = _copy_sources(tmp_path / "src")
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False, symlinks=True).create(env_dir)
    py = str(env_dir / "bin" / "python")
    _run([py, "-m", "pip", "install", "-q", "--no-deps", "-e", str(src)], cwd=tmp_path)
    listed = json.loads(_run([str(env_dir / "bin" / "rasec-opt"), "problems", "--json"], cwd=tmp_path).stdout)
    paths = {r["name"]: Path(r["path"]) for r in listed}
    assert paths["paper_two_rings"] == src / "problems" / "paper_two_rings.toml"
