"""Every `rasec-opt` command in the README's and docs' shell blocks is one the CLI accepts;
the affordable ones (`run`) are executed on a few probes."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from rasec_opt.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def shell_commands() -> list[tuple[str, str]]:
    out = []
    for f in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for block in re.findall(r"```(?:bash|sh|console)\n(.*?)```", f.read_text(), flags=re.DOTALL):
            for line in block.splitlines():
                for part in line.split("#", 1)[0].split("&&"):
                    part = part.strip().removeprefix("$ ").strip()
                    if part.startswith("rasec-opt "):
                        out.append((f.name, part.split(">", 1)[0].strip()))
    return out


COMMANDS = shell_commands()


def test_there_are_commands_to_check():
    assert any(c.startswith("rasec-opt run ") for _, c in COMMANDS)


@pytest.mark.parametrize("where, command", COMMANDS, ids=[c for _, c in COMMANDS])
def test_command_parses(where, command):
    build_parser().parse_args(shlex.split(command)[1:])


@pytest.mark.parametrize("where, command", [c for c in COMMANDS if c[1].startswith("rasec-opt run ")],
                         ids=[c for _, c in COMMANDS if c.startswith("rasec-opt run ")])
def test_run_commands_run(where, command, tmp_path, capsys):
    argv = shlex.split(command)[1:]
    for flag in ("--json", "--plot"):  # outputs go to a temporary folder
        if flag in argv:
            i = argv.index(flag) + 1
            argv[i] = str(tmp_path / Path(argv[i]).name)
    assert main([*argv, "--probes", "4"]) == 0, f"{where}: {command}"
