"""The command line's subcommands: each ``cmd_*`` takes the parsed arguments and returns
the exit code (:mod:`rasec_opt.cli` builds the parser and turns errors into one line)."""

from __future__ import annotations

import math
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .cli_io import write_whole
from .config import DuplicateKeyError, json_loads, json_text
from .inert import inert, inert_text, shown
from .robots import robot_model, robot_names

__all__ = ["BENCH_OUT", "UsageError", "cmd_bench", "cmd_estimate", "cmd_list", "cmd_plot", "cmd_reproduce", "cmd_run", "cmd_solvers",
           "run_json"]


#: where ``rasec-opt bench`` writes by default, and where ``plot pareto`` reads from by default
BENCH_OUT = Path("out/bench")


class UsageError(Exception):
    """A user's mistake: reported in one line, exit code 2."""


def _parse_options(items: Sequence[str] | None, solver: str) -> dict[str, Any]:
    """``-o KEY=VALUE`` items, parsed and checked against the solver's declared options."""
    from .solvers import SolverError, solver_class
    from .solvers.kit import OptionError

    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"--option: expected KEY=VALUE (e.g. theta=0.3), got {shown(item)}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = solver_class(solver).Options.parse(k.strip(), v)
        except OptionError as exc:
            raise SolverError(f"--option: solver {solver}: {exc}", option=exc.option) from None
    return out


#: the flags that set a key of a problem section: flag (argparse dest) -> (section, key)
_FLAGS = {
    "robot": ("robot_config", "model"),
    **{k: ("constraints", k) for k in ("max_step_mm", "max_base_rotation_deg", "total_travel_mm",
                                         "total_base_rotation_deg")},
    "soft_when": ("model", "soft_when"),
    "outliers": ("model", "outliers"),
}


def _problem_with_flags(args, preset=None) -> Any:
    """The problem file, then the preset's overrides, then the explicit flags (the last word wins)."""
    from .problem import load_problem

    p = load_problem(args.problem)
    if preset is not None:
        p = preset.apply(p)
    changes: dict[str, Any] = {}
    for flag, (sec, key) in _FLAGS.items():
        if getattr(args, flag, None) is not None:
            changes.setdefault(sec, {})[key] = getattr(args, flag)
    if getattr(args, "probes", None) is not None:
        changes["n_probes"] = args.probes
    return p.with_overrides(**changes) if changes else p


def _joint_robot() -> str:
    """The robot `plot joints` draws: the first registered robot model that has joints."""
    return next(n for n in robot_names() if robot_model(n).has_joints)


def run_json(result, problem) -> dict[str, Any]:
    """The JSON of ``rasec-opt run`` (schema in the docs' JSON page)."""
    import numpy as np

    from .episode import episode_region
    from .recorded import model_json

    planner = result.planner
    steps = planner.steps
    out: dict[str, Any] = {
        "problem": problem.name,
        "solver": result.solver,
        "solver_options": planner.solver.options(),
        "seed": result.seed,
        "shape_class": result.shape_class,
        **{k: v for k, v in result.final.items()},
        "probes": [[s.point_mm[0], s.point_mm[1], s.value] for s in steps],
        "f1_curve": [float(v) for v in result.f1],
        "travel_curve_mm": [float(v) for v in result.travel_mm],
        "rotation_curve_deg": [float(v) for v in result.rotation_deg],
        "model": model_json(planner, result.level),
        "robot": problem.robot_config.model,
        **problem.constraints.to_json(),
        "violations": result.violations,
        "step_ms": [float(v) for v in result.step_ms],
        "fallbacks": int(np.sum(result.fallback)),
        "reprobes": sum(1 for s in steps if s.proposal.get("reprobe")),
        "left_out": [int(i) for i in planner.left_out],
        "incision": result.estimate.incision.to_dict(),
        "region": episode_region(result, problem),
    }
    model = robot_model(problem.robot_config.model)
    if model.has_joints:
        out["joints_deg"] = [s.joints_deg for s in steps]
    out.update(model.run_json(problem.robot))
    return out


def cmd_run(args) -> int:
    import numpy as np

    from .episode import run_episode
    from .plots import plot_map

    preset = None
    if args.preset is not None:
        if args.solver is not None:
            raise UsageError(f"--solver, --preset: give one of them, got --solver {args.solver} and --preset {args.preset}")
        from .presets import load_preset

        preset = load_preset(args.preset)
        solver, label = preset.solver, f"{preset.name} ({preset.solver})"
    else:
        solver = label = args.solver or "rasec"
    problem = _problem_with_flags(args, preset)
    problem = problem.with_layout(args.seed)  # a random layout: as in bench, the seed draws it too
    opts = {**(preset.options if preset else {}), **_parse_options(args.option, solver)}
    t0 = time.perf_counter()
    res = run_episode(problem, solver, seed=args.seed, solver_options=opts)
    wall = time.perf_counter() - t0
    f = res.final
    v = res.violations
    lim = problem.constraints
    print(f"{inert(problem.name)} · {inert(label)} · seed {args.seed} · {len(res.probes)} probes · robot {problem.robot_config.model}")
    print(f"  precision {f['precision']:.3f}  recall {f['recall']:.3f}  F1 {f['f1']:.3f}  (interior F1 {f['f1_interior']:.3f})")
    print(f"  travel {f['travel_mm']:.1f} mm  base rotation {f['rotation_deg']:.2f} deg")
    print(f"  limits M = {lim.max_step_mm:g} mm, N = {lim.max_base_rotation_deg:g} deg: {v['steps']} violating steps "
          f"(worst +{v['worst_step_excess_mm']:.2f} mm, "
          f"+{v['worst_rotation_excess_deg']:.2f} deg)")
    from .limits import reference_limits

    ref = reference_limits(problem.robot_config.model)
    print(f"  reference M = {ref.max_step_mm:g} mm, N = {ref.max_base_rotation_deg:g} deg (the bench's, whatever the "
          f"limits above): {ref.violations(res.step_travel_mm, res.step_rotation_deg)['steps']} steps over")
    if math.isfinite(lim.total_travel_mm) or math.isfinite(lim.total_base_rotation_deg):
        print(f"  budgets {lim.total_travel_mm:g} mm, {lim.total_base_rotation_deg:g} deg: "
              f"{v['budget_steps']} steps past a budget (over by {v['travel_over_budget_mm']:.2f} mm, "
              f"{v['rotation_over_budget_deg']:.2f} deg)")
    print(f"  step time median {np.median(res.step_ms):.2f} ms, episode {wall:.2f} s, fallbacks {int(res.fallback.sum())}")
    if res.planner.sensor.contacts_can_fail:
        n_re = sum(1 for s in res.planner.steps if s.proposal.get("reprobe"))
        print(f"  outlier screen: {n_re} re-probes, {len(res.planner.left_out)} readings left out of the map")
    capped = [d.get("bound_gap", 0.0) for d in res.diagnostics if d.get("timed_out") or d.get("node_capped")]
    if capped:
        known = [g for g in capped if g is not None and math.isfinite(g)]
        worst = f"largest bound gap {max(known):.3g}" if len(known) == len(capped) else "bound gap unknown on some"
        print(f"  search limit hit on {len(capped)} steps: best plan so far, {worst}")
    best = res.estimate.incision.best
    if best is None:
        print(f"  incision: none recommended ({inert(res.estimate.incision.reason)})")
    else:
        print(f"  incision: cut at ({best.cut_mm[0]:.1f}, {best.cut_mm[1]:.1f}) mm in zone {best.rank} "
              f"(area {best.area_mm2:.0f} mm², {best.length_mm:.0f} x {best.width_mm:.0f} mm, "
              f"P(soft) {best.cut_confidence:.2f}); {len(res.estimate.incision.zones)} zone(s)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        write_whole(args.json, json_text(run_json(res, problem), indent=1))
        print(f"  wrote {inert(args.json)}")
    if args.plot:
        for p in plot_map(res, args.plot):
            print(f"  wrote {inert(p)}")
    return 0


#: the patch ``estimate`` assumes without --problem: the default workspace, adaptive level, no phantom
DEFAULT_ESTIMATE_PROBLEM = {"name": "recorded", "model": {"level": "adaptive"}}


def cmd_estimate(args) -> int:
    from .planner import Planner
    from .plots import plot_map
    from .problem import load_problem, problem_from_dict
    from .recorded import estimate_json, recorded_result, summary_lines

    problem = (load_problem(args.problem) if args.problem is not None
               else problem_from_dict(DEFAULT_ESTIMATE_PROBLEM, source="<default workspace>"))
    sensor = {k: v for k, v in (("soft_when", args.soft_when), ("outliers", args.outliers)) if v is not None}
    planner = Planner.from_readings(problem, args.readings, solver=args.solver, sensor=sensor or None)
    res = recorded_result(planner)
    print("\n".join(inert(line) for line in summary_lines(res, args.readings)))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        write_whole(args.json, json_text(estimate_json(res, args.readings), indent=1))
        print(f"  wrote {inert(args.json)}")
    if args.plot:
        for p in plot_map(res, args.plot):
            print(f"  wrote {inert(p)}")
    return 0


def _machine() -> str:
    import numpy as np

    return f"{platform.node()} · {platform.processor() or platform.machine()} · Python {platform.python_version()} · numpy {np.__version__}"


def cmd_reproduce(args) -> int:
    from .studies.reproduce import format_report, reproduce_all

    sections = args.section or None
    if args.plot and not {"pareto", "budget"} & set(sections or ()):
        raise UsageError("--plot: expected --section pareto or --section budget with it (the default sections "
                         "draw no figure)")
    if args.plot:  # every figure file it will save, checked before the episodes run
        from .plots_front import figure_files

        figure_files(args.plot)
        if {"pareto", "budget"} <= set(sections):
            figure_files(str(Path(args.plot).with_suffix("")) + "_budget")
    t0 = time.perf_counter()
    rep = reproduce_all(trials=args.trials, sections=sections, jobs=args.jobs)
    rep["machine"] = _machine()
    rep["seconds"] = time.perf_counter() - t0
    print(format_report(rep))
    if "pareto" in rep and args.plot:
        from .plots import plot_pareto

        rows = [{**r, "M": math.inf if r["M"] is None else r["M"], "N": math.inf if r["N"] is None else r["N"]}
                for r in rep["pareto"]]
        for p in plot_pareto(rows, args.plot):
            print(f"wrote {inert(p)}")
    if "budget" in rep and args.plot:
        from .plots import plot_budget

        path = args.plot if "pareto" not in rep else str(Path(args.plot).with_suffix("")) + "_budget"
        for p in plot_budget(rep["budget"], path):
            print(f"wrote {inert(p)}")
    trials = ", ".join(f"{k} {v}" for k, v in rep["section_trials"].items())
    print(f"trials: {trials} · {rep['seconds']:.1f} s on {rep['machine']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        write_whole(args.json, json_text(rep, indent=1))
        print(f"wrote {inert(args.json)}")
    return 0


def _bench_progress(total: int, quiet: bool):
    """A rich progress bar on stderr; returns (callback, context manager)."""
    from contextlib import nullcontext

    if quiet:
        return None, nullcontext()
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    prog = Progress(TextColumn("[bold]bench"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                    TextColumn("{task.description}", markup=False), console=Console(stderr=True), transient=False)
    task = prog.add_task("", total=total)

    def cb(ep):
        prog.update(task, advance=1, description=inert(f"{ep['problem']} · {ep['solver']} · seed {ep['seed']}"))
    return cb, prog


def _console():
    from rich.console import Console

    c = Console()
    if not c.is_terminal:
        c = Console(width=160)
    return c


def cmd_bench(args) -> int:
    from .bench import print_table, resolve_problems, run_bench, write_outputs
    from .presets import load_presets

    presets = load_presets(args.solver, include_slow=args.slow)
    refs = resolve_problems(args.problems)
    total = len(refs) * len(presets) * args.trials
    cb, ctx = _bench_progress(total, args.quiet)
    with ctx:
        res = run_bench(refs, presets, trials=args.trials, iterations=args.iterations, jobs=args.jobs,
                        dask=args.dask, progress=cb)
    print_table(res.rows, console=_console())
    m = res.machine
    print(f"{m['episodes']} episodes in {res.seconds:.1f} s ({m['execution']}) on {m['cpu']}, {m['cores']} cores")
    written = write_outputs(res, args.out, figures=not args.no_figures, presets=presets)
    print(f"wrote {len(written)} files to {inert(args.out)}: " + ", ".join(inert(p.name) for p in written))
    return 0


def cmd_plot(args) -> int:
    from . import plots
    from .bench import map_results, run_bench
    from .presets import load_presets
    from .problem import clean_name

    out = Path(args.out)
    kind = args.kind
    if kind != "kernels" and kind != "pareto" and not args.problem:
        raise UsageError(f"plot {kind}: expected a PROBLEM (e.g. rasec-opt plot {kind} paper_two_rings)")
    written: list[Path] = []
    if kind == "kernels":
        written = plots.plot_kernels(out / "kernels")
    elif kind == "maps":
        presets = load_presets(args.solver, include_slow=args.slow)
        res = map_results(args.problem, presets, seed=args.seed, iterations=args.iterations)
        written = plots.plot_maps(res, out / f"maps_{clean_name(res[0].problem)}")
    elif kind == "curves":
        presets = load_presets(args.solver, include_slow=args.slow)
        res = run_bench([args.problem], presets, trials=args.trials, iterations=args.iterations, jobs=args.jobs)
        written = plots.plot_curves(res.episodes, out / f"curves_{clean_name(res.rows[0]['problem'])}")
    elif kind == "joints":
        presets = load_presets(args.solver or ["rasec"])
        for pr in presets:
            from dataclasses import replace

            pr = replace(pr, problem={**pr.problem, "robot": _joint_robot()})
            (r,) = map_results(args.problem, [pr], seed=args.seed, iterations=args.iterations)
            written += plots.plot_joints(r, out / f"joints_{clean_name(r.problem)}_{clean_name(pr.name)}")
    elif kind == "pareto":
        from .plots import plot_pareto

        src = Path(args.results or BENCH_OUT / "results.json")
        if not src.is_file():
            hint = "run `rasec-opt bench` first" if args.results is None else "the results.json of a bench run"
            raise UsageError(f"--results: {src}: no such file ({hint})")
        try:
            rows = json_loads(src.read_text(encoding="utf-8"))
        except DuplicateKeyError as exc:
            raise UsageError(f"--results: {src}: {exc}") from None
        except (ValueError, RecursionError) as exc:
            raise UsageError(f"--results: {src}: not a JSON file: {' '.join(str(exc).split())}") from None
        if isinstance(rows, dict) and isinstance(rows.get("pareto"), list):  # reproduce --json
            rows = rows["pareto"]
        if not (isinstance(rows, list) and rows and all(isinstance(r, dict) for r in rows)):
            raise UsageError(f"--results: {src}: expected the results.json of `rasec-opt bench` (a list of rows)")
        for i, r in enumerate(rows):
            for key in ("problem", "solver"):
                if not isinstance(r.get(key), str):
                    raise UsageError(f"--results: {src}: row {i + 1}: {key}: expected a name (a string), "
                                     f"got {type(r.get(key)).__name__ if key in r else 'nothing'}")
        if args.problem is not None and args.problem not in {r.get("problem") for r in rows}:
            raise UsageError(f"plot pareto: {shown(args.problem)} is not a problem in {src}")
        try:
            if args.problem is not None:
                written = plot_pareto(rows, out / f"pareto_{clean_name(args.problem)}", problems=[args.problem])
            else:
                written = plot_pareto(rows, out / "pareto")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise UsageError(f"--results: {src}: not bench results (a row lacks or mangles {exc})") from None
    for p in written:
        print(f"wrote {inert(p)}")
    return 0


def cmd_list(args) -> int:
    from .catalog import preset_rows, problem_rows

    invalid: list[tuple[str, str]] = []
    rows = problem_rows(invalid) if args.command == "problems" else preset_rows(invalid)
    _print_list(args, rows)
    for _, msg in invalid:  # every valid file is listed; each invalid one is a line on stderr, exit code 2
        print(f"rasec-opt: error: {inert(msg)}", file=sys.stderr)
    return 2 if invalid else 0


def _print_list(args, rows: list[dict[str, str]]) -> None:
    if args.json:
        print(json_text(rows, indent=1))
        return
    from rich.table import Table

    t = Table(show_edge=False, header_style="bold")
    for col in ("name", "description", "solver and overrides" if args.command == "presets" else "problem"):
        t.add_column(col, overflow="fold")
    for r in rows:
        t.add_row(inert_text(r["name"]), inert_text(r["description"]), inert_text(r["summary"]))
    _console().print(t)
    if args.paths:
        for r in rows:
            print(f"{inert(r['name'])}: {inert(r['path'])}")
    if args.command == "presets":
        from .solvers import solver_names

        print(f"registered solvers (run --solver NAME): {', '.join(solver_names())}")


def cmd_solvers(args) -> int:
    from .solvers import solver_class, solver_names
    from .solvers.kit import options_text

    for name in args.names or solver_names():
        cls = solver_class(name)
        print(f"{name}{' (constrained)' if cls.constrained else ''}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        print(options_text(cls.Options), end="")
    return 0
