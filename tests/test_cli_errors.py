"""Every user mistake on the command line: one line on stderr, exit code 2, no traceback."""

from __future__ import annotations

import pytest

from rasec_opt.cli import main


def invoke(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    out = capsys.readouterr()
    return code, out.err.strip()


@pytest.fixture
def files(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.toml")
    (tmp_path / "badkey.toml").write_text('[workspace]\nsize_mm = [50, 50]\nbogus = 1\n')
    (tmp_path / "badtoml.toml").write_text("name = \n")
    (tmp_path / "badvalue.toml").write_text('[model]\nnoise_std = -1\n')
    (tmp_path / "badkernel.toml").write_text('[model]\nkernel = "RBF"\n')
    (tmp_path / "outside.toml").write_text(
        '[phantom]\nregions = [{ shape = "rect", center_mm = [40, 0], size_mm = [30, 10] }]\n')
    (tmp_path / "smallM.toml").write_text(
        '[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [30, 10] }]\n'
        '[constraints]\nmax_step_mm = 0.5\n')
    (tmp_path / "nophantom.toml").write_text('[model]\nlevel = 0.5\n')
    (tmp_path / "badbudget.toml").write_text('[constraints]\ntotal_travel_mm = true\n')
    (tmp_path / "sigma.toml").write_text('[model.params]\nsigma_f = 1e200\n')
    (tmp_path / "nonutf8.toml").write_bytes(b'name = "x\xff"\n')
    ph = '[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [10, 4] }]\n'
    (tmp_path / "manyprobes.toml").write_text("n_probes = 99999999999999999\n" + ph)
    (tmp_path / "far.toml").write_text('[robot]\nmodel = "ur5"\ntissue_center_mm = [3000.0, 0.0, 0.0]\n' + ph)
    (tmp_path / "evil.toml").write_text('name = "a/../../../x"\n' + ph)
    (tmp_path / "spacing.toml").write_text("[workspace]\nsize_mm = [50, 50]\nspacing_mm = 30\n" + ph)
    (tmp_path / "boolkernel.toml").write_text('[model]\nkernel = "SE"\nparams = { l_mm = true }\n' + ph)
    (tmp_path / "tp.toml").write_text('[model]\nkernel = "TP"\nparams = { normalized = "no" }\n' + ph)
    (tmp_path / "flat.toml").write_text(
        '[phantom]\nregions = [{ shape = "polygon", vertices_mm = [[0, 0], [5, 5], [10, 10]] }]\n')
    (tmp_path / "listkernel.toml").write_text('[model]\nkernel = ["SE"]\n' + ph)
    (tmp_path / "finespacing.toml").write_text("[workspace]\nspacing_mm = 1e-300\n" + ph)
    (tmp_path / "bignoise.toml").write_text("[model]\nnoise_std = 1e308\n" + ph)
    (tmp_path / "gap.toml").write_text("[phantom.random]\ncount = [1, 3]\ngap_mm = 100.0\n")
    (tmp_path / "margin.toml").write_text("[phantom.random]\nmargin_mm = 30.0\n")
    from PIL import Image

    Image.new("L", (100, 100)).save(tmp_path / "jpeg.png", format="JPEG")
    (tmp_path / "jpeg.toml").write_text('[phantom]\nimage = "jpeg.png"\npixel_mm = 0.5\n')
    (tmp_path / "results.txt").write_text("not json")
    (tmp_path / "afile").write_text("")
    (tmp_path / "folder").mkdir()
    return tmp_path


CASES = [
    # (argv, text expected in the one line); "{d}" is the temp folder
    (["run", "no_such_problem"], "no_such_problem: no such problem file"),
    (["run", "{d}/badkey.toml"], "badkey.toml: workspace: unknown key 'bogus'"),
    (["run", "{d}/badtoml.toml"], "badtoml.toml: not valid TOML"),
    (["run", "{d}/badvalue.toml"], "badvalue.toml: model.noise_std: expected a number >= 0"),
    (["run", "{d}/badkernel.toml"], "badkernel.toml: model"),
    (["run", "{d}/outside.toml"], "outside.toml: phantom.regions[0]"),
    (["run", "{d}/smallM.toml"], "smallM.toml: constraints.max_step_mm"),
    (["run", "{d}/folder"], "folder: is a folder; expected a problem file (.toml) or a problem name"),
    (["run"], "the following arguments are required: problem"),
    (["run", "paper_two_rings", "--seed", "x"], "argument --seed: expected an integer, got 'x'"),
    (["run", "paper_two_rings", "--seed", "-1"], "argument --seed: expected an integer >= 0"),
    (["run", "paper_two_rings", "--probes", "0"], "argument --probes: expected a positive integer"),
    (["run", "paper_two_rings", "--probes", "2.5"], "argument --probes: expected an integer"),
    (["run", "paper_two_rings", "--solver", "nope"], "argument --solver: invalid choice: 'nope'"),
    (["run", "paper_two_rings", "--robot", "abb"], "argument --robot: invalid choice: 'abb'"),
    (["run", "paper_two_rings", "--max-step-mm", "nan"], "argument --max-step-mm: expected a positive number"),
    (["run", "paper_two_rings", "--max-step-mm", "-3"], "argument --max-step-mm: expected a positive number"),
    (["run", "paper_two_rings", "--max-step-mm", "abc"], "argument --max-step-mm: expected a number"),
    (["run", "paper_two_rings", "--max-step-mm", "0.5"], "constraints.max_step_mm"),
    (["run", "paper_two_rings", "--max-base-rotation-deg", "0"], "argument --max-base-rotation-deg"),
    (["run", "paper_two_rings", "--total-travel-mm", "0"], "argument --total-travel-mm: expected a positive number"),
    (["run", "paper_two_rings", "--total-base-rotation-deg", "nan"], "argument --total-base-rotation-deg"),
    (["run", "paper_two_rings", "--total-travel-mm", "abc"], "argument --total-travel-mm: expected a number"),
    (["run", "{d}/nonutf8.toml"], "nonutf8.toml: not valid TOML: 'utf-8' codec can't decode"),
    (["run", "{d}/manyprobes.toml"], "manyprobes.toml: n_probes: expected an integer in 1..10000"),
    (["run", "paper_two_rings", "--probes", "99999999999999999"], "argument --probes: expected an integer in 1..10000"),
    (["run", "{d}/far.toml", "--probes", "2"], "far.toml: robot.tissue_center_mm: the UR5 cannot reach the patch"),
    (["run", "{d}/evil.toml"], "evil.toml: name: expected a plain name"),
    (["run", "{d}/spacing.toml"], "spacing.toml: workspace.spacing_mm: 30 mm does not divide size_mm"),
    (["run", "{d}/boolkernel.toml"], "boolkernel.toml: model.params.l_mm: expected a finite number, got True"),
    (["run", "{d}/tp.toml"], "tp.toml: model.params.normalized: expected true or false, got 'no'"),
    (["run", "{d}/flat.toml"], "flat.toml: phantom.regions[0].vertices_mm: the polygon has zero area"),
    (["bench", "{d}/nophantom.toml", "-q"], "nophantom.toml: phantom: missing; the benchmark needs a phantom"),
    (["bench", "paper_two_rings", "-q", "--out", "{d}/afile"], "--out: {d}/afile: is a file, expected a folder"),
    (["run", "paper_two_rings", "--json", "/proc/no/such/r.json"], "--json: /proc/no/such: cannot write there"),
    (["plot", "pareto", "--results", "{d}/results.txt", "--out", "{d}/o"], "--results: {d}/results.txt: not a JSON file"),
    (["run", "paper_two_rings", "-o", "theta=abc", "--probes", "2"], "option theta: expected a number in [0, 1], got 'abc'"),
    (["run", "paper_two_rings", "-o", "theta=true", "--probes", "2"], "option theta: expected a number in [0, 1], got True"),
    (["run", "{d}/sigma.toml"], "sigma.toml: model.params.sigma_f: 1e+200 gives k(0)"),
    (["run", "{d}/badbudget.toml"], "badbudget.toml: constraints.total_travel_mm: expected"),
    (["run", "paper_two_rings", "-o", "theta"], "--option: expected KEY=VALUE"),
    (["run", "paper_two_rings", "-o", "gamma=1"], "unknown option 'gamma'"),
    (["run", "paper_two_rings", "-o", "theta=2"], "theta: expected a number in [0, 1]"),
    (["run", "paper_two_rings", "--json", "{d}/folder"], "argument --json: expected a file path"),
    (["run", "paper_two_rings", "--plot", "{d}/map.bmp"], "argument --plot: expected a figure path"),
    (["run", "paper_two_rings", "--bogus"], "unrecognized arguments: --bogus"),
    (["run", "paper_two_rings", "--probes", "2", "--json", "/proc/no/such/r.json"], "/proc/no"),
    (["reproduce", "--trials", "0"], "argument --trials: expected a positive integer"),
    (["reproduce", "--section", "table9"], "argument --section: invalid choice"),
    (["reproduce", "-j", "0"], "argument -j/--jobs: expected a positive integer, got '0'"),
    (["bench", "--trials", "0"], "argument --trials: expected a positive integer"),
    (["bench", "no_such_problem", "--trials", "1", "-q"], "no_such_problem"),
    (["plot", "maps", "paper_two_rings", "--seed", "-2"], "argument --seed: expected an integer >= 0"),
    (["plot", "maps"], "expected a PROBLEM"),
    (["plot", "nope"], "argument kind: invalid choice"),
    (["bogus"], "invalid choice: 'bogus'"),
    ([], "the following arguments are required: command"),
    (["run", "{d}/nophantom.toml"], "needs a phantom"),
    (["bench", "paper_two_rings", "-q", "--out", ""], "--out: expected a folder, got ''"),
    (["bench", "paper_two_rings", "-q", "--iterations", "20000"], "argument --iterations: expected an integer in 1..10000"),
    (["run", "paper_two_rings", "--problems-dir", ""], "--problems-dir: expected a folder of .toml files, got ''"),
    (["estimate", "{d}/folder"], "folder: is a folder; expected a readings CSV file"),
    (["estimate", "{d}/no.csv"], "no.csv: cannot read it: No such file"),
    (["run", "{d}/listkernel.toml"], "listkernel.toml: model.kernel: expected a kernel name"),
    (["run", "{d}/finespacing.toml"], "finespacing.toml: workspace: size_mm / spacing_mm gives"),
    (["run", "{d}/bignoise.toml"], "bignoise.toml: model.noise_std: expected a magnitude <= 1e+98"),
    (["run", "{d}/gap.toml"], "gap.toml: phantom.random.gap_mm"),
    (["run", "{d}/margin.toml"], "margin.toml: phantom.random: the smallest band"),
    (["reproduce", "--plot", "{d}/p.png"], "--plot: expected --section pareto or --section budget"),
    (["run", "{d}/jpeg.toml"], "jpeg.toml: phantom.image: {d}/jpeg.png: expected a PNG file, got JPEG data"),
    # a path is taken as it is: a typo in its folder ran the shipped file of that name
    (["run", "{d}/nowhere/paper_two_rings.toml"], "nowhere/paper_two_rings.toml: no such file; expected a problem"),
    (["run", "paper_two_rings", "--preset", "{d}/nowhere/route.toml"], "route.toml: no such file; expected a solver"),
    (["run", "paper_two_rings", "--preset", "{d}/nowhere/route"], "nowhere/route: no such file; expected a solver"),
    (["run", "{d}/fifo.toml"], "fifo.toml: not a regular file (a FIFO, device, socket or broken link)"),
    (["run", "paper_two_rings", "--preset", "{d}/fifo.toml"], "fifo.toml: not a regular file"),
    (["run", "paper_two_rings", "--solver", "grid_exact", "-o", "theta=1" + "0" * 5000],
     "--option: solver grid_exact: option theta: expected a number in [0, 1], got '100"),
    (["run", "paper_two_rings", "--solver", "grid_exact", "-o", "theta=" + "[" * 5000],
     "--option: solver grid_exact: option theta: expected a number in [0, 1], got '[[["),
]

#: every numeric flag given a value with a leading '-' that argparse alone would take for a flag
#: (non-finite, exponent): the flag's own check answers, naming it
SIGNED_CASES = [
    (["run", "paper_two_rings", "--seed", "-inf"], "argument --seed: expected an integer, got '-inf'"),
    (["run", "paper_two_rings", "--probes", "-1e3"], "argument --probes: expected an integer, got '-1e3'"),
    (["run", "paper_two_rings", "--max-step-mm", "-inf"], "argument --max-step-mm: expected a positive number"),
    (["run", "paper_two_rings", "--max-base-rotation-deg", "-nan"],
     "argument --max-base-rotation-deg: expected a positive number, got '-nan'"),
    (["run", "paper_two_rings", "--total-travel-mm", "-1e3"], "argument --total-travel-mm: expected a positive"),
    (["run", "paper_two_rings", "--total-base-rotation-deg", "-Infinity"],
     "argument --total-base-rotation-deg: expected a positive number, got '-Infinity'"),
    (["reproduce", "--trials", "-inf"], "argument --trials: expected an integer, got '-inf'"),
    (["reproduce", "-j", "-1e3"], "argument -j/--jobs: expected a positive integer, got '-1e3'"),
    (["bench", "--trials", "-nan"], "argument --trials: expected an integer, got '-nan'"),
    (["bench", "--iterations", "-inf"], "argument --iterations: expected an integer, got '-inf'"),
    (["bench", "--jobs", "-.5e1"], "argument -j/--jobs: expected a positive integer, got '-.5e1'"),
    (["plot", "maps", "paper_two_rings", "--seed", "-1E3"], "argument --seed: expected an integer, got '-1E3'"),
    (["plot", "curves", "paper_two_rings", "--trials", "-inf"], "argument --trials: expected an integer"),
    (["plot", "curves", "paper_two_rings", "--iterations", "-NaN"], "argument --iterations: expected an integer"),
    (["plot", "curves", "paper_two_rings", "-j", "-inf"], "argument -j/--jobs: expected a positive integer"),
    (["run", "paper_two_rings", "--seed", "--probes", "3"], "argument --seed: expected one argument"),  # a flag
]


@pytest.mark.parametrize("argv, text", CASES + SIGNED_CASES)
def test_user_error_is_one_line_and_exit_2(argv, text, files, capsys):
    code, err = invoke([a.replace("{d}", str(files)) for a in argv], capsys)
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("rasec-opt") and "error:" in err
    assert "Traceback" not in err
    assert text.replace("{d}", str(files)) in err


def test_signed_cases_cover_every_numeric_flag():
    """A numeric flag added later needs its case above (every typed flag but names and paths is numeric)."""
    from rasec_opt.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.choices and "run" in a.choices)
    numeric = set()
    for cmd, parser in sub.choices.items():
        for act in parser._actions:
            if act.type is not None and act.type.__qualname__.split(".")[0] not in ("solver_name", "output_path"):
                assert isinstance(act.type("1"), (int, float)), (cmd, act.option_strings)
                numeric.add((cmd, act.option_strings[-1]))
    covered = {(argv[0], f) for argv, _ in SIGNED_CASES for f in argv if f.startswith("-")}
    covered |= {(c, "--jobs") for c, f in list(covered) if f == "-j"}
    assert numeric and numeric <= covered, sorted(numeric - covered)


def test_help_is_not_an_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "-h"])
    assert e.value.code == 0
    out = capsys.readouterr()
    assert "--max-step-mm" in out.out and out.err == ""


def test_dask_without_dask_is_one_line(files, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if dask were not installed
    code, err = invoke(["bench", "paper_two_rings", "--trials", "1", "--iterations", "2", "-q", "--no-figures",
                        "--solver", "rasec", "--dask", "tcp://127.0.0.1:1", "--out", str(files / "o")], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "--dask needs dask.distributed" in err


def test_bench_accepts_a_problem_whose_name_is_not_its_file_stem(files, capsys):
    (files / "my.toml").write_text('name = "other_name"\nn_probes = 3\n[workspace]\nsize_mm = [10, 10]\n'
                                   '[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [6, 2] }]\n')
    code, err = invoke(["bench", str(files / "my.toml"), "--trials", "1", "-q", "--solver", "rasec",
                        "--out", str(files / "b")], capsys)
    assert code == 0, err
    assert (files / "b" / "maps_other_name.png").is_file() and (files / "b" / "curves_other_name.png").is_file()


@pytest.mark.parametrize("argv, what", [
    (["estimate", "{d}/in.csv", "--problem", "{d}/good.toml", "--json", "{d}/in.csv"], "readings"),
    (["estimate", "{d}/in.csv", "--problem", "{d}/good.toml", "--json", "{d}/good.toml"], "problem file"),
    (["run", "{d}/good.toml", "--solver", "random", "--json", "{d}/good.toml"], "problem file"),
    (["run", "{d}/good.toml", "--preset", "{d}/mine.toml", "--json", "{d}/mine.toml"], "solver preset"),
    (["run", "{d}/good.toml", "--solver", "random", "--plot", "{d}/picture"], "problem file"),
])
def test_an_output_over_an_input_is_refused_and_the_input_kept(tmp_path, capsys, argv, what):
    """``estimate r.csv --json r.csv`` replaced the recorded readings with the JSON output."""
    (tmp_path / "in.csv").write_text("x_mm,y_mm,value\n0,0,1\n1,0,0\n2,0,1\n3,0,0\n")
    (tmp_path / "good.toml").write_text('n_probes = 2\n[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], '
                                        'size_mm = [10, 4] }]\n')
    (tmp_path / "mine.toml").write_text('solver = "random"\n')
    (tmp_path / "picture.png").symlink_to(tmp_path / "good.toml")  # the figure the plot would write
    before = {f.name: f.read_bytes() for f in tmp_path.iterdir() if f.is_file()}
    code, err = invoke([a.replace("{d}", str(tmp_path)) for a in argv], capsys)
    assert code == 2 and f"is the {what} this command reads" in err and len(err.splitlines()) == 1, err
    assert {f.name: f.read_bytes() for f in tmp_path.iterdir() if f.is_file()} == before


def test_an_output_path_ending_in_dotdot_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """``--json gone/..`` names a folder once ``gone`` exists: refused before the episode runs,
    and no folder is made."""
    monkeypatch.chdir(tmp_path)
    code, err = invoke(["run", "paper_two_rings", "--probes", "3", "--json", "gone/.."], capsys)
    assert code == 2 and "--json: expected a file path" in err and err.count("\n") <= 1
    assert not (tmp_path / "gone").exists()
