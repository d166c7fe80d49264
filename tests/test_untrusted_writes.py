"""Writes go only to regular files or new paths; no session is erased; one lock per file, whatever its name."""

from __future__ import annotations

import json
import os
import socket
import stat
from pathlib import Path

import pytest
from cli_invoke import invoke

from rasec_opt import Planner, PlannerError

WS = {"name": "w", "workspace": {"size_mm": [6, 6], "spacing_mm": 1.0}, "model": {"level": 0.5}, "n_probes": 8}


def _drive(p: Planner, n: int) -> None:
    for _ in range(n):
        p.tell(p.ask().point_mm, 0.3)


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "pipe.json"
    os.mkfifo(path)
    return path


@pytest.fixture
def sock(tmp_path):
    path = tmp_path / "s.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(path))
    yield path
    s.close()


def _kind(path: Path) -> int:
    return stat.S_IFMT(os.stat(path).st_mode)


# ------------------------------------------------------------------ not a regular file

@pytest.fixture
def device(tmp_path) -> Path:
    """A device node that a broken implementation may replace without harm: a null device made in
    ``tmp_path`` (as root), else a symbolic link to /dev/null (a rename replaces the link, not the node).
    Never /dev/null itself: as root, replacing it would break the machine."""
    path = tmp_path / "null.json"
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(os.major(os.stat("/dev/null").st_rdev), os.minor(os.stat("/dev/null").st_rdev)))
    except (PermissionError, OSError):
        os.symlink("/dev/null", path)
    return path


def test_a_device_as_state_path_is_refused_and_left_a_device(device):
    before = os.stat(device)
    with pytest.raises(PlannerError, match=r"state_path: .*null\.json: is a device"):
        Planner(WS, "grid_exact", state_path=device, overwrite=True)
    with pytest.raises(PlannerError, match=r"is a device"):
        Planner(WS, "grid_exact").save(device, overwrite=True)
    after = os.stat(device)
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino and after.st_rdev == before.st_rdev


@pytest.mark.parametrize("which", ["fifo", "sock"])
def test_a_fifo_or_socket_as_state_path_is_refused_before_any_write(which, request, tmp_path):
    path = request.getfixturevalue(which)
    kind = _kind(path)
    for make in (lambda: Planner(WS, "grid_exact", state_path=path, overwrite=True),
                 lambda: Planner(WS, "grid_exact").save(path, overwrite=True),
                 lambda: Planner.load(path),
                 lambda: Planner.from_readings(WS, [[0, 0, 0.2]], state_path=path, overwrite=True)):
        with pytest.raises(PlannerError, match=r"is a (FIFO|socket); expected a regular file"):
            make()
        assert _kind(path) == kind
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temp file, no lock file


def test_a_symlink_to_a_device_or_to_nothing_is_refused(tmp_path, device):
    dev, nowhere = tmp_path / "dev.json", tmp_path / "nowhere.json"
    os.symlink(device, dev)
    os.symlink(tmp_path / "missing" / "x.json", nowhere)
    with pytest.raises(PlannerError, match="is a device"):
        Planner(WS, "grid_exact", state_path=dev, overwrite=True)
    with pytest.raises(PlannerError, match="symbolic link to a missing file"):
        Planner(WS, "grid_exact", state_path=nowhere)
    assert os.path.islink(dev) and os.path.islink(nowhere)


def _fifo_at(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("case", ["run_json", "run_plot", "run_plot_stem", "estimate_json", "bench_out", "device"])
def test_cli_outputs_that_are_not_regular_files_are_refused_before_any_work(case, tmp_path, capsys, device):
    csv = tmp_path / "r.csv"
    csv.write_text("x_mm,y_mm,value\n0,0,0.2\n1,0,0.4\n")
    argv = {
        "run_json": ["run", "paper_two_rings", "--probes", "2", "--json", str(_fifo_at(tmp_path / "o.json"))],
        "run_plot": ["run", "paper_two_rings", "--probes", "2", "--plot", str(_fifo_at(tmp_path / "m.png"))],
        "run_plot_stem": ["run", "paper_two_rings", "--probes", "2", "--plot", str(tmp_path / "m"),
                          "--json", str(tmp_path / "ok.json")],
        "estimate_json": ["estimate", str(csv), "--json", str(_fifo_at(tmp_path / "e.json"))],
        "bench_out": ["bench", "paper_two_rings", "--solver", "rasec", "--trials", "1", "--iterations", "2",
                      "--quiet", "--no-figures", "--out", str(tmp_path / "out")],
        "device": ["run", "paper_two_rings", "--probes", "2", "--json", str(device)],
    }[case]
    # run_plot_stem: no suffix, so the figure is m.png, the FIFO "run_plot" made
    if case == "bench_out":
        _fifo_at(tmp_path / "out" / "results.csv")
    before = {p.name for p in tmp_path.rglob("*")}
    code, out, err = invoke(argv, capsys)
    assert code == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert "is a FIFO" in err or "is a device" in err, err
    assert out == ""  # no episode ran
    assert {p.name for p in tmp_path.rglob("*")} == before  # nothing written beside
    assert stat.S_ISCHR(os.stat(device).st_mode)


def test_plot_map_from_the_api_refuses_a_fifo(tmp_path):
    from rasec_opt import load_problem
    from rasec_opt.episode import run_episode
    from rasec_opt.plots import plot_map
    from rasec_opt.targets import TargetError

    res = run_episode(load_problem("paper_two_rings").with_overrides(n_probes=2), "rasec", seed=0)
    fifo = _fifo_at(tmp_path / "m.png")
    with pytest.raises(TargetError, match="is a FIFO"):
        plot_map(res, fifo)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


# ------------------------------------------------------------------ save follows the constructor's rule

def test_save_over_a_closed_session_is_refused_without_overwrite(tmp_path):
    f = tmp_path / "a.json"
    with Planner(WS, "grid_exact", state_path=f) as p:
        _drive(p, 5)
    before = f.read_bytes()
    other = Planner(WS, "grid_exact")
    with pytest.raises(PlannerError, match="a saved session is already there"):
        other.save(f)
    assert f.read_bytes() == before
    assert len(json.loads(f.read_text())["probes"]) == 5
    other.save(f, overwrite=True)
    assert json.loads(f.read_text())["probes"] == []


def test_save_to_its_own_state_file_needs_no_overwrite(tmp_path):
    f = tmp_path / "a.json"
    link = tmp_path / "link.json"
    with Planner(WS, "grid_exact", state_path=f) as p:
        _drive(p, 2)
        p.save(f)
        os.symlink(f, link)
        p.save(link)  # the same file under another name
        assert len(json.loads(f.read_text())["probes"]) == 2
        assert os.path.islink(link)


# ------------------------------------------------------------------ one lock per file identity

@pytest.mark.parametrize("how", ["symlink", "hardlink", "hardlink_after_writes", "relative_dots"])
def test_another_name_for_a_live_session_shares_its_lock(how, tmp_path):
    f = tmp_path / "a.json"
    live = Planner(WS, "grid_exact", state_path=f)
    _drive(live, 2 if how != "hardlink_after_writes" else 0)
    (tmp_path / "sub").mkdir()
    alias = {"symlink": tmp_path / "sub" / "l.json", "hardlink": tmp_path / "sub" / "h.json",
             "hardlink_after_writes": tmp_path / "sub" / "h.json",
             "relative_dots": tmp_path / "sub" / ".." / "a.json"}[how]
    if how == "symlink":
        os.symlink(f, alias)
    elif how.startswith("hardlink"):
        os.link(f, alias)
        if how == "hardlink_after_writes":  # the live planner rewrites its file: the link is its file no more
            _drive(live, 2)
            os.unlink(alias)
            os.link(f, alias)
    before = f.read_bytes()
    for attempt in (lambda: Planner.load(alias),
                    lambda: Planner(WS, "grid_exact", state_path=alias, overwrite=True),
                    lambda: Planner(WS, "grid_exact").save(alias, overwrite=True),
                    lambda: Planner.load(f)):
        with pytest.raises(PlannerError, match="another live planner"):
            attempt()
    assert f.read_bytes() == before
    assert Planner.load(alias, state_path=None).n == live.n  # reading a copy is fine
    _drive(live, 1)  # the live planner still writes
    assert len(json.loads(f.read_text())["probes"]) == live.n
    live.close()
    resumed = Planner.load(alias)  # closed: the alias may take it over
    _drive(resumed, 1)
    resumed.close()


def test_a_hard_link_held_in_another_process_is_refused(tmp_path):
    import subprocess
    import sys

    f, link = tmp_path / "a.json", tmp_path / "b.json"
    Planner(WS, "grid_exact", state_path=f).close()
    os.link(f, link)
    code = ("import sys, time; from rasec_opt import Planner; p = Planner.load(sys.argv[1]); "
            "print('held', flush=True); time.sleep(60)")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    child = subprocess.Popen([sys.executable, "-c", code, str(link)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout.readline().strip() == "held"
        with pytest.raises(PlannerError, match="another live planner"):
            Planner.load(f)
    finally:
        child.kill()
        child.wait()
    Planner.load(f).close()  # the killed holder released it


# ------------------------------------------------------------------ bench's library call

@pytest.fixture(scope="module")
def small_bench():
    from rasec_opt import bench

    return bench.run_bench(["paper_two_rings"], ["random"], trials=1, iterations=2)


@pytest.mark.parametrize("which", ["fifo", "device", "sock", "link_to_device"])
def test_write_outputs_refuses_a_node_among_its_files_and_leaves_it(which, request, tmp_path, small_bench):
    from rasec_opt import bench

    out = tmp_path / "out"
    out.mkdir()
    if which == "link_to_device":
        node = request.getfixturevalue("device")
        (out / "results.csv").symlink_to(node)
        target = out / "results.csv"
    else:
        node = request.getfixturevalue(which)
        target = out / "results.csv"
        os.replace(node, target)
    before = os.lstat(target)
    with pytest.raises(ValueError, match="results.csv"):
        bench.write_outputs(small_bench, out, figures=False)
    after = os.lstat(target)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]  # nothing written beside


def test_write_outputs_refuses_a_fifo_as_its_manifest_without_blocking(tmp_path, small_bench):
    import threading
    import time

    from rasec_opt import bench
    from rasec_opt.outputs import MANIFEST

    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / MANIFEST)
    done = threading.Event()

    def unblock():  # a reader blocked on the FIFO is released after 5 s, so a failing test ends
        t0 = time.monotonic()
        while not done.is_set() and time.monotonic() - t0 < 60:
            try:
                os.close(os.open(out / MANIFEST, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
            time.sleep(0.05 if time.monotonic() - t0 > 5 else 0.2)

    t = threading.Thread(target=unblock, daemon=True)
    t.start()
    try:
        with pytest.raises(ValueError, match="FIFO"):
            bench.write_outputs(small_bench, out, figures=False)
    finally:
        done.set()
    assert stat.S_ISFIFO(os.lstat(out / MANIFEST).st_mode)


def test_a_manifest_in_a_shared_folder_removes_no_file_bench_does_not_write(tmp_path, small_bench):
    from rasec_opt import bench
    from rasec_opt.outputs import MANIFEST

    out = tmp_path / "out"
    out.mkdir()
    for name in ("notes.txt", "paper.md", "data.csv", "photo.png"):
        (out / name).write_text("mine")
    (out / MANIFEST).write_text(json.dumps(["notes.txt", "paper.md", "data.csv", "photo.png", "results.csv"]))
    bench.write_outputs(small_bench, out, figures=False)
    for name in ("notes.txt", "paper.md", "data.csv", "photo.png"):
        assert (out / name).read_text() == "mine", name


@pytest.mark.parametrize("given", ["front.png", "front"])
def test_plot_pareto_refuses_a_device_at_the_file_it_saves(given, tmp_path, device, small_bench):
    """``plot_pareto(rows, "front")`` saves front.png: a node there is refused before the figure is drawn."""
    from rasec_opt.plots import plot_pareto

    os.replace(device, tmp_path / "front.png")
    before = os.lstat(tmp_path / "front.png")
    with pytest.raises(ValueError, match=r"front\.png"):
        plot_pareto(small_bench.rows, tmp_path / given)
    assert os.lstat(tmp_path / "front.png").st_ino == before.st_ino
    assert not (tmp_path / "front.svg").exists()


@pytest.mark.parametrize(("sections", "node"), [(["pareto"], "fig.png"), (["budget"], "fig.png"),
                                                (["pareto", "budget"], "fig_budget.png")])
def test_reproduce_refuses_a_node_at_a_figure_file_before_any_episode(sections, node, tmp_path, capsys,
                                                                      monkeypatch):
    from rasec_opt.studies import reproduce

    def no_work(**kw):
        raise AssertionError("the episodes ran before the outputs were checked")

    monkeypatch.setattr(reproduce, "reproduce_all", no_work)
    os.mkfifo(tmp_path / node)
    argv = ["reproduce", *[a for s in sections for a in ("--section", s)], "--plot", str(tmp_path / "fig.png")]
    code, _, err = invoke(argv, capsys)
    assert code == 2 and node in err and "FIFO" in err and len(err.splitlines()) == 1, err
    assert stat.S_ISFIFO(os.lstat(tmp_path / node).st_mode)


def test_plot_pareto_of_a_problem_named_like_a_path_writes_inside_out(tmp_path, capsys, small_bench):
    """The problem names in a results.json are data: one reading ``../x`` names no file outside --out."""
    rows = [dict(r, problem="../../escaped") for r in small_bench.rows]
    src = tmp_path / "results.json"
    src.write_text(json.dumps(rows))
    out = tmp_path / "a" / "b" / "plots"
    code, _, err = invoke(["plot", "pareto", "../../escaped", "--results", str(src), "--out", str(out)], capsys)
    assert code == 0, err
    assert not list(tmp_path.glob("a/pareto_*")) and not list(tmp_path.glob("a/b/pareto_*"))
    assert {p.suffix for p in out.iterdir()} == {".png"}
