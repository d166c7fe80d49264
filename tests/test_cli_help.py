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


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _shown_commands() -> list[tuple[str, str, str]]:
    """(page, subcommand, the command's text) for every `rasec-opt CMD ...` a page shows."""
    import re

    out = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text().replace("\\\n", " ")
        for m in re.finditer(r"rasec-opt (\w+)((?:\\\||[^`\n|])*)", text):
            out.append((page.name, m.group(1), m.group(2)))
    return out


def test_every_flag_the_pages_show_exists():
    import re

    subs, shown = _subcommands(), _shown_commands()
    wrong = []
    for page, cmd, rest in shown:
        if cmd not in subs:
            continue  # prose such as "rasec-opt presets lists them"
        flags = {s for a in subs[cmd]._actions for s in a.option_strings}
        wrong += [f"{page}: rasec-opt {cmd} {f}" for f in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", rest)
                  if f not in flags]
    assert len(shown) > 40 and not wrong, wrong


def test_the_readme_table_names_every_section_of_reproduce():
    (section,) = [a for a in _subcommands()["reproduce"]._actions if "--section" in a.option_strings]
    row = next(ln for ln in (ROOT / "README.md").read_text().splitlines() if ln.startswith("| `rasec-opt reproduce"))
    assert set(section.choices) == set(row.split("--section ", 1)[1].split("]", 1)[0].split("\\|")), row


def test_every_flag_with_a_default_says_it():
    """`rasec-opt CMD -h` shows each flag's default where it has one (a count, a seed, a folder)."""
    silent = [f"{p} {'/'.join(a.option_strings)}" for p, a in _actions(build_parser(), "rasec-opt")
              if a.option_strings and a.default is not None and a.default is not False and a.default != []
              and a.default != argparse.SUPPRESS and "default" not in (a.help or "")]
    assert not silent, silent
