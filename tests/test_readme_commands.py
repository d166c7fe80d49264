"""Every command in the README's shell blocks works as written (or, for the long main job, scaled down).

The commands run in a fresh folder (so `out/...` lands there), through the same
`main()` the `rasec-opt` script calls. `pip install` and `pytest` are the test
suite's own set-up and run: they are checked against `.ci/run` instead.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from script_module import load_script

from rasec_opt.cli import main

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()

#: the main job is minutes long; here it runs every problem and preset with fewer trials and probes
SCALE_DOWN = {("rasec-opt", "bench", "-j", "2"): ["--trials", "1", "--iterations", "3", "--no-figures"]}


def _commands() -> list[list[str]]:
    out = []
    for block in re.findall(r"```bash\n(.*?)```", README, flags=re.DOTALL):
        for line in block.splitlines():
            for part in line.split("&&"):
                argv = shlex.split(part, comments=True)
                if argv:
                    out.append(argv)
    return out


COMMANDS = _commands()
CLI = [c for c in COMMANDS if c[0] == "rasec-opt"]


def test_every_command_is_known():
    kinds = {"rasec-opt", "python3"}
    assert COMMANDS and all(c[0] in kinds for c in COMMANDS), [c for c in COMMANDS if c[0] not in kinds]
    assert len(CLI) >= 4


def test_the_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", README, flags=re.DOTALL)
    test_line = next(ln for ln in blocks[0].splitlines() if "pytest" in ln and not ln.startswith("#"))
    assert test_line.strip() in ci.splitlines(), "README's test command must be the last step of .ci/run"
    assert "mkdocs build --strict" in ci


@pytest.mark.parametrize("argv", CLI, ids=lambda a: " ".join(a[1:4]))
def test_readme_command_runs(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    args = argv[1:] + SCALE_DOWN.get(tuple(argv), [])
    code = main(args)
    out = capsys.readouterr()
    assert code == 0, out.err
    for i, a in enumerate(args):  # every file the command names is written
        if a in ("--json", "--plot") and i + 1 < len(args):
            assert (tmp_path / args[i + 1]).exists(), args[i + 1]
        if a == "--out":
            assert (tmp_path / args[i + 1] / "results.json").is_file()


def test_summary_table_is_the_committed_benchmark():
    import json

    mod = load_script("benchmarks/summary_table.py")
    rows = json.loads(mod.RESULTS.read_text())
    assert mod.readme_table(README) == mod.table(rows), (
        "README's summary table differs from benchmarks/results/bench/results.json: "
        "run python benchmarks/summary_table.py --write-readme")


def test_docs_bench_rows_are_the_committed_benchmark():
    mod = load_script("benchmarks/summary_table.py")
    committed = mod.docs_rows((mod.RESULTS.parent / "results.md").read_text())
    assert mod.marked(mod.DOCS.read_text(), mod.DOCS_MARK, "docs/results.md") == committed, (
        "docs/results.md's bench rows differ from benchmarks/results/bench/results.md: "
        "run python benchmarks/summary_table.py --write-docs")
