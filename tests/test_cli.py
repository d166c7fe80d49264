import json

import pytest

from rasec_opt.cli import main


def test_run_writes_json_schema_and_plot(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["run", "paper_two_rings", "--solver", "rasec", "--seed", "1", "--probes", "15",
                 "--json", str(out), "--plot", str(tmp_path / "map.png")]) == 0
    d = json.loads(out.read_text())
    for key in ("problem", "solver", "seed", "precision", "recall", "f1", "travel_mm", "rotation_deg",
                "probes", "f1_curve", "model", "robot", "max_step_mm", "max_base_rotation_deg",
                "violations", "incision"):
        assert key in d
    assert len(d["probes"]) == 15 and len(d["probes"][0]) == 3
    assert d["model"]["kernel"] == "SE-OU"
    assert set(d["model"]["params"]) == {"sigma_f", "l1_mm", "l2_mm", "alpha", "beta"}
    assert (tmp_path / "map.png").stat().st_size > 1000


def test_run_ur5_json_has_kinematics(tmp_path):
    out = tmp_path / "u.json"
    assert main(["run", "paper_two_rings", "--robot", "ur5", "--solver", "grid_exact", "--probes", "5",
                 "--max-step-mm", "8", "--max-base-rotation-deg", "0.5", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["robot"] == "ur5" and len(d["joints_deg"]) == 5 and len(d["joints_deg"][0]) == 6
    assert len(d["tissue_frame_mm"]) == 4 and len(d["tcp_offset_mm"]) == 3
    assert [row[3] for row in d["tissue_frame_mm"]] == [400.0, 0.0, 0.0, 1.0] and d["tcp_offset_mm"] == [0.0, 0.0, 100.0]
    assert d["max_step_mm"] == 8.0 and d["violations"]["steps"] == 0


@pytest.mark.parametrize(
    "argv, text",
    [
        (["run", "no_such_problem"], "no_such_problem"),
        (["run", "paper_two_rings", "--max-step-mm", "0.5"], "max_step_mm"),
        (["run", "paper_two_rings", "-o", "gamma=1"], "gamma"),
        (["run", "paper_two_rings", "-o", "theta"], "KEY=VALUE"),
    ],
)
def test_user_errors_are_one_line_exit_2(argv, text, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert text in err and len(err.splitlines()) == 1


def test_bad_flag_value_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "paper_two_rings", "--max-step-mm", "-3"])
    assert e.value.code == 2


@pytest.fixture
def folder_with_bad_files(tmp_path):
    """A problems folder: one valid problem and two invalid files (bad TOML, an unknown key)."""
    d = tmp_path / "problems"
    d.mkdir()
    (d / "mine.toml").write_text('n_probes = 3\n[workspace]\nsize_mm = [10, 10]\n'
                                 '[phantom]\nregions = [{ shape = "rect", center_mm = [0, 0], size_mm = [6, 2] }]\n')
    (d / "broken.toml").write_text("name = \n")
    (d / "typo.toml").write_text("[workspace]\nbogus = 1\n")
    return d


@pytest.mark.parametrize("as_json", [False, True])
def test_problems_lists_every_valid_file_and_reports_each_invalid_one(folder_with_bad_files, capsys, as_json):
    d = folder_with_bad_files
    code = main(["problems", "--problems-dir", str(d)] + (["--json"] if as_json else []))
    out = capsys.readouterr()
    assert code == 2
    names = [r["name"] for r in json.loads(out.out)] if as_json else out.out
    for name in ("mine", "paper_two_rings", "random_rings"):  # the folder's valid file and the shipped ones
        assert name in names
    assert "broken" not in names and "typo" not in names
    err = out.err.strip().splitlines()
    assert len(err) == 2, err
    assert err[0].startswith(f"rasec-opt: error: {d / 'broken.toml'}: not valid TOML")
    assert err[1].startswith(f"rasec-opt: error: {d / 'typo.toml'}: workspace: unknown key 'bogus'")


def test_presets_lists_the_valid_ones_past_an_invalid_one(tmp_path, capsys):
    (tmp_path / "nosolver.toml").write_text("[options]\ntheta = 0.5\n")
    assert main(["presets", "--presets-dir", str(tmp_path), "--json"]) == 2
    out = capsys.readouterr()
    assert "rasec" in [r["name"] for r in json.loads(out.out)]
    err = out.err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"rasec-opt: error: {tmp_path / 'nosolver.toml'}: solver: missing")


def test_a_named_problem_runs_past_an_invalid_file_in_its_folder(folder_with_bad_files, capsys, monkeypatch):
    d = folder_with_bad_files
    assert main(["run", "mine", "--problems-dir", str(d), "--probes", "2"]) == 0
    assert main(["bench", "mine", "--problems-dir", str(d), "--trials", "1", "-q", "--no-figures",
                 "--solver", "rasec", "--out", str(d.parent / "b")]) == 0
    monkeypatch.chdir(d.parent)  # the folder as ./problems
    assert main(["run", "paper_two_rings", "--probes", "2"]) == 0
    assert main(["problems"]) == 2
    assert "mine" in capsys.readouterr().out
