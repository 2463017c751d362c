"""The whole-face heatmap network (core.landmarks.heatmap): its numpy forward against a slow
reference on random weights, the soft-argmax's frame, the box filter, the mirror symmetry, the
config's and the weights file's checks; with a trained file (core/weights or
LIKENESS_HEATMAP_DIR) also a synthetic render's points."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from core.errors import InvalidInput, InvalidModelFile, MissingModelFile, UnsupportedVersion
from core.io.storage import WEIGHTS_DIR, save_weights
from heatmap_weights import CHANNELS, UP, meta, random_arrays
from core.landmarks.heatmap import (CROP, INPUT, HeatmapConfig, HeatmapModel, downsampled,
                                    forward, load_heatmap_model, locate_heatmap, normalised,
                                    soft_argmax)

@pytest.fixture
def weights_dir(tmp_path):
    save_weights("heatmap", random_arrays(), meta(), tmp_path)
    load_heatmap_model.cache_clear()
    return tmp_path


def slow_conv(x, w, b, relu=True):
    """Slow reference: x (C, H, W) float64, w (O, C, k, k), zero padding (k - 1) / 2, by the
    sum over the kernel's offsets of shifted inputs (no im2col)."""
    c, h, wd = x.shape
    k = w.shape[-1]
    r = k // 2
    p = np.zeros((c, h + 2 * r, wd + 2 * r))
    p[:, r:r + h, r:r + wd] = x
    out = np.zeros((len(w), h, wd)) + np.asarray(b, np.float64)[:, None, None]
    for dy in range(k):
        for dx in range(k):
            out += np.einsum("oc,chw->ohw", w[:, :, dy, dx].astype(np.float64),
                             p[:, dy:dy + h, dx:dx + wd])
    return np.maximum(out, 0) if relu else out


def slow_forward(a, channels, up, image):
    x = image[None].astype(np.float64)
    skips = []
    for i in range(len(channels)):
        x = slow_conv(slow_conv(x, a[f"enc{i}a_weight"], a[f"enc{i}a_bias"]),
                      a[f"enc{i}b_weight"], a[f"enc{i}b_bias"])
        if i < len(channels) - 1:
            skips.append(x)
            c, h, w = x.shape
            pooled = np.full((c, h // 2, w // 2), -np.inf)
            for dy in (0, 1):
                for dx in (0, 1):
                    pooled = np.maximum(pooled, x[:, dy::2, dx::2])
            x = pooled
    for j in range(up):
        c, h, w = x.shape
        big = np.zeros((c, 2 * h, 2 * w))
        for i in range(2 * h):
            for k in range(2 * w):
                big[:, i, k] = x[:, i // 2, k // 2]
        x = slow_conv(np.concatenate([big, skips.pop()]), a[f"dec{j}_weight"], a[f"dec{j}_bias"])
    return slow_conv(x, a["head_weight"], a["head_bias"], relu=False)


def test_forward_equals_a_slow_reference_on_random_weights(weights_dir):
    model = load_heatmap_model(str(weights_dir))
    a = random_arrays()
    x = np.random.default_rng(1).normal(size=(2, INPUT, INPUT)).astype(np.float32)
    got = forward(model, x)
    assert got.shape == (2, 68, INPUT // 2, INPUT // 2) == (2, 68, model.heat, model.heat)
    for i in range(2):
        want = slow_forward(a, CHANNELS, UP, x[i])
        assert np.allclose(got[i], want, rtol=1e-4, atol=1e-3 * np.abs(want).max())


def test_soft_argmax_of_a_peak_is_its_cell_centre_and_flips_with_the_crop():
    logits = np.full((1, 2, 40, 40), -50.0)
    logits[0, 0, 10, 30] = 50.0                 # row 10, column 30
    logits[0, 1, 0, 0] = 50.0
    pts, spread = soft_argmax(logits)
    cell = CROP / 40
    assert np.allclose(pts[0, 0], [(30.5) * cell - 0.5, (10.5) * cell - 0.5])
    assert np.allclose(pts[0, 1], [0.5 * cell - 0.5] * 2) and np.all(spread < 1e-6)
    flipped, _ = soft_argmax(logits[..., ::-1])
    assert np.allclose(flipped[0, :, 0], CROP - 1 - pts[0, :, 0])
    flat, s = soft_argmax(np.zeros((1, 1, 40, 40)))  # uniform: the crop's centre
    assert np.allclose(flat, (CROP - 1) / 2) and s[0, 0] > 50


def test_the_box_filter_keeps_the_mean_and_flips_with_the_crop():
    g = np.random.default_rng(2).uniform(0, 255, (CROP, CROP))
    d = downsampled(g)
    assert d.shape == (1, INPUT, INPUT) and np.isclose(d.mean(), g.mean(), rtol=1e-5)
    assert np.allclose(downsampled(g[:, ::-1]), d[:, :, ::-1], atol=1e-3)
    assert np.allclose(downsampled(np.full((CROP, CROP), 7.0)), 7.0)


def test_with_the_mirror_read_the_points_are_mirror_symmetric(weights_dir):
    from core.landmarks.points import IBUG68_MIRROR
    model = load_heatmap_model(str(weights_dir))
    g = np.random.default_rng(3).uniform(0, 255, (CROP, CROP)).astype(np.float32)
    a = locate_heatmap(g, model).points
    b = locate_heatmap(np.ascontiguousarray(g[:, ::-1]), model).points
    back = b[list(IBUG68_MIRROR)].copy()
    back[:, 0] = CROP - 1 - back[:, 0]
    assert np.allclose(a, back, atol=1e-6)
    one = locate_heatmap(g, model, mirror=False).points
    assert not np.allclose(one, a, atol=1e-3)      # the mirror read changes them
    with pytest.raises(InvalidInput, match="200x200"):
        locate_heatmap(g[:100], model)


def test_a_bad_weights_file_is_refused_with_a_clear_error(tmp_path):
    load_heatmap_model.cache_clear()
    with pytest.raises(MissingModelFile, match="core.training.heatmap"):
        load_heatmap_model(str(tmp_path / "none"))
    a = random_arrays()
    a["dec1_weight"] = a["dec1_weight"][:, :-1]             # one input channel short
    save_weights("heatmap", a, meta(), tmp_path / "shapes")
    with pytest.raises(InvalidModelFile, match="Rebuild it with `python -m core.training.heatmap`"):
        load_heatmap_model(str(tmp_path / "shapes"))
    del a["dec1_weight"]
    save_weights("heatmap", a, meta(), tmp_path / "missing")
    with pytest.raises(InvalidModelFile, match="does not hold the network"):
        load_heatmap_model(str(tmp_path / "missing"))
    save_weights("heatmap", random_arrays(), meta(side=84), tmp_path / "input")
    with pytest.raises(InvalidModelFile):                   # 84 does not halve three times
        load_heatmap_model(str(tmp_path / "input"))
    m = meta(side=96)
    m["network"]["heat"] = 40                               # 96 px gives 48 cells
    save_weights("heatmap", random_arrays(), m, tmp_path / "heat")
    with pytest.raises(InvalidModelFile):
        load_heatmap_model(str(tmp_path / "heat"))
    save_weights("heatmap", random_arrays(), {**meta(), "format_version": 9}, tmp_path / "v9")
    with pytest.raises(UnsupportedVersion, match="versions \\[1\\]"):
        load_heatmap_model(str(tmp_path / "v9"))
    save_weights("heatmap", random_arrays(), meta(), tmp_path / "damaged")
    npz = tmp_path / "damaged" / "heatmap.npz"
    npz.write_bytes(npz.read_bytes()[:-10])
    with pytest.raises(InvalidModelFile, match="checksum"):
        load_heatmap_model(str(tmp_path / "damaged"))


def test_config_checks_its_fields():
    assert HeatmapConfig().enabled is False          # an option, off by default
    with pytest.raises(InvalidInput):
        HeatmapConfig(blend=1.5)
    with pytest.raises(InvalidInput):
        HeatmapConfig(points=6)
    with pytest.raises(InvalidInput):
        HeatmapConfig(enabled=1)
    assert HeatmapConfig().window == 0               # the whole map by default
    for bad in (1, 4, -3, 5.0, True):
        with pytest.raises(InvalidInput, match="window"):
            HeatmapConfig(window=bad)
    assert HeatmapConfig(window=7).window == 7


#: Session 23's code (commit 54b56ed) on the random file of ``heatmap_weights`` at 80 px, a
#: seeded random crop: the seven named points and their spreads (crop px), with
#: OMP_NUM_THREADS=1 (other thread counts sum the float32 products in another order: 4e-4 px).
SESSION23_POINTS = [[134.71962295390628, 55.753785034702645], [88.47695037409706, 22.015999831779492],
                    [70.42404681501114, 54.57916310649172], [83.1552939587421, 61.380212738771704],
                    [77.06769653386337, 60.08882292668965], [96.6265757139904, 26.654098946488624],
                    [86.20845720899094, 65.05449360481425]]
SESSION23_SPREAD = [41.23863252804054, 3.4455710933238866, 1.9007347017052725, 24.791302583270678,
                    2.5791286513244223, 19.986120053096872, 4.557891706952132]


def test_an_80_px_file_reads_as_session_23s_code_read_it(tmp_path):
    """The input side is the file's (``network.input``); an 80 px file, or one whose json
    names no input, gives the points session 23's code gave (80 px a module constant)."""
    named = [36, 39, 42, 45, 48, 54, 30]
    g = np.random.default_rng(7).uniform(0, 255, (CROP, CROP)).astype(np.float32)
    m = meta()
    del m["network"]["input"]
    for d, mt in (("with", meta()), ("without", m)):
        save_weights("heatmap", random_arrays(), mt, tmp_path / d)
        load_heatmap_model.cache_clear()
        model = load_heatmap_model(str(tmp_path / d))
        assert (model.input_side, model.heat) == (80, 40)
        r = locate_heatmap(g, model)
        assert np.allclose(r.points[named], SESSION23_POINTS, rtol=0, atol=1e-3)
        assert np.allclose(r.spread[named], SESSION23_SPREAD, rtol=0, atol=1e-3)


def test_a_112_px_file_reads_its_input_at_112_px(tmp_path):
    save_weights("heatmap", random_arrays(), meta(side=112), tmp_path)
    load_heatmap_model.cache_clear()
    model = load_heatmap_model(str(tmp_path))
    assert (model.input_side, model.heat) == (112, 56)
    x = np.random.default_rng(8).normal(size=(1, 112, 112)).astype(np.float32)
    got = forward(model, x)
    want = slow_forward(random_arrays(), CHANNELS, UP, x[0])
    assert got.shape == (1, 68, 56, 56)
    assert np.allclose(got[0], want, rtol=1e-4, atol=1e-3 * np.abs(want).max())
    g = np.random.default_rng(9).uniform(0, 255, (CROP, CROP)).astype(np.float32)
    want_pts, _ = soft_argmax(forward(model, normalised(downsampled(g, 112))))
    assert np.allclose(locate_heatmap(g, model, mirror=False).points, want_pts[0])


def test_the_local_read_is_the_soft_argmax_over_the_window_around_the_peak():
    """A hand-made heatmap: a peak at row 10, column 30 with a shoulder beside it, and a
    lower, wide bump far away that pulls the whole-map read off; the local read (W x W
    cells about the highest cell) keeps only the peak's neighbourhood, cut at the map's edge."""
    h = w = 40
    cell = CROP / w
    z = np.full((1, 2, h, w), -20.0)
    z[0, 0, 10, 30] = 5.0
    z[0, 0, 10, 31] = 4.0                          # the shoulder, inside a 3x3 window
    z[0, 0, 30:36, 2:8] = 2.0                      # 36 cells of a far bump
    z[0, 1, 0, 1] = 5.0                            # a peak at the map's top edge
    z[0, 1, 1, 1] = 5.0
    whole, _ = soft_argmax(z)
    local, spread = soft_argmax(z, window=3)
    centre = lambda v: (v + 0.5) * cell - 0.5      # noqa: E731
    e = np.exp([5.0, 4.0]) / np.exp([5.0, 4.0]).sum()
    assert np.allclose(local[0, 0], [e[0] * centre(30) + e[1] * centre(31), centre(10)])
    assert np.allclose(spread[0, 0], np.sqrt(e[0] * e[1]) * cell)
    assert whole[0, 0, 1] > centre(10) + 20       # the far bump pulls the whole-map read down
    assert np.allclose(local[0, 1], [centre(1), (centre(0) + centre(1)) / 2])  # cut at the edge
    wide, _ = soft_argmax(z, window=79)           # a window as big as the map: the whole map
    assert np.allclose(wide, whole)
    assert np.allclose(soft_argmax(z, window=0)[0], whole)


def test_refined_by_heatmap_moves_the_named_points_by_the_blend(weights_dir):
    from dataclasses import replace
    from core.detection.crop import crop_square
    from core.landmarks.heatmap import refined_by_heatmap
    from core.landmarks.descent import DescentResult
    from core.landmarks.locating import CornerResult
    rng = np.random.default_rng(4)
    image = rng.integers(0, 255, (300, 300, 3)).astype(np.uint8)
    crop = crop_square(image, np.array([150.0, 150.0]), 250.0)
    positions = rng.uniform(50, 150, (51, 2))
    found = CornerResult(positions[:7], crop.to_original(positions[:7]), None, None, None,
                         DescentResult(positions, [positions]), None)
    model = load_heatmap_model(str(weights_dir))
    from core.io.imageops import to_grey
    heat = locate_heatmap(to_grey(crop.image), model).points
    from core.landmarks.points import POINTS
    none = refined_by_heatmap(crop, found, model, HeatmapConfig(enabled=True, blend=0.0))
    assert np.allclose(none.descent.positions, positions)
    half = refined_by_heatmap(crop, found, model, HeatmapConfig(enabled=True, blend=0.5))
    assert np.allclose(half.points, (positions[:7] + heat[list(POINTS[:7])]) / 2)
    assert np.allclose(half.descent.positions[7:], positions[7:])
    assert np.allclose(half.points_original, crop.to_original(half.points))
    assert half.timings[-1][0] == "heatmap"
    inner = refined_by_heatmap(crop, found, model, HeatmapConfig(enabled=True, blend=1.0,
                                                                 points=51))
    assert np.allclose(inner.descent.positions, heat[list(POINTS)])


def trained_dir():
    d = os.environ.get("LIKENESS_HEATMAP_DIR") or str(WEIGHTS_DIR)
    return d if (Path(d) / "heatmap.npz").is_file() else None


@pytest.mark.skipif(trained_dir() is None, reason="no trained heatmap.npz (core/weights or "
                                                  "LIKENESS_HEATMAP_DIR)")
def test_a_trained_file_finds_a_synthetic_renders_corners():
    """Three renders of a seed no training used, framed as the last pass frames a face: the
    trained network's six corners within a few crop px of the model's projected landmark
    vertices; and its stored PyTorch outputs reproduced."""
    from core.io.imageops import to_grey
    from core.io.storage import load_weights
    from core.fitting.synthesis import colour_model_or_standin
    from core.model.morphable_model import load_model
    from core.training.cnn import IBUG_SEVEN, frame_face
    from core.training.synthetic_crops import SyntheticCropConfig, render_face
    load_heatmap_model.cache_clear()
    model = load_heatmap_model(trained_dir())
    a, _ = load_weights("heatmap", {1}, trained_dir())
    named = [36, 39, 42, 45, 48, 54, 30]
    got = forward(model, a["check_inputs"])[:, named]
    assert np.allclose(got, a["check_outputs"], atol=1e-3 * np.abs(a["check_outputs"]).max())
    face, colour = load_model(), None
    colour = colour_model_or_standin(face)
    config = SyntheticCropConfig(side_light=0.0, photo_background=0.0)
    errors = []
    for i in range(3):
        r = render_face(face, colour, np.random.default_rng([1000, i]), config)
        crop = frame_face(r.image, r.points68, np.random.default_rng(i))
        truth = crop.from_original(r.points68[IBUG_SEVEN[:6]])
        found = locate_heatmap(to_grey(crop.image), model).points[IBUG_SEVEN[:6]]
        errors.append(np.linalg.norm(found - truth, axis=1).mean())
    assert np.mean(errors) < 5.0 and max(errors) < 8.0, errors


def test_the_descent_started_from_the_stages_own_corners_is_the_stages_descent():
    """``started_by_heatmap`` (HeatmapConfig.start) with the six corners the paper stages gave
    the descent reproduces the descent (no mirror); with the mirror, the crop flipped with its
    start flipped gives the flipped points."""
    from dataclasses import replace
    from core.detection.crop import crop_square
    from core.landmarks.locating import (CornerConfig, load_corner_models, locate_corners,
                                         started_by_heatmap)
    from core.landmarks.points import POINTS, POINTS_MIRROR
    models = load_corner_models()
    rng = np.random.default_rng(5)
    image = rng.integers(0, 255, (260, 260, 3)).astype(np.uint8)
    crop = crop_square(image, np.array([130.0, 130.0]), 220.0)
    config = CornerConfig(mirror=False)
    found = locate_corners(crop, config, models)
    heat = np.full((68, 2), np.nan)
    heat[list(POINTS[:6])] = found.configuration.positions
    again = started_by_heatmap(crop, found, heat, config, models)
    assert np.allclose(again.descent.positions, found.descent.positions)
    assert np.allclose(again.points_original, crop.to_original(again.points))
    mirrored = CornerConfig(mirror=True)
    heat = np.full((68, 2), np.nan)
    heat[list(POINTS[:6])] = found.descent.positions[:6] + rng.normal(0, 2, (6, 2))
    a = started_by_heatmap(crop, found, heat, mirrored, models)
    flipped = replace(crop, image=np.ascontiguousarray(crop.image[:, ::-1]))
    heat_f = heat[list(range(68))].copy()
    six = heat[list(POINTS[:6])][[3, 2, 1, 0, 5, 4]]
    six[:, 0] = CROP - 1 - six[:, 0]
    heat_f[list(POINTS[:6])] = six
    b = started_by_heatmap(flipped, found, heat_f, mirrored, models)
    back = b.descent.positions[list(POINTS_MIRROR)].copy()
    back[:, 0] = CROP - 1 - back[:, 0]
    assert np.allclose(a.descent.positions, back, atol=1e-6)
    assert not np.allclose(a.descent.positions, found.descent.positions)


def test_the_start_option_runs_in_the_pipeline(weights_dir):
    from dataclasses import replace
    from core.detection.crop import crop_square
    from core.io.imageops import to_grey
    from core.landmarks.locating import (CornerConfig, load_corner_models, locate_in_image,
                                         refined_by_cnn, started_by_heatmap)
    models = load_corner_models()
    rng = np.random.default_rng(6)
    image = rng.integers(0, 255, (260, 260, 3)).astype(np.uint8)
    crop = crop_square(image, np.array([130.0, 130.0]), 220.0)
    heat = HeatmapConfig(enabled=True, start=True, weights_dir=str(weights_dir))
    config = CornerConfig(heatmap=heat)
    again, found = locate_in_image(image, crop, config, models)
    plain_crop, plain = locate_in_image(image, crop, replace(config, heatmap=HeatmapConfig()),
                                        models)
    assert np.allclose(again.image, plain_crop.image)      # the same last crop
    assert "heatmap" in dict(found.timings)
    from core.landmarks.locating import locate_corners
    first = locate_corners(again, config, models)
    points = locate_heatmap(to_grey(again.image), load_heatmap_model(str(weights_dir))).points
    want = refined_by_cnn(again, started_by_heatmap(again, first, points, config, models),
                          config.cnn)
    assert np.allclose(found.points, want.points)
    assert not np.allclose(found.points, plain.points)
    with pytest.raises(InvalidInput):
        HeatmapConfig(start=1)
