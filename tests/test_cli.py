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
    assert len(d["tissue_frame"]) == 4 and len(d["tcp_offset_m"]) == 3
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
