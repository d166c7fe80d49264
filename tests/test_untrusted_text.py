"""Printed text from files is inert: control characters are escaped, rich markup is not read."""

from __future__ import annotations

import logging
from functools import partial
from pathlib import Path

import pytest
from cli_invoke import invoke as _invoke
from hypothesis import given, settings
from hypothesis import strategies as st

from rasec_opt.inert import inert, inert_text, shown

invoke = partial(_invoke, strip=False)

ROOT = Path(__file__).resolve().parent.parent
ESC = "\x1b]0;owned\x07\x1b[2J\x1b[31m"
MARKUP = "[bold red]alarm[/bold red]"
NAME = f"x{ESC}[bold red]alarm"  # a file name: no slash
HOSTILE = f"{ESC}{MARKUP}\x9b6n\u202eevil"


def assert_inert(text: str) -> None:
    """No control character but newlines between lines; the markup shown as written."""
    for ch in text:
        assert ch == "\n" or not (ord(ch) < 0x20 or 0x7f <= ord(ch) <= 0x9f or ch in "\u202e\u2066"), repr(text)


def test_inert_escapes_controls_and_keeps_the_rest():
    assert inert("a\x1b[2Jb") == "a\\x1b[2Jb"
    assert inert("\x9b6n\u202e\n\t\x7f") == "\\x9b6n\\u202e\\x0a\\x09\\x7f"
    plain = "paper_two_rings · 30 x 10 mm, μ ± σ, 0.5 deg [0, 1]"
    assert inert(plain) == plain


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=40))
def test_inert_text_never_holds_a_control_character_and_rich_reads_no_markup(s):
    assert_inert(inert(s))
    assert inert_text(s).plain == inert(s)


@pytest.fixture
def hostile_folder(tmp_path, monkeypatch):
    """A problems/ and a solvers/ folder whose description and preset name carry ESC and markup."""
    problems, solvers = tmp_path / "problems", tmp_path / "solvers"
    problems.mkdir()
    solvers.mkdir()
    text = (ROOT / "problems" / "paper_two_rings.toml").read_text()
    text = text.replace('description = "Paper Table III: two 30 x 10 mm rings at y = -12, +12 mm"',
                        "description = " + _toml_string(HOSTILE))
    assert HOSTILE[-4:] in text
    (problems / "hostile.toml").write_text(text.replace('name = "paper_two_rings"', 'name = "hostile"'))
    (solvers / f"{NAME}.toml").write_text(
        'solver = "rasec"\ndescription = ' + _toml_string(HOSTILE) + "\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _toml_string(s: str) -> str:
    return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in s) + '"'


def test_problems_listing_shows_a_hostile_description_inert(hostile_folder, capsys):
    code, out, err = invoke(["problems", "--paths"], capsys)
    assert code == 0, err
    assert_inert(out)
    assert MARKUP in out
    assert "\\x1b" in out and "\\u202e" in out


def test_presets_listing_shows_a_hostile_name_and_description_inert(hostile_folder, capsys):
    code, out, err = invoke(["presets", "--paths"], capsys)
    assert code == 0, err
    assert_inert(out)
    assert "[bold red]" in out.replace("\n", "")
    assert "x\\x1b]0;owned" in out


def test_run_prints_a_hostile_preset_name_inert(hostile_folder, capsys):
    preset = next((hostile_folder / "solvers").glob("*.toml"))
    code, out, err = invoke(["run", "paper_two_rings", "--preset", str(preset), "--probes", "2"], capsys)
    assert code == 0, err
    assert_inert(out)
    assert "x\\x1b]0;owned\\x07\\x1b[2J\\x1b[31m[bold red]alarm" in out


def test_bench_table_shows_a_hostile_preset_name_inert(hostile_folder, capsys, tmp_path):
    code, out, err = invoke(["bench", "paper_two_rings", "--solver", NAME,
                             "--trials", "1", "--iterations", "2", "--quiet", "--no-figures",
                             "--out", str(tmp_path / "out")], capsys)
    assert code == 0, err
    assert_inert(out)
    assert "x\\x1b]0;" in out  # the table's 160 columns may cut the name with an ellipsis
    md = (tmp_path / "out" / "results.md").read_text()
    assert "\x1b" not in md and inert(NAME) in _rendered(md)  # whole, as written


def _rendered(md: str) -> str:
    """The text a Markdown viewer shows for ``md`` (CommonMark with tables)."""
    import html

    from markdown_it import MarkdownIt

    return html.unescape(MarkdownIt("commonmark").enable("table").render(md))


@pytest.mark.parametrize("argv", [
    ["run", f"/nonexistent/{NAME}.toml"],
    ["run", "paper_two_rings", "--preset", f"/nonexistent/{ESC}.toml"],
    ["estimate", f"/nonexistent/{ESC}.csv"],
    ["run", "paper_two_rings", "--solver", f"no{ESC}such"],
])
def test_an_error_naming_a_hostile_path_is_inert(argv, capsys):
    code, _out, err = invoke(argv, capsys)
    assert code == 2, err
    assert_inert(err)
    assert len(err.strip().splitlines()) == 1, err
    assert "\\x1b" in err


def test_a_hostile_bad_file_in_the_listing_is_reported_inert(tmp_path, monkeypatch, capsys):
    (tmp_path / "problems").mkdir()
    (tmp_path / "problems" / f"bad{ESC}.toml").write_text(f'name = "x"\nn_probes = "{MARKUP}"\n')
    monkeypatch.chdir(tmp_path)
    code, out, err = invoke(["problems"], capsys)
    assert code == 2
    assert_inert(err) and assert_inert(out)
    assert "bad\\x1b" in err


def test_a_warning_from_the_library_is_printed_inert(monkeypatch, capsys):
    import rasec_opt.cli_commands as cc

    def warn(args):
        logging.getLogger("rasec_opt").warning("file %s", f"a{ESC}b")
        return 0

    monkeypatch.setattr(cc, "cmd_solvers", warn)
    monkeypatch.setattr("rasec_opt.cli.cmd_solvers", warn, raising=False)
    _code, _out, err = invoke(["solvers"], capsys)
    if "warning" not in err:
        pytest.fail(f"the warning was not shown: {err!r}")
    assert_inert(err)
    assert "a\\x1b]0;owned" in err


def test_the_bench_progress_bar_shows_a_hostile_preset_name_as_written():
    from rasec_opt.cli_commands import _bench_progress

    cb, prog = _bench_progress(1, quiet=False)
    cb({"problem": "p", "solver": NAME + "[/]", "seed": 0})
    task = prog.tasks[0]
    shown = prog.columns[-1].render(task).plain
    assert_inert(shown)
    assert "[bold red]alarm[/]" in shown and "x\\x1b]0;owned" in shown


def _row(problem: str, solver: str) -> dict:
    from rasec_opt.bench import ROW_KEYS

    row = dict.fromkeys(ROW_KEYS, 0.0)
    row.update(problem=problem, solver=solver, trials=1, iterations=2)
    return row


@pytest.mark.parametrize("name", ["a|b", "x<script>alert(1)</script>", "<img src=x onerror=alert(1)>",
                                  "[click](javascript:alert(1))", "`code`|", "a\\|b", "&lt;b&gt;"])
def test_results_md_keeps_a_hostile_name_in_its_cell_as_written(name):
    """A preset's name is its file's stem: a ``|`` would split the table's cell, and raw HTML or a
    link in results.md would be rendered by whatever shows the Markdown."""
    from markdown_it import MarkdownIt

    from rasec_opt.bench_report import TABLE_HEADER, format_markdown

    md = format_markdown([_row("paper_two_rings", name)])
    html = MarkdownIt("commonmark").enable("table").render(md)
    assert "<script" not in html and "<img" not in html and "<a " not in html and "<code" not in html, html
    body = html.split("<tbody>")[1]
    cells = body.count("<td")
    assert cells == len(TABLE_HEADER), html
    solver_cell = body.split("<td>")[2].split("</td>")[0]
    import html as html_lib

    assert html_lib.unescape(solver_cell) == name, html



@pytest.mark.parametrize("name", ["r$\\foo$", "m$x^2$", "a$b$c$"])
def test_bench_figures_draw_a_preset_name_with_dollars_as_written(name, tmp_path):
    """A preset's name is its file's stem; between two ``$`` matplotlib read mathtext: ``r$\\foo$``
    failed the figures (and with them the whole bench output), ``m$x^2$`` was typeset."""
    import matplotlib
    import matplotlib.pyplot as plt

    from rasec_opt import bench, plots

    res = bench.run_bench(["paper_two_rings"], ["random"], trials=1, iterations=2)
    episodes = [dict(e, solver=name) for e in res.episodes]
    rows = [dict(r, solver=name) for r in res.rows]
    written = plots.bench_figures(episodes, rows, tmp_path)
    assert {p.name for p in written} >= {"pareto.png", "curves_paper_two_rings.png"}
    drawn = []
    real_close = plt.close
    try:
        plt.close = lambda fig=None: drawn.append(fig)
        plots.plot_pareto(rows, tmp_path / "again")
    finally:
        plt.close = real_close
    (fig,) = drawn
    texts = [t for t in fig.findobj(matplotlib.text.Text) if name in t.get_text()]
    assert texts and all(not t.get_parse_math() for t in texts)
    real_close(fig)


@settings(max_examples=80, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("ab_*`|\\<>&[]()!#~$- \t\n\x1b;:/=\"'")) | st.characters(),
               max_size=30))
def test_results_md_cell_shows_any_name_as_written(name):
    """Whatever a preset's name holds, its results.md cell renders to the name (control characters
    escaped) and the row keeps its cells."""
    import html

    from markdown_it import MarkdownIt

    from rasec_opt.bench_report import TABLE_HEADER, format_markdown

    rendered = MarkdownIt("commonmark").enable("table").render(format_markdown([_row("p", name)]))
    body = rendered.split("<tbody>")[1]
    assert body.count("<td") == len(TABLE_HEADER), rendered
    cell = body.split("<td>")[2].split("</td>")[0]
    assert "<" not in cell, rendered  # no element: every < is an entity
    assert html.unescape(cell) == inert(name).strip(), rendered


# ---------------------------------------------------------------- quoted values are bounded
HUGE = [lambda: 10**5000, lambda: -(10**5000), lambda: "A" * 10**6, lambda: [1] * 100_000,
        lambda: {"k": "v" * 10**5}, lambda: ("x", [2, {3: 10**6000}])]


@pytest.mark.parametrize("make", HUGE, ids=["int", "-int", "str", "list", "dict", "nested"])
def test_shown_is_short_and_never_raises(make):
    text = shown(make())
    assert len(text) <= 200 and "\n" not in text


@pytest.mark.parametrize("value", ["Random", 1e308, [50, 50, 50], {"sigma_f": 1.0, "l1_mm": 4.0}, None, "x\x1by",
                                   list(range(12))])
def test_shown_is_repr_for_short_values(value):
    assert shown(value) == repr(value)


HUGE_KEYS = [("n_probes", "[" + ",".join(["1"] * 100_000) + "]"), ("n_probes", '"' + "A" * 10**6 + '"'),
             ("A" * 100_000, "1")]


@pytest.mark.parametrize("key, value", HUGE_KEYS, ids=["100k-list", "1MB-string", "100k-key"])
def test_a_huge_value_in_a_problem_file_is_one_short_line(tmp_path, capsys, key, value):
    """A 1 MB value quoted whole made a 1 MB error line."""
    f = tmp_path / "huge.toml"
    f.write_text(f"{key} = {value}\n[workspace]\nsize_mm = [10, 10]\n")
    code, _, err = invoke(["run", str(f)], capsys)
    err = err.strip()
    assert code == 2 and err.startswith("rasec-opt: error: ") and str(f) in err and "\n" not in err
    assert len(err) < 600, len(err)


def test_a_huge_integer_told_is_a_planner_error():
    """``repr`` of an integer of 5000 digits raises ValueError, which escaped ``tell`` unnamed."""
    from rasec_opt import Planner, PlannerError

    pl = Planner({"workspace": {"size_mm": [10, 10]}, "model": {"level": "adaptive"}}, "grid_exact")
    for point, value in [((0, 0), 10**5000), ((10**5000, 0), 1.0), ((0, 0), "1" * 10**6)]:
        with pytest.raises(PlannerError, match="^tell: (value|point_mm): expected") as e:
            pl.tell(point, value)
        assert len(str(e.value)) < 300
    assert pl.n == 0
