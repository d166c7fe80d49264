"""Image phantoms: exact resampling, the shipped problems, bad images refused naming the key."""

from __future__ import annotations

import numpy as np
import pytest

from rasec_opt import load_problem, run_episode
from rasec_opt.problem import ProblemError, problem_from_dict


def _problem(tmp_path, array, name="img.npy", **phantom):
    path = tmp_path / name
    if name.endswith(".npy"):
        np.save(path, array)
    else:
        from PIL import Image

        Image.fromarray(array).save(path)
    toml = tmp_path / "p.toml"
    keys = {"image": name, "pixel_mm": 0.4, **phantom}
    body = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in keys.items())
    toml.write_text(f"[workspace]\nsize_mm = [20, 12]\nspacing_mm = 1.0\n[phantom]\n{body}\n")
    return load_problem(toml)


def test_resampling_is_exact_for_a_linear_field(tmp_path):
    # pixel centres at x = -10.2 + 0.4 (c + 1/2): the image overshoots the patch by half a pixel a side
    ny, nx = 31, 51
    xc = -10.2 + 0.4 * (np.arange(nx) + 0.5)
    yc = 6.2 - 0.4 * (np.arange(ny) + 0.5)          # row 0 = top
    X, Y = np.meshgrid(xc, yc)
    t = 0.5 + 0.02 * X - 0.03 * Y
    p = _problem(tmp_path, t, softness_inside=3.0, softness_outside=1.0, origin_mm=[-10.2, -6.2])
    G = p.grid
    np.testing.assert_allclose(p.grid_softness, 1.0 + 2.0 * (0.5 + 0.02 * G[:, 0] - 0.03 * G[:, 1]), atol=1e-12)
    d = 0.02 * G[:, 0] - 0.03 * G[:, 1]
    away = np.abs(d) > 1e-9  # points exactly on the level set may round either way
    assert away.sum() > 200 and np.array_equal(p.truth_mask[away], d[away] > 0)


def test_pixels_on_grid_points_are_read_as_they_are(tmp_path):
    rng = np.random.default_rng(0)
    t = (rng.random((13, 21)) > 0.5).astype(np.uint8) * 255        # 1 mm pixels centred on the grid points
    path = tmp_path / "g.png"
    from PIL import Image

    Image.fromarray(t).save(path)
    p = problem_from_dict({"workspace": {"size_mm": [20, 12]},
                           "phantom": {"image": str(path), "pixel_mm": 1.0}})
    assert np.array_equal(p.truth_mask.reshape(13, 21), t[::-1] == 255)


def test_shipped_image_problems_run():
    for name in ("oval", "c_groove"):
        p = load_problem(name)
        assert 0.05 < p.truth_mask.mean() < 0.5
        r = run_episode(p, "lattice", seed=0, n_probes=30)
        assert r.final["f1"] > 0.3


@pytest.mark.parametrize("make, key", [
    (lambda: np.full((30, 50), np.nan), "phantom.image: .* NaN"),
    (lambda: np.zeros((30, 50, 3)), "phantom.image: .*one channel"),
    (lambda: np.zeros((40, 50)), "phantom.pixel_mm: the image"),
    (lambda: np.zeros((20, 30)), "phantom.pixel_mm: the image"),
    (lambda: np.full((30, 50), 2.0), r"phantom.image: .* fractions in \[0, 1\]"),
])
def test_bad_arrays_are_refused_naming_the_key(tmp_path, make, key):
    with pytest.raises(ProblemError, match=key):
        _problem(tmp_path, make())


def test_bad_pngs_and_keys_are_refused(tmp_path):
    rgb = np.zeros((30, 50, 3), dtype=np.uint8)
    rgb[..., 0] = 200
    with pytest.raises(ProblemError, match="phantom.image: .* colour"):
        _problem(tmp_path, rgb, name="c.png")
    grey_rgb = np.repeat(np.full((30, 50, 1), 255, dtype=np.uint8), 3, axis=2)
    assert _problem(tmp_path, grey_rgb, name="g.png").truth_mask.all()
    with pytest.raises(ProblemError, match="phantom.image: .*no such file"):
        problem_from_dict({"phantom": {"image": "nope.png", "pixel_mm": 1.0}})
    with pytest.raises(ProblemError, match="phantom.pixel_mm: only with image"):
        problem_from_dict({"phantom": {"pixel_mm": 1.0, "regions": [{"center_mm": [0, 0], "size_mm": [5, 5]}]}})


@pytest.mark.parametrize("name", ["big.png", "big.npy"])
def test_an_image_with_too_many_pixels_is_refused_before_it_is_decoded(tmp_path, monkeypatch, name):
    from rasec_opt import images

    monkeypatch.setattr(images, "MAX_IMAGE_PIXELS", 1000)
    with pytest.raises(ProblemError, match=r"phantom.image: .* 50 x 30 pixels; expected at most 1000"):
        _problem(tmp_path, np.zeros((30, 50), dtype=np.uint8 if name.endswith(".png") else float), name=name)


def test_a_decompression_bomb_is_one_line(tmp_path, monkeypatch):
    from PIL import Image

    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)  # Pillow refuses > 2x this at open
    with pytest.raises(ProblemError, match=r"phantom.image: .* more than 200 pixels") as ei:
        _problem(tmp_path, np.zeros((30, 50), dtype=np.uint8), name="bomb.png")
    assert "\n" not in str(ei.value)


def test_png_data_of_another_format_is_refused(tmp_path):
    from PIL import Image

    Image.new("L", (50, 30)).save(tmp_path / "j.png", format="JPEG")
    (tmp_path / "p.toml").write_text('[workspace]\nsize_mm = [20, 12]\n[phantom]\nimage = "j.png"\npixel_mm = 0.4\n')
    with pytest.raises(ProblemError, match=r"phantom.image: .*j.png: expected a PNG file, got JPEG data"):
        load_problem(tmp_path / "p.toml")


def test_an_image_path_that_is_no_file_says_what_it_is(tmp_path):
    """A folder or a FIFO as the image said "no such file"; neither is opened."""
    import os

    (tmp_path / "d.npy").mkdir()
    os.mkfifo(tmp_path / "f.png")
    for name, what in [("d.npy", "is a folder"), ("f.png", r"not a regular file \(a FIFO, device or socket\)")]:
        with pytest.raises(ProblemError, match=f"phantom.image: .*{name}: {what}; expected a .png or .npy file"):
            problem_from_dict({"phantom": {"image": str(tmp_path / name), "pixel_mm": 1.0}})
