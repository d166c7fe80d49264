"""The layer order of the library, written once.

Data flows one way: a module imports only from its own layer or a layer
below (and never in a cycle). ``tests/test_layers.py`` reads every import in
``rasec_opt`` (with :mod:`ast`) and checks it against this table; the module
table in ``docs/index.md`` is :func:`markdown_table`, checked by the same test.
An entry is a module or a whole package (``solvers``, ``studies``) of
``rasec_opt``; the top-level ``rasec_opt/__init__.py`` (the public facade) is
above every layer.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["LAYERS", "flow_line", "layer_of", "markdown_table"]

_HERE = Path(__file__).resolve().parent

#: (layer, {module or package: its job}), lowest layer first
LAYERS: tuple[tuple[str, dict[str, str]], ...] = (
    ("foundations", {
        "layers": "this table: the layer order every import follows",
        "version": "the package's version, read from `pyproject.toml` or the installed metadata",
        "inert": "text from files made inert for the terminal: control characters escaped, no rich markup read",
        "targets": "where outputs are written: regular files or new paths, never a device, FIFO or socket",
        "mplrc": "matplotlib imported without the working folder's matplotlibrc (the command line, bench's workers)",
        "config": "the validated config layer of problem files and presets: find, parse, check keys and values",
        "paper": "the numbers the RASEC paper reports (Tables II, III, Fig. 4)",
        "datafiles": "where problem files and presets are found (user folders, RASEC_OPT_PATH, package data)",
        "numerics": "shared helpers: squared distances, min-max normalisation, nearest grid index, BLAS threads",
        "stats": "summary statistics of seeded trials: mean ± std (ddof = 1), paired differences ± SE",
        "limits": "the hard limits (M, N, episode budgets; a problem's `[constraints]`): one check for the guard and the counts",
        "kernels": "SE, OU, TP, SE-OU (paper Eq. 2-5) as composable objects; one formula serves numpy and CasADi",
        "band_family": "`BandFamily`: the sizes, angles and count of soft bands, for the layout generator and every band model",
        "phantoms": "rectangles (rotated), polygons, λ inside / γ outside; seeded noisy probe; random ring layouts",
        "shapes": "random layouts of shape classes outside the bands (discs, arcs, L/T, stacks, small zones)",
        "robots": "robot models, one module each, registered by name: their `[robot]` keys (`RobotConfig`) and the joint N limits",
        "ur5": "the UR5 (pinocchio IK cache, symbolic CasADi FK)",
        "readings": "recorded probe readings: the CSV reader of `estimate` (one-line errors naming the line)",
        "images": "image phantoms: a softness image (PNG / .npy) resampled onto the grid",
        "bounds": "resource bounds: what a run may allocate or compute, estimated and capped before it starts",
        "outputs": "a set of output files replaced together (staged, then swapped in), or not at all",
    }),
    ("problem, GP", {
        "problem_model": "`Problem` and its sections (`Workspace`, `ModelConfig`; `RobotConfig` from robots): validated data, one section per table",
        "problem": "problem files: the validated TOML loader for `problems/*.toml` and dicts",
        "gp": "`GridGP`: the posterior over the candidate grid, one Cholesky row per probe",
        "casadi_gp": "the GP posterior as CasADi expressions (padded parameters)",
        "screen_values": "the robust statistics the screen judges by: half-contrast, class values, leave-one-out",
        "screen": "outlier screening of readings: re-probe suspects, leave out lone contradicted readings",
    }),
    ("acquisition, incision", {
        "acquisition": "the solver's view of a step (`StepState`), Φ1..Φ4 (Eq. 7-10), baseline scores",
        "incision": "incision zones: ranked soft components of the estimated region with a cut point",
        "regions": "region models: from the readings to P(inside), the F1-optimal mask, the evidence and what is open (GP level set, band family, learned-scale GP; the evidence-weighted map)",
        "variance_reduction": "exact Σᵢ Cov(xᵢ, x)² for every grid point (FFT on the grid): the `evr` score",
    }),
    ("solvers", {
        "solvers": "every way of choosing the next probe, one module each, registered by name",
    }),
    ("planner, session", {
        "planner": "the ask/tell `Planner`: the one loop, used by the simulator and by a robot",
        "planner_setup": "a planner's arguments validated into settings (`SessionOptions`; earlier keywords)",
        "planner_map": "the planner's map object: the level, the region, `Estimate` with the incision, probe poses",
        "sensor": "the `Sensor`: polarity, level, noise, outlier policy; makes the planner's screen object",
        "screened": "the planner's screen object: which told readings the map uses",
        "replay": "the planner's session object and its state as data: saved, loaded and replayed",
        "session": "the state file: one locked writer, atomic writes, no session erased, validated on load",
        "one_caller": "one caller at a time: a second thread inside a planner is refused, never interleaved",
        "presets": "solver presets (`solvers/*.toml`): a solver, its options and problem overrides",
        "families": "the solver family of each preset and its robot model, for the summary table and the figures",
    }),
    ("episode, metrics", {
        "episode": "a simulated run: a Planner driven by a phantom, metrics per probe",
        "metrics": "precision / recall / F1 of the estimated region",
        "recorded": "a recorded session offline: the map, incision, summary and JSON of `estimate`",
        "region_record": "the estimated region as JSON (run-length mask, grid, source) and F1 from it",
    }),
    ("bench, studies, plots", {
        "plots": "the figures (kernels, maps, curves, UR5 joints, bench figures)",
        "plots_front": "the energy-front figures: F1 against travel and rotation, the budget front",
        "catalog": "the problems and presets available, with descriptions (`rasec-opt problems / presets`)",
        "bench_report": "the benchmark's table (terminal, Markdown) and the machine it ran on",
        "bench_task": "one task of the sweep: its episode, run to a small summary",
        "bench": "the benchmark sweep (serial, processes, Dask) and its tables",
        "studies": "the comparison studies: reproduce (the paper's tables), pareto, budget, shapes, quality",
    }),
    ("cli", {
        "cli": "`rasec-opt run / estimate / reproduce / bench / plot / problems / presets / solvers`: the parser",
        "cli_commands": "the subcommands: run, estimate, reproduce, bench, plot, problems, presets, solvers",
        "cli_args": "argument types of the command line, with one-line messages",
        "cli_io": "the command line's streams: a closed pipe ends quietly, warnings shown once",
        "__main__": "`python -m rasec_opt`: the same command line as `rasec-opt`",
    }),
)


def layer_of(module: str) -> int | None:
    """Layer number (0 = lowest) of a dotted module name inside ``rasec_opt``, or None."""
    parts = module.split(".")
    if parts[0] == "rasec_opt":
        parts = parts[1:]
    if not parts:
        return None
    for i, (_, mods) in enumerate(LAYERS):
        if parts[0] in mods:
            return i
    return None


def markdown_table() -> str:
    """The layer table as Markdown (shown in docs/index.md)."""
    lines = ["| layer | module | job |", "|---|---|---|"]
    for i, (name, mods) in enumerate(LAYERS):
        for mod, job in mods.items():
            path = f"rasec_opt/{mod}/" if (_HERE / mod).is_dir() else f"rasec_opt/{mod}.py"
            lines.append(f"| {i + 1}. {name} | `{path}` | {job} |")
    return "\n".join(lines) + "\n"


def flow_line() -> str:
    """The layer order on one line, lowest first (shown in the README)."""
    return " → ".join(name for name, _ in LAYERS)
