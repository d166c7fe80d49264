"""A session is never silently erased: existing files, locks, leftovers, hostile state files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rasec_opt.planner import Planner, PlannerError
from rasec_opt.planner_setup import SessionOptions
from rasec_opt.session import MAX_ASKS_PER_PROBE

ROOT = Path(__file__).resolve().parent.parent
WS = {"workspace": {"size_mm": [10, 10]}, "model": {"level": 0.5}, "robot": {"start_mm": [0, 0]},
      "constraints": {"max_step_mm": 3}}


def _drive(planner: Planner, n: int) -> None:
    for _ in range(n):
        p = planner.ask()
        planner.tell(p.point_mm, 0.7 if p.point_mm[1] > 0 else 0.1)


def _saved(tmp_path, n: int = 3) -> Path:
    f = tmp_path / "s.json"
    with Planner(WS, "grid_exact", state_path=f) as pl:
        _drive(pl, n)
    return f


def test_a_new_planner_refuses_an_existing_session(tmp_path):
    f = _saved(tmp_path)
    before = f.read_bytes()
    with pytest.raises(PlannerError, match=r"s\.json: a saved session is already there; resume it with Planner\.load"):
        Planner(WS, "grid_exact", state_path=f)
    assert f.read_bytes() == before                     # nothing erased
    pl = Planner(WS, "grid_exact", state_path=f, overwrite=True)
    assert pl.n == 0 and json.loads(f.read_text())["probes"] == []


def test_load_elsewhere_refuses_an_existing_file(tmp_path):
    f = _saved(tmp_path)
    (tmp_path / "o").mkdir()
    other = _saved(tmp_path / "o", 2)
    with pytest.raises(PlannerError, match="a saved session is already there"):
        Planner.load(f, state_path=other)
    assert len(json.loads(other.read_text())["probes"]) == 2
    assert Planner.load(f, state_path=other, overwrite=True).n == 3


def test_two_live_planners_cannot_write_one_file(tmp_path):
    f = tmp_path / "s.json"
    first = Planner(WS, "grid_exact", state_path=f)
    _drive(first, 2)
    with pytest.raises(PlannerError, match="another live planner holds this state file"):
        Planner.load(f)
    with pytest.raises(PlannerError, match="another live planner"):
        Planner(WS, "grid_exact", state_path=f, overwrite=True)
    with pytest.raises(PlannerError, match="another live planner"):
        Planner(WS, "grid_exact").save(f)
    assert Planner.load(f, state_path=None).n == 2      # reading a copy is fine
    first.close()
    with pytest.raises(PlannerError, match="was closed"):  # a closed planner no longer writes
        first.tell((0, 0), 0.1)
    assert first.n == 2
    second = Planner.load(f)
    _drive(second, 1)
    assert len(json.loads(f.read_text())["probes"]) == 3


HOLDER = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {root!r})
    from rasec_opt import Planner
    planner = Planner({ws!r}, "grid_exact", state_path=sys.argv[1])
    print("ready", flush=True)
    sys.stdin.read()
    """
)


def test_lock_holds_across_processes_and_dies_with_the_holder(tmp_path):
    f = tmp_path / "s.json"
    script = tmp_path / "holder.py"
    script.write_text(HOLDER.format(root=str(ROOT), ws=WS))
    proc = subprocess.Popen([sys.executable, str(script), str(f)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stdout.readline().strip() == "ready"
        with pytest.raises(PlannerError, match="another live planner"):
            Planner.load(f)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert Planner.load(f).n == 0                      # the OS released the dead holder's lock


def test_leftover_temp_files_are_removed_on_the_next_load_and_save(tmp_path):
    f = _saved(tmp_path)
    junk = [tmp_path / f"s.json.{k}.tmp" for k in ("a1b2", "zz")]
    for j in junk:
        j.write_text("{half a state")
    keep = tmp_path / "other.json.x.tmp"
    keep.write_text("not ours")
    pl = Planner.load(f)
    assert not any(j.exists() for j in junk) and keep.exists()
    pl.close()
    junk[0].write_text("{again")
    Planner(WS, "grid_exact").save(f, overwrite=True)
    assert not junk[0].exists()


def _bad_state(tmp_path, change) -> Path:
    f = _saved(tmp_path)
    d = json.loads(f.read_text())
    f.write_text(change(d) if callable(change) else change)
    return f


@pytest.mark.parametrize("change, text", [
    (lambda d: json.dumps({**d, "extra": 1}), "unknown key 'extra'"),
    (lambda d: json.dumps({**d, "version": True}), "version: expected 1, got True"),
    (lambda d: json.dumps({**d, "seed": True}), r"seed: expected an integer in 0..2\*\*128 - 1, got True"),
    (lambda d: json.dumps({**d, "seed": 2**128}), r"seed: expected an integer in 0..2\*\*128 - 1, got 3402"),
    (lambda d: json.dumps({**d, "start_mm": [True, 0]}), "start_mm: expected"),
    (lambda d: json.dumps({**d, "probes": [[0, 0, True]] * 3}), "probes: expected"),
    (lambda d: json.dumps({**d, "asks": [1, 10 ** 9, 1]}), f"asks: expected 3 integers in 0..{MAX_ASKS_PER_PROBE}"),
    (lambda d: json.dumps({**d, "asks": [1, 1]}), "asks: expected 3 integers"),
    (lambda d: json.dumps({**d, "asks": [1, True, 1]}), "asks: expected"),
    (lambda d: json.dumps({**d, "first_probe_at_start": 1}), "first_probe_at_start: expected true or false"),
    (lambda d: json.dumps({**d, "flushed": 4}), "flushed: expected an integer in 1..3"),
    (lambda d: json.dumps({**d, "flushed": True}), "flushed: expected an integer in 1..3"),
    ("[" * 100_000 + "]" * 100_000, "not a readable planner state: nested too deeply"),
    (lambda d: json.dumps(d).replace('"grid_exact"', '"grid\\udcff"'), "solver"),
])
def test_hostile_state_files_give_one_line_errors(tmp_path, change, text):
    f = _bad_state(tmp_path, change)
    with pytest.raises(PlannerError, match=text) as e:
        Planner.load(f)
    msg = str(e.value)
    assert msg.startswith(str(f)) and "\n" not in msg


def test_non_utf8_state_file(tmp_path):
    f = _saved(tmp_path)
    f.write_bytes(b'{"version": 1, "solver": "\xff"}')
    with pytest.raises(PlannerError, match="not a readable planner state"):
        Planner.load(f)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 10 ** 12) | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=8)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["version", "problem", "solver", "solver_options", "seed", "start_mm",
                            "first_probe_at_start", "probes", "asks", "flushed", "bogus"]), value=json_values)
def test_fuzzed_state_files_load_or_give_planner_error(tmp_path_factory, key, value):
    f = _saved(tmp_path_factory.mktemp("fz"), 2)
    d = json.loads(f.read_text())
    d[key] = value
    f.write_text(json.dumps(d))
    try:
        Planner.load(f, state_path=None)
    except PlannerError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(f))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(asks=st.lists(st.one_of(st.integers(0, 3), st.integers(MAX_ASKS_PER_PROBE - 2, MAX_ASKS_PER_PROBE + 300)),
                     min_size=1, max_size=3))
def test_whatever_a_loop_asks_its_state_file_loads(tmp_path_factory, asks):
    """A robot loop may re-ask any number of times before a tell: the planner records no more asks
    than a state file replays (the ask past the cap is refused and changes nothing), so the file
    it keeps always loads and the resumed session goes on as the live one."""
    f = tmp_path_factory.mktemp("asks") / "s.json"
    ws = {**WS, "workspace": {"size_mm": [4, 4]}}
    pl = Planner(ws, "random", seed=3, state_path=f)   # random: every ask advances its stream
    for k in asks:
        point = pl.position_mm
        for i in range(k):
            try:
                point = pl.ask().point_mm
            except PlannerError as exc:
                assert i == MAX_ASKS_PER_PROBE and f"ask: {i} asks since the last tell" in str(exc)
                break
        pl.tell(point, 0.5)
    pl.close()
    back = Planner.load(f, state_path=None)
    assert back.probes.tolist() == pl.probes.tolist()
    assert back.ask().point_mm.tolist() == pl.ask().point_mm.tolist()


def test_the_seed_is_at_most_128_bits_so_its_state_file_can_be_read(tmp_path):
    """A seed of 10**5000 made the planner's first save raise Python's own ValueError (no JSON writer or
    reader takes an integer of more than 4300 digits); the largest seed saves and resumes."""
    ws = {"workspace": {"size_mm": [10, 10]}, "model": {"level": "adaptive"}, "robot": {"start_mm": [0, 0]}}
    for seed in (10**5000, 2**128, -1):
        with pytest.raises(PlannerError, match=r"^seed: expected an integer in 0..2\*\*128 - 1, got"):
            Planner(ws, "random", seed=seed, session=SessionOptions(state_path=tmp_path / "s.json"))
    assert not (tmp_path / "s.json").exists()
    with Planner(ws, "random", seed=2**128 - 1, session=SessionOptions(state_path=tmp_path / "s.json")) as pl:
        pl.tell(pl.ask().point_mm, 1.0)
        nxt = pl.ask().point_mm
    assert Planner.load(tmp_path / "s.json", state_path=None).ask().point_mm.tolist() == nxt.tolist()
