"""The README's summary table: the best preset of each solver family beside RASEC and the paper.

Run:  python benchmarks/summary_table.py [--results FILE] [--write-readme] [--write-docs]

Reads a ``rasec-opt bench`` results.json (default: the committed
``benchmarks/results/bench/results.json``), picks in each family the preset
with the highest mean F1 on paper_two_rings (the paper's Table III problem) and
prints one Markdown row per family: its own limits, and the steps over the one
reference limit every row is counted against (M = 10 mm, N = 5° of base
rotation; the UR5's N is 0.5° of shoulder pan), whatever limits its preset ran under. ``--write-readme`` replaces the table
between the ``summary-table`` markers in README.md. A new family (or preset)
is one line in ``rasec_opt.families.FAMILIES``; a preset not listed there is shown in its own row
so nothing measured goes missing. ``--write-docs`` copies the paper_two_rings
rows and the run's footer (trials, episodes, time, machine) of the bench's
``results.md`` next to the results file into ``docs/results.md``, between the
``bench-rows`` markers.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results" / "bench" / "results.json"
README = ROOT / "README.md"
DOCS = ROOT / "docs" / "results.md"
PROBLEM = "paper_two_rings"
ALSO = ("paper_three_rings", "random_rings")

#: the paper's reported RASEC result on its own two-ring sample (Table III, Fig. 4)
PAPER = "| the paper (its RASEC, its own sample) | — | — | 0.952 | — | — | −50 % vs RAS | −71.4 % vs RAS | — |"


def header(trials: int) -> str:
    """The table's head: the F1 columns name the seeds (layouts) they average over."""
    return ("| family | best preset | its own limits | F1 two rings | F1 three rings "
            f"| F1 random layouts 0..{trials - 1} | travel (mm) | base rotation (deg) "
            "| steps over M = 10 mm or N = 5° (UR5: 0.5°) / episode |\n"
            "|---|---|---|---|---|---|---|---|---|")


def _fmt(row: dict | None, key: str, digits: int = 3) -> str:
    if row is None or key not in row or row[key] is None or not math.isfinite(row[key]):
        return "—"
    return f"{row[key]:.{digits}f}"


def plus_minus(mean, spread, nd: int = 3) -> str:
    from rasec_opt.stats import plus_minus as pm

    return pm(mean, spread, nd)


def _robot(row: dict) -> str:
    """The row's robot model (older results: the preset file's, "planar" when it is gone)."""
    from rasec_opt.families import is_ur5

    return row.get("robot") or ("ur5" if is_ur5(row["solver"]) else "planar")


def own_limits(row: dict) -> str:
    """The preset's own M and N and episode budgets, as it ran ("none" when it had none)."""
    def num(key: str, unit: str) -> str | None:
        v = row.get(key)
        return f"{v:g}{unit}" if isinstance(v, (int, float)) and math.isfinite(v) else None

    if "max_step_mm" not in row:
        return "—"
    step = [x for x in (num("max_step_mm", " mm"), num("max_base_rotation_deg", "°")) if x]
    total = [x for x in (num("total_travel_mm", " mm"), num("total_base_rotation_deg", "°")) if x]
    parts = ([", ".join(step) + " a step"] if step else []) + ([", ".join(total) + " in all"] if total else [])
    return "; ".join(parts) or "none"


def table(rows: list[dict]) -> str:
    """The Markdown table for bench result rows."""
    cell = {(r["problem"], r["solver"]): r for r in rows}
    presets = sorted({r["solver"] for r in rows if r["problem"] == PROBLEM})
    from rasec_opt.families import FAMILIES

    known = {p for ps in FAMILIES.values() for p in ps}
    families = dict(FAMILIES)
    for p in presets:
        if p not in known:
            families[f"other ({p})"] = (p,)
    head = header(max(r["trials"] for r in rows))
    lines = [head]
    for family, members in families.items():
        have = [p for p in members if (PROBLEM, p) in cell]
        if not have:
            continue
        best = max(have, key=lambda p: cell[PROBLEM, p]["f1_mean"])
        main = cell[PROBLEM, best]
        # one trial has no std (older results.json files stored 0 there): "n = 1" in its place
        f1 = plus_minus(main["f1_mean"], main.get("f1_std") if main.get("trials", 2) >= 2 else None)
        others = [_fmt(cell.get((q, best)), "f1_mean") for q in ALSO]
        name = f"**{best}**" if best == "rasec" else f"`{best}`"
        if _robot(main) == "ur5":
            name += " (UR5)"
        lines.append(f"| {family} | {name} | {own_limits(main)} | {f1} | {others[0]} | {others[1]} "
                     f"| {_fmt(main, 'travel_mm_mean', 0)} | {_fmt(main, 'rotation_deg_mean', 1)} "
                     f"| {_fmt(main, 'reference_violations', 1)} |")
    lines.append(PAPER)
    return "\n".join(lines)


MARK = re.compile(r"(<!-- summary-table:start[^>]*-->\n)(.*?)(\n<!-- summary-table:end -->)", re.DOTALL)
DOCS_MARK = re.compile(r"(<!-- bench-rows:start[^>]*-->\n)(.*?)(\n<!-- bench-rows:end -->)", re.DOTALL)


def docs_rows(results_md: str, problem: str = PROBLEM) -> str:
    """The bench's Markdown table cut to one problem's rows, with the run's footer line."""
    lines = results_md.splitlines()
    head = lines[:2]
    rows = [ln for ln in lines if ln.startswith(f"| {problem} |")]
    footer = [ln for ln in lines if ln.startswith("Mean ± std")]
    if len(head) < 2 or not head[1].startswith("|---") or not rows or not footer:
        raise SystemExit(f"results.md: expected the bench's table with {problem} rows and its 'Mean ± std' footer")
    return "\n".join([*head, *rows, "", footer[-1]])


def marked(text: str, mark: re.Pattern, name: str) -> str:
    """The text currently between a file's markers."""
    m = mark.search(text)
    if m is None:
        raise SystemExit(f"{name}: no <!-- ...:start --> ... <!-- ...:end --> markers")
    return m.group(2)


def readme_table(text: str) -> str:
    """The table currently between the README's markers."""
    return marked(text, MARK, "README.md")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--write-readme", action="store_true")
    ap.add_argument("--write-docs", action="store_true")
    args = ap.parse_args()
    out = table(json.loads(args.results.read_text()))
    if args.write_readme:
        text = README.read_text()
        readme_table(text)
        README.write_text(MARK.sub(lambda m: m.group(1) + out + m.group(3), text))
        print(f"wrote the table into {README}")
    if args.write_docs:
        rows = docs_rows((args.results.parent / "results.md").read_text())
        text = DOCS.read_text()
        marked(text, DOCS_MARK, "docs/results.md")
        DOCS.write_text(DOCS_MARK.sub(lambda m: m.group(1) + rows + m.group(3), text))
        print(f"wrote the {PROBLEM} rows into {DOCS}")
    if not (args.write_readme or args.write_docs):
        print(out)


if __name__ == "__main__":
    main()
