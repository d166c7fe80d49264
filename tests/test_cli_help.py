"""Every flag and argument of every subcommand says what it is for (``rasec-opt CMD -h``)."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from rasec_opt.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def _actions(parser: argparse.ArgumentParser, path: str):
    """(command path, action) for every action of the parser and, recursively, its subcommands."""
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            assert a.choices, path
            for name, sub in a.choices.items():
                yield from _actions(sub, f"{path} {name}")
        else:
            yield path, a


def test_every_flag_has_help_text():
    found = list(_actions(build_parser(), "rasec-opt"))
    commands = {p for p, _ in found}
    assert {"rasec-opt run", "rasec-opt bench", "rasec-opt plot", "rasec-opt reproduce", "rasec-opt estimate",
            "rasec-opt problems", "rasec-opt presets", "rasec-opt solvers"} <= commands
    missing = [f"{p} {'/'.join(a.option_strings) or a.dest}" for p, a in found
               if not a.help or a.help == argparse.SUPPRESS or not a.help.strip()]
    assert not missing, "no help text: " + ", ".join(missing)


def test_plot_pareto_reads_what_bench_writes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    # nothing run yet: one line naming bench's default output
    assert main(["plot", "pareto", "paper_two_rings"]) == 2
    assert "out/bench/results.json: no such file (run `rasec-opt bench` first)" in capsys.readouterr().err
    bench = tmp_path / "out" / "bench"
    bench.mkdir(parents=True)
    shutil.copy(ROOT / "benchmarks" / "results" / "bench" / "results.json", bench / "results.json")
    assert main(["plot", "pareto", "paper_two_rings"]) == 0
    assert (tmp_path / "out" / "plots" / "pareto_paper_two_rings.png").is_file()
    rows = json.loads((bench / "results.json").read_text())
    assert any(r["problem"] == "paper_two_rings" for r in rows)
