"""Command line: ``rasec-opt run | estimate | reproduce | bench | plot | problems | presets | solvers``.

A user's mistake (bad file, key, flag or value) prints one line
``rasec-opt: error: <file>: <key>: expected ...`` and exits with code 2.
"""

from __future__ import annotations

import os
import signal
import sys


def _interrupted_early(signum, frame) -> None:  # pragma: no cover - exercised in a subprocess
    """Ctrl-C while the command line is still importing: nothing has started, so leave at once."""
    os.write(2, b"rasec-opt: interrupted\n")
    os._exit(130)


# run as the command (not imported by a program) and Python's own handler still set
_AS_COMMAND = (__name__ == "__main__" or os.path.basename(sys.argv[0]) == "rasec-opt"
               or sys.argv[0].endswith(os.path.join("rasec_opt", "__main__.py")))  # python -m rasec_opt
if _AS_COMMAND and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    signal.signal(signal.SIGINT, _interrupted_early)

# the imports after the Ctrl-C handler, which covers them
import argparse
import contextlib
import io
from collections.abc import Sequence
from pathlib import Path

from . import robots
from .cli_args import MAX_PROBES, Parser
from .cli_args import int_at_least as _int_at_least
from .cli_args import output_path as _output_path
from .cli_args import positive_float as _positive_float
from .cli_args import positive_int as _positive_int
from .cli_args import solver_name as _solver_name
from .cli_commands import (
    BENCH_OUT,
    UsageError,
    cmd_bench,
    cmd_estimate,
    cmd_list,
    cmd_plot,
    cmd_reproduce,
    cmd_run,
    cmd_solvers,
    run_json,
)
from .cli_io import pipe_guard, warnings_shown_once
from .mplrc import matplotlib_without_working_dir_rc

__all__ = ["main", "run_json"]


def _add_dirs(p: argparse.ArgumentParser, presets: bool = True) -> None:
    p.add_argument("--problems-dir", action="append", default=[], metavar="DIR",
                   help="search this folder of problem files first (repeatable; also RASEC_OPT_PATH)")
    if presets:
        p.add_argument("--presets-dir", action="append", default=[], metavar="DIR",
                       help="search this folder of solver presets first (repeatable; also RASEC_OPT_PATH)")


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog="rasec-opt", description="Energy-constrained active palpation planning.",
        epilog="Problems and presets are found by name in --problems-dir/--presets-dir, the folders in "
               "RASEC_OPT_PATH (each with problems/ and solvers/), ./problems and ./solvers, then those "
               "shipped with the package; a path to a .toml file always works.")
    from .version import VERSION

    ap.add_argument("--version", action="version", version=f"rasec-opt {VERSION}",
                    help="print the version and exit")
    sub = ap.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="one seeded episode: summary, JSON, map figure")
    r.add_argument("problem", help="problem name (see `rasec-opt problems`) or path to a .toml file")
    r.add_argument("--solver", default=None, metavar="NAME", type=_solver_name,
                   help="a registered solver (default rasec; `rasec-opt solvers` lists them and their options)")
    r.add_argument("--preset", default=None, metavar="PRESET",
                   help="a solver preset (see `rasec-opt presets`) or path: its solver, options and "
                        "problem overrides, as in bench; flags and -o given here override it")
    r.add_argument("--seed", type=_int_at_least(0), default=0,
                   help="seed of the episode: the noise, a random layout, the solver's draws (default 0)")
    r.add_argument("--probes", type=_int_at_least(1, MAX_PROBES), default=None, help="number of probes (default: the problem's)")
    r.add_argument("--robot", choices=robots.robot_names(), default=None,
                   help="robot model (default: the problem's)")
    r.add_argument("--max-step-mm", type=_positive_float("--max-step-mm"), default=None,
                   help="M: the longest step between probes, mm (default: the problem's)")
    r.add_argument("--max-base-rotation-deg", type=_positive_float("--max-base-rotation-deg"), default=None,
                   help="N: the largest base rotation per step, deg (default: the problem's)")
    r.add_argument("--total-travel-mm", type=_positive_float("--total-travel-mm"), default=None,
                   help="episode travel budget, a hard limit (default: the problem's)")
    r.add_argument("--total-base-rotation-deg", type=_positive_float("--total-base-rotation-deg"), default=None,
                   help="episode base-rotation budget, a hard limit (default: the problem's)")
    r.add_argument("--soft-when", choices=("high", "low"), default=None,
                   help="sensor polarity: soft tissue reads high (softness) or low (hardness); default: the problem's")
    r.add_argument("--outliers", choices=("reprobe", "off"), default=None,
                   help="outlier screen: re-probe suspect readings (stay move), leave out lone contradicted ones; "
                        "default: the problem's model.outliers")
    r.add_argument("--option", "-o", action="append", metavar="KEY=VALUE", help="solver option, e.g. -o theta=0.3 (see `rasec-opt solvers NAME`)")
    r.add_argument("--json", type=_output_path("json"), default=None, metavar="PATH",
                   help="write the episode as JSON: metrics, probes, curves, incision, region")
    r.add_argument("--plot", type=_output_path("figure"), default=None, metavar="PATH",
                   help="figure path (.png, .svg, .pdf...; no suffix: .png)")
    _add_dirs(r)
    r.set_defaults(func=cmd_run)

    e = sub.add_parser("estimate", help="the map and incision from a recorded session's readings (CSV)")
    e.add_argument("readings", metavar="READINGS.csv", help="one probe per row: x_mm, y_mm, value[, timestamp]")
    e.add_argument("--problem", default=None, metavar="PROBLEM",
                   help="problem name or .toml: workspace, model, robot, limits (default: a 50 x 50 mm patch, "
                        "1 mm grid, adaptive level, no phantom); with a phantom, F1 is reported")
    e.add_argument("--solver", default="rasec", type=_solver_name, metavar="NAME",
                   help="whose estimator: a solver's own map when it keeps one (lattice, bands, route), "
                        "else the GP mean (default rasec)")
    e.add_argument("--soft-when", choices=("high", "low"), default=None,
                   help="sensor polarity: soft tissue reads high or low (default: the problem's)")
    e.add_argument("--outliers", choices=("reprobe", "off"), default=None,
                   help="outlier screen of the map (default: the problem's)")
    e.add_argument("--json", type=_output_path("json"), default=None, metavar="PATH",
                   help="write the map's summary and incision as JSON")
    e.add_argument("--plot", type=_output_path("figure"), default=None, metavar="PATH",
                   help="figure path (.png, .svg, .pdf...; no suffix: .png)")
    _add_dirs(e, presets=False)  # estimate names a problem, never a preset
    e.set_defaults(func=cmd_estimate)

    rp = sub.add_parser("reproduce", help="the paper's Tables II, III, Fig. 4 and the constrained study")
    rp.add_argument("--trials", type=_int_at_least(1), default=None,
                    help="seeded trials per cell (default: 10; 20 for the budget section)")
    rp.add_argument("--section", action="append", choices=("table2", "table3", "energy", "constrained", "pareto", "budget", "shapes"),
                    help="default: table2, table3, energy, constrained; pareto (the F1-vs-energy study over limits, "
                         "720 episodes), budget (the F1-vs-budget front of route and RASEC) and shapes (every constrained "
                         "solver on shapes in and outside the band family within RASEC's energy, with and without "
                         "limits) only when asked")
    rp.add_argument("--plot", default=None, metavar="PATH",
                    help="with --section pareto: the Pareto figure; with --section budget: the budget front")
    rp.add_argument("-j", "--jobs", type=_positive_int("--jobs"), default=1,
                    help="local worker processes (default 1; results identical to -j 1)")
    rp.add_argument("--json", type=_output_path("json"), default=None, metavar="PATH",
                   help="write every section's rows as JSON")
    rp.set_defaults(func=cmd_reproduce)

    b = sub.add_parser("bench", help="problems x solver presets x seeded trials: table, JSON/CSV/MD, figures")
    b.add_argument("problems", nargs="*", metavar="PROBLEM", help="problem names or .toml paths (default: all of problems/)")
    b.add_argument("--solver", nargs="+", action="extend", metavar="PRESET",
                   help="solver presets (solvers/NAME.toml or a path; default: every non-slow preset)")
    b.add_argument("--slow", action="store_true", help="include presets marked slow = true in the default set")
    b.add_argument("--trials", type=_int_at_least(1), default=10, help="seeds 0..N-1, paired across presets (default 10)")
    b.add_argument("--iterations", type=_int_at_least(1, MAX_PROBES), default=None,
                   help="probes per episode (default: each problem's n_probes)")
    b.add_argument("-j", "--jobs", type=_positive_int("--jobs"), default=1,
                   help="local worker processes (default 1; results identical to -j 1)")
    b.add_argument("--dask", default=None, metavar="ADDRESS", help="run on an existing Dask scheduler (tcp://host:8786)")
    b.add_argument("--out", default=str(BENCH_OUT), metavar="DIR", help=f"output folder (default {BENCH_OUT})")
    b.add_argument("--no-figures", action="store_true", help="write the tables only")
    b.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    _add_dirs(b)
    b.set_defaults(func=cmd_bench)

    pl = sub.add_parser("plot", help="one figure: kernels | maps | curves | joints | pareto")
    pl.add_argument("kind", choices=("kernels", "maps", "curves", "joints", "pareto"), help="which figure")
    pl.add_argument("problem", nargs="?", default=None, metavar="PROBLEM",
                    help="problem name or .toml path (maps, curves, joints; pareto: draw this problem only)")
    pl.add_argument("--solver", nargs="+", action="extend", metavar="PRESET", help="solver presets")
    pl.add_argument("--slow", action="store_true", help="include slow presets in the default set")
    pl.add_argument("--seed", type=_int_at_least(0), default=0, help="seed of the episode (maps, joints; default 0)")
    pl.add_argument("--trials", type=_int_at_least(1), default=10, help="trials (curves; default 10)")
    pl.add_argument("--iterations", type=_int_at_least(1, MAX_PROBES), default=None,
                    help="probes per episode (default: the problem's n_probes)")
    pl.add_argument("-j", "--jobs", type=_positive_int("--jobs"), default=1,
                    help="local worker processes (curves; default 1; results identical to -j 1)")
    pl.add_argument("--results", default=None, metavar="PATH",
                    help=f"pareto: a bench run's results.json (default {BENCH_OUT / 'results.json'}, bench's own output)")
    pl.add_argument("--out", default="out/plots", metavar="DIR", help="output folder (default out/plots)")
    _add_dirs(pl)
    pl.set_defaults(func=cmd_plot)

    for name, what in (("problems", "problem files"), ("presets", "solver presets")):
        ls = sub.add_parser(name, help=f"list the {what} found, with their descriptions")
        ls.add_argument("--json", action="store_true", help="print a JSON list (name, description, summary, path)")
        ls.add_argument("--paths", action="store_true", help="also print where each file was found")
        _add_dirs(ls)
        ls.set_defaults(func=cmd_list)
    sv = sub.add_parser("solvers", help="list the registered solvers and their options (-o KEY=VALUE)")
    sv.add_argument("names", nargs="*", type=_solver_name, metavar="NAME", help="only these solvers")
    sv.set_defaults(func=cmd_solvers)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; the exit code: 0, 1 (numerical failure), 2 (a user's mistake), 130 (Ctrl-C).

    Output cut by a closed pipe (``rasec-opt problems | head -1``) ends quietly with
    exit code 0: the command still finishes, and the files it was asked to write are
    written whole; only the text nobody reads is dropped. Ctrl-C at any moment (imports
    and parsing included) prints one line and no traceback.
    """
    try:
        if signal.getsignal(signal.SIGINT) is _interrupted_early:  # from here on, Ctrl-C is KeyboardInterrupt
            signal.signal(signal.SIGINT, signal.default_int_handler)
        with pipe_guard(), warnings_shown_once():
            return _main(argv)
    except KeyboardInterrupt:
        print("rasec-opt: interrupted", file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    matplotlib_without_working_dir_rc()  # before the parser: an output path's check imports matplotlib
    ap = build_parser()
    # argparse prints its usage block and the error; keep only the error line
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = ap.parse_args(argv)
            if getattr(args, "probes", None) is not None and args.probes < 1:
                ap.error(f"--probes: expected a positive integer, got {args.probes}")
            if getattr(args, "trials", None) is not None and args.trials < 1:
                ap.error(f"--trials: expected a positive integer, got {args.trials}")
    except SystemExit as exc:
        lines = err.getvalue().strip().splitlines()
        if exc.code not in (0, None) and lines:
            from .inert import inert

            prog = lines[-1].split(": error:", 1)[0]
            print(f"{inert(lines[-1])} (see {prog} -h)", file=sys.stderr)
        elif lines:
            print("\n".join(lines), file=sys.stderr)
        raise
    # imported after parsing, so that --help and usage errors stay light
    from .datafiles import use_dirs
    from .gp import GPNumericalError
    from .inert import shown
    from .numerics import blas_threads
    from .planner import PlannerError
    from .problem import ProblemError
    from .solvers import SolverError

    try:
        _check_outputs(args)
        # small dense solves: one BLAS thread is faster, and results do not depend on it

        for flag in ("problems_dir", "presets_dir"):
            for d in getattr(args, flag, ()):
                if not d.strip() or not Path(d).is_dir():
                    raise UsageError(f"--{flag.replace('_', '-')}: expected a folder of .toml files, got {shown(d)}")
        with blas_threads(1, user_api=None), use_dirs(getattr(args, "problems_dir", ()), getattr(args, "presets_dir", ())):
            return int(args.func(args) or 0)
    except (UsageError, ProblemError, SolverError, PlannerError) as exc:
        print(f"rasec-opt: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the user gave cannot be read or written
        from .inert import inert

        where = inert(str(exc.filename)) if exc.filename is not None else ""
        if len(where) > 200:  # a name too long for the file system: its start says which
            where = f"{where[:80]}… ({len(where)} characters)"
        what = inert(exc.strerror or str(exc))
        print(f"rasec-opt: error: {where}: {what}" if where else f"rasec-opt: error: {what}", file=sys.stderr)
        return 2
    except GPNumericalError as exc:
        print(f"rasec-opt: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except MemoryError:
        print("rasec-opt: error: out of memory (a smaller grid, fewer probes or fewer trials)", file=sys.stderr)
        return 2
    except RecursionError:
        print("rasec-opt: error: an input is nested too deeply", file=sys.stderr)
        return 2
    except ImportError as exc:  # an optional dependency the chosen option needs
        print(f"rasec-opt: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (ValueError, OverflowError) as exc:  # bad values that reached a library below the loaders
        print(f"rasec-opt: error: {_one_line(exc) or type(exc).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rasec-opt: interrupted", file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    """The message on one line, control characters from files shown as escapes (``inert``)."""
    from .inert import inert

    text = inert(" ".join(str(exc).split()))
    return text if len(text) <= MAX_ERROR_CHARS else f"{text[:MAX_ERROR_CHARS]}… ({len(text)} characters)"


#: the longest error line printed: a message quoting a huge value from a file is cut here
MAX_ERROR_CHARS = 2000


def _probe_dir(folder: Path, option: str) -> None:
    """Create ``folder`` (and parents) and check a file can be written in it, before any work."""
    import tempfile

    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{option}: {folder}: is a file, expected a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".rasec-opt-write-check-"):
            pass
    except OSError as exc:
        raise UsageError(f"{option}: {folder}: cannot write there: {exc.strerror or exc}") from None


def _check_outputs(args) -> None:
    """Output paths fail now, not after minutes of computing: files' folders and --out folders;
    a device, FIFO or socket where a file would be written is refused (``check_target``)."""
    from .inert import shown
    from .targets import check_target

    inputs = _input_files(args)
    for opt in ("json", "plot"):
        p = getattr(args, opt, None)
        if p and isinstance(p, str):
            path = Path(p)
            if path.is_dir() or path.name in ("", ".."):
                raise UsageError(f"--{opt}: expected a file path, got the folder {p!r}")
            written = {path, path.with_name(path.name + ".png"), path.with_suffix(".png"), path.with_suffix(".svg")}
            for q, what in inputs:
                if any(w.is_file() and os.path.samefile(w, q) for w in written):
                    raise UsageError(f"--{opt}: {p} is the {what} this command reads; expected another path "
                                     "(writing there would replace it)")
            check_target(path if opt == "json" or path.suffix else path.with_suffix(".png"), f"--{opt}")
            _probe_dir(path.parent if str(path.parent) else Path("."), f"--{opt}")
    out = getattr(args, "out", None)
    if out is not None:
        if not out.strip():  # Path("") is the current folder: files would land there unasked
            raise UsageError(f"--out: expected a folder, got {shown(out)}")
        if Path(out).is_dir():
            for entry in Path(out).iterdir():
                if entry.suffix in (".json", ".csv", ".md", ".png", ".svg") and not entry.is_dir():
                    check_target(entry, "--out")
        _probe_dir(Path(out), "--out")


def _input_files(args) -> list[tuple[Path, str]]:
    """The files this command reads that exist (a problem, preset, readings or results file, by path
    or found by name), each with what it is: no output may be written over one of them."""
    from .datafiles import find_data_file

    named = [(getattr(args, "problem", None), "problems", "problem file"), (getattr(args, "preset", None), "solvers",
             "solver preset"), (getattr(args, "readings", None), None, "readings"),
             (getattr(args, "results", None), None, "results file")]
    named += [(q, "problems", "problem file") for q in getattr(args, "problems", None) or ()]
    if isinstance(getattr(args, "solver", None), list):
        named += [(q, "solvers", "solver preset") for q in args.solver]
    found = []
    for name, kind, what in named:
        if not isinstance(name, str) or not name:
            continue
        path = Path(name) if kind is None else find_data_file(name, kind)
        if path is not None and path.is_file():
            found.append((path, what))
    return found


if __name__ == "__main__":
    sys.exit(main())
