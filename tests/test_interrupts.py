"""Ctrl-C and half-written outputs: exit code 130 and no traceback at any moment, and one
``bench`` run's tables and figures replaced together or not at all."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from rasec_opt import bench
from rasec_opt.outputs import MANIFEST

REPO = Path(__file__).resolve().parents[1]


def _console_script(tmp_path: Path) -> Path:
    """What pip installs as ``rasec-opt``: import main, exit with its code."""
    p = tmp_path / "rasec-opt"
    p.write_text(f"#!{sys.executable}\nimport sys\nfrom rasec_opt.cli import main\n"
                 "if __name__ == '__main__':\n    sys.exit(main())\n")
    p.chmod(0o755)
    return p


@contextmanager
def _ctrl_c_as_at_a_terminal():
    """SIGINT's default action in the command started meanwhile, as a terminal's shell gives it: a
    test run started in the background of a script (``cmd &``) inherits SIGINT ignored, and the
    command would too (a handler, unlike an ignored signal, is reset to the default on exec)."""
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        if ignored:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _wait_for(cond, timeout_s: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError("the command never got there")
        time.sleep(0.01)


def _numpy_loaded(pid: int) -> bool:
    try:
        return "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _has_children(pid: int) -> bool:
    try:
        return bool(Path(f"/proc/{pid}/task/{pid}/children").read_text().split())
    except OSError:
        return False


# The moments: once the command line runs our code (numpy loaded: the interpreter's own start-up,
# before any of rasec-opt's code, is not ours to handle), and 0 / 0.3 s after the workers start
# (they are still importing: each printed a traceback).
@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads /proc to time the Ctrl-C")
@pytest.mark.parametrize("moment", [("numpy", 0.0), ("workers", 0.0), ("workers", 0.3)])
def test_ctrl_c_in_bench_with_two_workers_is_exit_130_without_traceback(tmp_path, moment):
    # the terminal sends SIGINT to the whole process group: the parent and its workers
    script = _console_script(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    with _ctrl_c_as_at_a_terminal():
        p = subprocess.Popen([str(script), "bench", "paper_two_rings", "--solver", "random", "rasec", "--trials", "4",
                              "--iterations", "30", "-j", "2", "-q", "--out", str(tmp_path / "out")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, env=env,
                             cwd=tmp_path)
    try:
        _wait_for(lambda: _numpy_loaded(p.pid) if moment[0] == "numpy" else _has_children(p.pid))
        time.sleep(moment[1])
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    text = err.decode(errors="replace")
    assert "Traceback" not in text, text[-2000:]
    # 130, or killed by SIGINT itself (Python re-raises it where a KeyboardInterrupt passed through
    # its C-level runner, even once caught): a shell shows both as exit status 130
    assert p.returncode in (130, -signal.SIGINT), (p.returncode, text[-2000:])
    assert text.strip().splitlines()[-1] == "rasec-opt: interrupted"


@pytest.fixture(scope="module")
def small_result():
    return bench.run_bench(["paper_two_rings"], ["random"], trials=1, iterations=3)


def _fake_figures(tag: str, fail: bool = False):
    def write_figures(result, out, **kw):
        p = Path(out) / "curves_fake.png"
        p.write_text(tag)
        if fail:
            raise KeyboardInterrupt
        return [p]
    return write_figures


def test_interrupted_bench_write_leaves_the_previous_set_whole(tmp_path, small_result, monkeypatch):
    out = tmp_path / "bench"
    monkeypatch.setattr(bench, "write_figures", _fake_figures("run 1"))
    first = bench.write_outputs(small_result, out, figures=True)
    before = {p.name: p.read_bytes() for p in first}
    assert "curves_fake.png" in before and "results.json" in before

    changed = bench.BenchResult(rows=[dict(r, f1_mean=-1.0) for r in small_result.rows],
                                episodes=small_result.episodes, machine=small_result.machine)
    monkeypatch.setattr(bench, "write_figures", _fake_figures("run 2", fail=True))
    with pytest.raises(KeyboardInterrupt):  # interrupted while it wrote the figures, after the tables
        bench.write_outputs(changed, out, figures=True)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.name != MANIFEST}
    assert after == before  # the previous run's tables and figures, none of the new ones
    assert not any(p.name.startswith(".rasec-opt-new-") for p in out.iterdir())  # no staging left


def test_a_run_without_figures_removes_the_previous_runs_figures(tmp_path, small_result, monkeypatch):
    out = tmp_path / "bench"
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # not a bench file: left alone
    monkeypatch.setattr(bench, "write_figures", _fake_figures("run 1"))
    bench.write_outputs(small_result, out, figures=True)
    assert (out / "curves_fake.png").is_file()
    bench.write_outputs(small_result, out, figures=False)
    names = {p.name for p in out.iterdir()}
    assert "curves_fake.png" not in names  # no old figure beside the new tables
    assert {"results.json", "results.csv", "results.md", "machine.json", "episodes.json", "notes.txt"} <= names
    assert json.loads((out / MANIFEST).read_text()) == ["results.json", "results.csv", "results.md",
                                                        "machine.json", "episodes.json"]
