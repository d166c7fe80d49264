"""Every cost bounded before it is paid, and the hostile inputs that were tracebacks: one line,
exit code 2, before any large allocation."""

from __future__ import annotations

import json
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from numpy.lib import format as npy

from rasec_opt.cli import main
from rasec_opt.images import ImageError, load_image


def invoke(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err.strip()
    return code, err


def _one_line(code, err, text):
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert text in err, err


# ------------------------------------------------------------------ image files
def test_npz_renamed_npy_is_one_line(tmp_path):
    np.savez(tmp_path / "a.npz", t=np.zeros((4, 4)))
    (tmp_path / "a.npz").rename(tmp_path / "a.npy")
    with pytest.raises(ImageError, match=r"a\.npy: not a readable \.npy array"):
        load_image(tmp_path / "a.npy", "phantom.image")


def test_npy_header_shape_is_checked_whole_before_any_pixel_is_read(tmp_path):
    # (2, 2, 5e6) float64: 160 MB on disk (sparse here); the first two dimensions alone look tiny
    path = tmp_path / "deep.npy"
    with path.open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (2, 2, 5_000_000)})
        fh.truncate(fh.tell() + 8 * 2 * 2 * 5_000_000)
    tracemalloc.start()
    try:
        with pytest.raises(ImageError, match=r"shape \(2, 2, 5000000\)"):
            load_image(path, "phantom.image")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000  # refused from the header: nothing of the 160 MB was read


def test_npy_header_product_over_the_pixel_cap_is_refused(tmp_path):
    path = tmp_path / "wide.npy"
    with path.open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f4", "fortran_order": False, "shape": (5000, 4000, 1)})
    with pytest.raises(ImageError, match="expected at most"):
        load_image(path, "phantom.image")


def _png_with_chunk(path, kind: bytes, data: bytes):
    from PIL import Image

    Image.fromarray(np.full((40, 40), 128, dtype=np.uint8), "L").save(path)
    raw = path.read_bytes()
    chunk = struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    path.write_bytes(raw[:33] + chunk + raw[33:])  # after the 8-byte signature and the IHDR chunk


@pytest.mark.parametrize("kind", [b"pHYs", b"gAMA", b"cHRM"])
def test_png_with_a_corrupted_chunk_is_one_line_naming_the_file(tmp_path, kind):
    path = tmp_path / "bad.png"
    _png_with_chunk(path, kind, b"\x00")  # shorter than the chunk's fixed size
    with pytest.raises(ImageError, match=r"bad\.png: not a readable PNG"):
        load_image(path, "phantom.image")


def test_corrupted_png_phantom_on_the_command_line(tmp_path, capsys):
    _png_with_chunk(tmp_path / "bad.png", b"pHYs", b"\x00")
    (tmp_path / "p.toml").write_text('[phantom]\nimage = "bad.png"\npixel_mm = 1.25\n')
    _one_line(*invoke(["run", str(tmp_path / "p.toml"), "--probes", "2"], capsys), "bad.png: not a readable PNG")


# ------------------------------------------------------------------ arguments and result files
@pytest.mark.parametrize("argv", [
    ["run", "paper_two_rings", "--json", "a" * 5000 + ".json"],
    ["run", "paper_two_rings", "--plot", "b" * 5000],
    ["estimate", "r.csv", "--plot", "c" * 5000 + ".png"],
])
def test_a_too_long_output_name_is_one_line(argv, capsys):
    code, err = invoke(argv, capsys)
    _one_line(code, err, "File name too long")
    assert len(err) < 400  # the name is shown cut


@pytest.mark.parametrize("value", [["paper_two_rings"], None, 3])
@pytest.mark.parametrize("problem", [[], ["paper_two_rings"]])
def test_plot_pareto_with_a_mangled_problem_field_is_one_line(tmp_path, capsys, value, problem):
    row = {"problem": value, "solver": "rasec", "f1_mean": 0.5, "travel_mm_mean": 10.0}
    (tmp_path / "r.json").write_text(json.dumps([row]))
    code, err = invoke(["plot", "pareto", *problem, "--results", str(tmp_path / "r.json"),
                        "--out", str(tmp_path / "o")], capsys)
    _one_line(code, err, "row 1: problem: expected a name")
