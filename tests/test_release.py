"""What a release needs from the command line: one version, ``python -m rasec_opt``, quiet pipes, Ctrl-C."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import rasec_opt
from rasec_opt import cli

ROOT = Path(__file__).resolve().parent.parent
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def test_the_version_is_written_once():
    assert rasec_opt.__version__ == VERSION
    assert VERSION.count(".") == 2 and all(p.isdigit() for p in VERSION.split("."))
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{VERSION}] - " in changelog  # the release is in the changelog


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"rasec-opt {VERSION}"


def test_python_dash_m_runs_the_cli(tmp_path):
    run = [sys.executable, "-m", "rasec_opt"]
    res = subprocess.run([*run, "--version"], cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
    assert (res.returncode, res.stdout.strip(), res.stderr) == (0, f"rasec-opt {VERSION}", "")
    res = subprocess.run([*run, "--help"], cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
    assert res.returncode == 0 and res.stdout.startswith("usage: rasec-opt") and "bench" in res.stdout
    res = subprocess.run([*run, "nosuchcommand"], cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def _into_closed_pipe(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """Run the CLI with stdout a pipe whose reader has already gone (``| head`` that has read its lines)."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run([sys.executable, "-m", "rasec_opt", *args], cwd=cwd, env=_env(), stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=300, check=False)
    finally:
        os.close(write)


@pytest.mark.parametrize("args", [["problems"], ["presets", "--json"], ["solvers", "rasec"]])
def test_a_closed_pipe_ends_quietly(args, tmp_path):
    res = _into_closed_pipe(args, tmp_path)
    assert (res.returncode, res.stderr) == (0, "")


def test_a_closed_pipe_still_writes_the_files_asked_for(tmp_path):
    out = tmp_path / "run.json"
    res = _into_closed_pipe(["run", "paper_two_rings", "--probes", "3", "--json", str(out)], tmp_path)
    assert (res.returncode, res.stderr) == (0, "")
    assert len(json.loads(out.read_text())["probes"]) == 3


def test_head_reads_the_first_line(tmp_path):
    # the shell pipeline itself, as a user types it; pipefail reports rasec-opt's own exit code
    cmd = f"set -o pipefail; {sys.executable} -m rasec_opt problems | head -1"
    res = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=_env(), capture_output=True, text=True, check=False)
    assert (res.returncode, res.stderr) == (0, "")
    assert len(res.stdout.splitlines()) == 1


def test_ctrl_c_exits_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_list", interrupted)
    assert cli.main(["problems"]) == 130
    assert capsys.readouterr().err.strip() == "rasec-opt: interrupted"


def test_library_warnings_are_shown_once(monkeypatch, capsys):
    import logging

    def warns(args):
        log = logging.getLogger("rasec_opt")
        for _ in range(3):
            log.warning("the same thing")
        log.warning("another thing")
        return 0

    monkeypatch.setattr(cli, "cmd_list", warns)
    assert cli.main(["problems"]) == 0
    assert capsys.readouterr().err.splitlines() == ["rasec-opt: warning: the same thing",
                                                    "rasec-opt: warning: another thing"]


def test_licence_and_citation_agree_with_the_project():
    yaml = pytest.importorskip("yaml")  # PyYAML comes with the docs extra, which CI installs

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert set(project["license-files"]) == {"LICENSE", "CITATION.cff"}
    assert (ROOT / "rasec_opt" / "py.typed").is_file()
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert (cff["cff-version"], cff["type"], cff["version"], cff["license"]) == ("1.2.0", "software", VERSION, "MIT")
    (paper,) = cff["references"]
    # the paper as it names itself (title line and author line); no venue or year is given there
    assert " ".join(paper["title"].split()) == (
        "RASEC: Rescaling Acquisition Strategy with Energy Constraints under SE-OU Fusion Kernel "
        "for Active Trachea Palpation and Incision Recommendation in Laryngeal Region")
    assert [f"{a['given-names']} {a['family-names']}" for a in paper["authors"]] == [
        "Wenchao Yue", "Fan Bai", "Jianbang Liu", "Feng Ju", "Max Q-H Meng", "Chwee Ming Lim", "Hongliang Ren"]
    assert not {"year", "journal", "date-published", "conference", "doi"} & set(paper)


def test_python_warnings_are_one_line_and_shown_once(monkeypatch, capsys):
    import warnings

    def warns(args):
        for _ in range(2):
            warnings.warn("problems/x.toml: robot.old_key: renamed new_key", FutureWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(cli, "cmd_list", warns)
    assert cli.main(["problems"]) == 0
    assert capsys.readouterr().err.splitlines() == ["rasec-opt: warning: problems/x.toml: robot.old_key: renamed new_key"]


def test_a_json_file_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    from rasec_opt import cli_io

    target = tmp_path / "run.json"
    target.write_text('{"previous": true}')

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_io.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cli_io.write_whole(target, '{"new": true}')
    assert target.read_text() == '{"previous": true}'   # the previous file, not half a new one
    assert [p.name for p in tmp_path.iterdir()] == ["run.json"]  # and nothing left beside it
    monkeypatch.undo()
    cli_io.write_whole(target, '{"new": true}')
    assert json.loads(target.read_text()) == {"new": True} and len(list(tmp_path.iterdir())) == 1


def test_every_subpackage_is_in_the_wheels_package_list():
    # the list in pyproject.toml is written by hand (the _data packages are mapped folders);
    # a package left out is missing from a wheel install (the wheel test builds one to be sure)
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "rasec_opt").rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert found - listed == set(), f"add to [tool.setuptools] packages in pyproject.toml: {sorted(found - listed)}"
