"""The benchmark's report: the table (terminal and Markdown) and the machine it ran on."""

from __future__ import annotations

import os
import platform
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .inert import inert_markdown, inert_text
from .stats import plus_minus

__all__ = ["TABLE_HEADER", "format_markdown", "is_output_name", "machine_info", "machine_line", "print_table", "table_cells"]


def machine_info() -> dict[str, Any]:
    """Host, CPU, core count, Python and library versions (for results files)."""
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "host": platform.node(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
    }


def machine_line(*extra: str) -> str:
    """:func:`machine_info` as one line for a benchmark's output, with the load average
    (a shared machine's timings are read against it) and any ``extra`` facts."""
    m = machine_info()
    load = f"load {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "load ?"
    blas = f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    parts = [m["host"], m["cpu"], f"{m['cores']} cores", load, f"python {m['python']}",
             f"numpy {m['numpy']}", blas, *extra]
    return " | ".join(parts)


def _pm(row, key, nd):
    return plus_minus(row[key + '_mean'], row[key + '_std'], nd)


TABLE_HEADER = ("problem", "solver", "precision", "recall", "F1", "travel (mm)", "rotation (deg)",
                "over own M, N", "over 10 mm, 5°", "step (ms)", "fallbacks")


def table_cells(row: dict[str, Any]) -> list[str]:
    """The printed table's cells for one row (mean ± std over trials)."""
    return [
        row["problem"], row["solver"], _pm(row, "precision", 3), _pm(row, "recall", 3), _pm(row, "f1", 3),
        _pm(row, "travel_mm", 0), _pm(row, "rotation_deg", 1),
        plus_minus(row["violations"], row["violations_std"], 1),
        f"{ref:.1f}" if isinstance(ref := row.get("reference_violations"), (int, float)) else "—",
        f"{row['step_ms_median']:.2f}", f"{row['fallbacks']:.1f}",
    ]


def format_markdown(rows: Sequence[dict[str, Any]], machine: dict[str, Any] | None = None) -> str:
    """The table as Markdown (results.md)."""
    lines = ["| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
    for r in rows:
        lines.append("| " + " | ".join(inert_markdown(c) for c in table_cells(r)) + " |")
    if rows:
        T, it = rows[0]["trials"], rows[0]["iterations"]
        what = "Mean ± std" if T >= 2 else "One trial (n = 1: no std)"
        note = (f"\n{what} over {T} seeded trials (seeds 0..{T - 1}, paired across solvers), "
                f"{it} probes; over own M, N = steps per episode over the preset's own limits (none: 0); "
                "over 10 mm, 5° = steps per episode over the reference M = 10 mm, N = 5° every row is counted "
                "against (UR5: N = 0.5° of shoulder pan); "
                "step = median solver time per probe.")
        if machine:
            note += (f" {machine.get('episodes', '?')} episodes in {machine.get('seconds', 0):.1f} s "
                     f"({machine.get('execution', '')}) on {machine.get('cpu', '?')}, {machine.get('cores', '?')} cores.")
        lines.append(note)
    return "\n".join(lines) + "\n"


def print_table(rows: Sequence[dict[str, Any]], console=None) -> None:
    """The table on the terminal (rich)."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    t = Table(show_lines=False, header_style="bold")
    for h in TABLE_HEADER:
        t.add_column(h, justify="left" if h in ("problem", "solver") else "right")
    prev = None
    for r in rows:
        cells = table_cells(r)
        if prev is not None and r["problem"] != prev:
            t.add_section()
        prev = r["problem"]
        t.add_row(*(inert_text(c) for c in cells))
    console.print(t)


#: the names :func:`rasec_opt.bench.write_outputs` writes: its tables, and the figures
#: of :func:`rasec_opt.plots.bench_figures`
_OUTPUT_NAME = re.compile(r"(results\.(json|csv|md)|machine\.json|episodes\.json"
                          r"|(curves_[A-Za-z0-9_-]*|maps_[A-Za-z0-9_-]*|pareto)\.(png|svg))")


def is_output_name(name: str) -> bool:
    """Whether ``name`` is one :func:`rasec_opt.bench.write_outputs` writes (the only ones it ever removes)."""
    return _OUTPUT_NAME.fullmatch(name) is not None
