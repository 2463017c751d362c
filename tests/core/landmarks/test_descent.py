"""The supervised descent steps of the face's points: descriptor pieces on hand-made images,
the ridge solve against scikit-learn, the start prior, a synthetic round trip, and the shipped
steps on real faces."""

import numpy as np
import pytest

from core.landmarks.descent import (BINS, POINTS, DescentConfig, _cell_means, _orientation_channels,
                          descend, descriptors)
from core.errors import InvalidInput
from core.landmarks.points import IBUG68, NAMES, OUTLINE
from core.training.descent import (AUGMENT, DescentSteps, augment, displace,
                                   fit_outline_prior, fit_prior, fit_ridge, side_light)


def test_orientation_channels_split_the_gradient_magnitude():
    x = np.arange(40, dtype=np.float32)
    ramp = np.tile(3.0 * x, (30, 1))                 # d/dx = 3, d/dy = 0: angle 0
    ch = _orientation_channels(ramp)
    assert ch.shape == (30, 40, BINS)
    np.testing.assert_allclose(ch.sum(axis=-1), 3.0, atol=1e-5)
    np.testing.assert_allclose(ch[..., 0], 3.0, atol=1e-5)
    diag = np.add.outer(np.arange(30.0), np.arange(40.0)).astype(np.float32)  # angle pi/4
    ch = _orientation_channels(diag)[5:-5, 5:-5]
    np.testing.assert_allclose(ch[..., 2], np.sqrt(2), atol=1e-4)   # bin 2 = pi/4 exactly
    assert np.abs(np.delete(ch, 2, axis=-1)).max() < 1e-4


def test_cell_means_equal_a_brute_force_box_mean():
    rng = np.random.default_rng(0)
    img = rng.random((23, 31, 2)).astype(np.float32)
    for cell in (4, 5):
        got = _cell_means(img, cell)
        for y, x in ((0, 0), (11, 17), (22, 30), (3, 29)):
            y0, x0 = max(y - cell // 2, 0), max(x - cell // 2, 0)
            block = img[y0:y - cell // 2 + cell, x0:x - cell // 2 + cell]
            np.testing.assert_allclose(got[y, x], block.sum(axis=(0, 1)) / cell ** 2, rtol=1e-4)


def test_descriptors_move_with_the_image():
    rng = np.random.default_rng(1)
    img = rng.random((200, 200)).astype(np.float32) * 255
    shapes = 70 + rng.random((3, 6, 2)) * 60
    shifted = np.roll(img, (7, -5), axis=(0, 1))
    a = descriptors(img, shapes, 12)
    b = descriptors(shifted, shapes + [-5, 7], 12)
    assert a.shape == (3, 6 * (2 * 4 * 4 * BINS + 2))
    np.testing.assert_allclose(a, b, atol=1e-4)
    appearance = a.reshape(3, 6, -1)[..., :-2].reshape(3, 6, 2, -1)     # point, scale, cells
    np.testing.assert_allclose(np.linalg.norm(appearance, axis=-1), 1.0, atol=2e-3)


def test_augmented_points_stay_on_what_they_marked():
    """Bright dots at the points: after augment (geometry only, then with the photometric
    changes too) the brightest pixel near each moved point is within a pixel of it."""
    rng = np.random.default_rng(3)
    pts = np.array([[[60.0, 80.0], [140.0, 70.0], [100.0, 150.0]]] * 4)
    grey = np.full((4, 200, 200), 40, np.uint8)
    yy, xx = np.mgrid[:200, :200]
    for p in pts[0]:
        grey[:, (yy - p[1]) ** 2 + (xx - p[0]) ** 2 <= 4] = 250
    still = dict(AUGMENT, gamma=0.0, gain=0.0, offset=0.0, side=0.0, sharpened=0.0,
                 blurred=0.0, noise=0.0)
    for settings in (still, AUGMENT):
        out, moved = augment(grey, pts, rng, settings)
        assert out.shape == grey.shape and out.dtype == np.uint8
        assert not np.allclose(moved, pts)                 # it did move them
        for g, ps in zip(out, moved):
            for x, y in ps:
                x0, y0 = int(round(x)) - 6, int(round(y)) - 6
                win = g[y0:y0 + 13, x0:x0 + 13].astype(float)
                wy, wx = np.mgrid[:13, :13]
                w = np.clip(win - np.median(g), 0, None)
                centre = np.array([(w * wx).sum(), (w * wy).sum()]) / w.sum() + [x0, y0]
                assert np.linalg.norm(centre - [x, y]) < 1.0


def test_fit_ridge_equals_scikit_learn():
    from sklearn.linear_model import Ridge
    rng = np.random.default_rng(2)
    x = rng.normal(size=(300, 20))
    y = x @ rng.normal(size=(20, 3)) + 5 + rng.normal(0, 0.1, (300, 3))
    ref = Ridge(alpha=0.01 * 300).fit(x, y)
    for chunk in (4096, 7):                  # one block, and sums over uneven blocks
        w, b = fit_ridge(x, y, 0.01, chunk=chunk)
        np.testing.assert_allclose(w, ref.coef_.T, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(b, ref.intercept_, rtol=1e-8)


def test_points_are_the_seven_names_then_the_other_inner_points():
    assert POINTS[:7] == tuple(IBUG68[n] for n in NAMES)
    assert sorted(POINTS) == list(range(17, 68))


def test_prior_starts_the_other_points_at_their_conditional_mean():
    """Other points that are an exact linear function of the six corners (plus a constant)
    are recovered exactly from new corners; the corners themselves are passed through."""
    rng = np.random.default_rng(6)
    corners = rng.normal(100, 5, (500, 6, 2))
    mix = rng.normal(0, 0.3, (12, 8))
    others = (corners.reshape(500, 12) @ mix + 40).reshape(500, 4, 2)
    prior = fit_prior(np.concatenate([corners, others], axis=1))
    new = rng.normal(100, 5, (3, 6, 2))
    start = prior.start(new)
    assert start.shape == (3, 10, 2)
    np.testing.assert_array_equal(start[:, :6], new)
    np.testing.assert_allclose(start[:, 6:], (new.reshape(3, 12) @ mix + 40).reshape(3, 4, 2),
                               atol=1e-6)
    np.testing.assert_allclose(prior.start(new[0]), start[0])      # one face, no batch axis


def _spots(corners, rng):
    """A 200x200 grey crop with a dark Gaussian spot at each of the six corners."""
    yy, xx = np.mgrid[:200, :200]
    img = np.full((200, 200), 200.0) + rng.normal(0, 3, (200, 200))
    for x, y in corners:
        img -= 120 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 3.0 ** 2))
    return img.astype(np.float32)


def test_learned_steps_find_synthetic_corners():
    """Round trip: spots drawn at known corners; steps trained on displaced copies bring
    displaced starts on new images much closer (SDM, core/descent.py)."""
    rng = np.random.default_rng(3)
    mean = np.array([[60, 80], [88, 80], [112, 80], [140, 80], [75, 150], [125, 150]], float)

    def draw(n):
        corners = mean + rng.normal(0, 4, (n, 6, 2))
        return np.array([_spots(c, rng) for c in corners]), corners

    grey, corners = draw(120)
    steps = DescentSteps(cells=(12, 8), copies=3).fit(grey, corners)
    model = steps.model()
    test_grey, test_corners = draw(20)
    start = displace(test_corners, 1, rng)[:, 0]
    end = np.array([descend(g, s, model).positions for g, s in zip(test_grey, start)])
    before = np.linalg.norm(start - test_corners, axis=-1).mean()
    after = np.linalg.norm(end - test_corners, axis=-1).mean()
    assert after < 0.5 * before, (before, after)
    same = descend(test_grey[0], start[0], model, DescentConfig(steps=0))
    np.testing.assert_array_equal(same.positions, start[0])
    assert same.path.shape == (1, 6, 2)
    once = descend(test_grey[0], start[0], model, DescentConfig(repeat_last=0))
    assert once.path.shape == (3, 6, 2)
    twice = descend(test_grey[0], start[0], model, DescentConfig(repeat_last=1))
    assert twice.path.shape == (4, 6, 2)                 # the last step taken again
    np.testing.assert_array_equal(twice.path[:3], once.path)
    again = twice.path[2] + (descriptors(test_grey[0], twice.path[2][None], 8)[0]
                             @ model.weights[1] + model.offsets[1]).reshape(-1, 2)
    np.testing.assert_allclose(twice.positions, again, atol=1e-4)
    with pytest.raises(InvalidInput, match="repeat_last"):
        DescentConfig(repeat_last=-1)


def test_steps_from_the_prior_start_find_a_point_the_corners_do_not_fix():
    """A seventh spot that moves independently of the six: its start (the conditional mean)
    is off by its own scatter, and steps trained from such starts (``prior``) bring it
    closer, as the shipped model does for the nose tip."""
    rng = np.random.default_rng(5)
    mean = np.array([[60, 80], [88, 80], [112, 80], [140, 80], [75, 150], [125, 150],
                     [100, 115]], float)

    def draw(n):
        pts = mean + rng.normal(0, 4, (n, 7, 2))
        return np.array([_spots(c, rng) for c in pts]), pts

    grey, pts = draw(150)
    prior = fit_prior(pts)
    model = DescentSteps(cells=(16, 8), copies=3, prior=prior).fit(grey, pts).model()
    test_grey, test_pts = draw(20)
    start = prior.start(test_pts[:, :6])
    end = np.array([descend(g, s, model).positions for g, s in zip(test_grey, start)])
    before = np.linalg.norm(start[:, 6] - test_pts[:, 6], axis=-1).mean()
    after = np.linalg.norm(end[:, 6] - test_pts[:, 6], axis=-1).mean()
    assert after < 0.6 * before, (before, after)


def test_shipped_steps_improve_displaced_corners_on_validation_faces():
    from core.landmarks.locating import load_corner_models
    from core.training.convention import CONVENTION, to_model_convention
    from core.training.corner_data import FACES68_OFFSET, build_crops, square_points
    from core.training.datasets import data_dir, faces68, person_split
    model = load_corner_models().descent      # committed: a missing file fails, not skips
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    _, val = person_split(faces68())
    records = val[::25]
    grey, _, squares = build_crops(records, offset=FACES68_OFFSET, tag="test_descent")
    # Held-out people, the annotation in the convention the steps were trained in, and then
    # in the one the shipped points follow (the correction moves them there).
    p68 = square_points(np.array([r.points68 for r in records]) + FACES68_OFFSET, squares)
    found68 = to_model_convention(p68) if model.convention == CONVENTION else p68
    points, truth = p68[:, list(POINTS)], p68[:, list(POINTS)][:, :6]
    start = displace(truth, 1, np.random.default_rng(4))[:, 0]
    runs = [model.run(g.astype(np.float32), s) for g, s in zip(grey, start)]
    end = np.array([r.positions for r in runs])
    assert end.shape == (len(grey), len(POINTS), 2)
    before = np.linalg.norm(start - truth, axis=-1).mean()
    after = np.linalg.norm(end[:, :6] - found68[:, list(POINTS)][:, :6], axis=-1).mean()
    assert after < 0.75 * before, (before, after)
    # The nose tip, which starts at the prior's conditional mean, ends nearer the annotation.
    nose_start = model.prior.start(start)[:, 6]
    nose = found68[:, POINTS[6]]
    assert (np.linalg.norm(end[:, 6] - nose, axis=-1).mean()
            < 0.75 * np.linalg.norm(nose_start - points[:, 6], axis=-1).mean())
    if model.outline_steps is not None:
        # The outline ends nearer its annotation than it starts (its conditional mean given
        # the inner points the descent found; most of what is known of the jaw line is in
        # that start, the steps add a little), and within 8 px of it on average.
        outline = p68[:, list(OUTLINE)]
        got = np.array([r.outline for r in runs])
        assert got.shape == (len(grey), len(OUTLINE), 2)
        ostart = model.outline_prior.start(np.array([r.path[-1] for r in runs]))
        err = np.linalg.norm(got - outline, axis=-1).mean()
        assert err < 0.97 * np.linalg.norm(ostart - outline, axis=-1).mean()
        assert err < 8.0


def _zero_arrays(ibug=POINTS, outline=OUTLINE):
    n, q = len(POINTS), len(OUTLINE)
    arrays = {"cells": np.array([8]), "ibug": np.array(ibug),
              "weights": np.zeros((1, n * (2 * 4 * 4 * BINS + 2), 2 * n), np.float16),
              "offsets": np.zeros((1, 2 * n), np.float32), "prior_mean": np.zeros((n, 2)),
              "prior_gain": np.zeros((2 * (n - 6), 12))}
    if outline is not None:
        arrays.update(outline_cells=np.array([8]), outline_ibug=np.array(outline),
                      outline_weights=np.zeros((1, q * (2 * 4 * 4 * BINS + 2), 2 * q),
                                               np.float16),
                      outline_offsets=np.zeros((1, 2 * q), np.float32),
                      outline_mean=np.full((q, 2), 100.0), outline_gain=np.zeros((2 * q, 2 * n)))
    return arrays


def test_weights_for_other_points_are_refused(tmp_path):
    from core.landmarks.descent import WEIGHTS_NAME, WEIGHTS_VERSION, load_descent_model
    from core.errors import InvalidModelFile
    from core.io.storage import save_weights
    n = len(POINTS)
    meta = {"format_version": WEIGHTS_VERSION, "data": "none", "command": "test", "metrics": {},
            "convention": "ibug68-300w"}
    save_weights(WEIGHTS_NAME, _zero_arrays(POINTS[::-1]), meta, tmp_path)
    with pytest.raises(InvalidModelFile, match="other points"):
        load_descent_model(tmp_path)
    save_weights(WEIGHTS_NAME, _zero_arrays(outline=OUTLINE[::-1]), meta, tmp_path)
    with pytest.raises(InvalidModelFile, match="outline"):
        load_descent_model(tmp_path)
    save_weights(WEIGHTS_NAME, _zero_arrays(), meta, tmp_path)
    loaded = load_descent_model(tmp_path)
    assert loaded.steps.weights.shape[-1] == 2 * n
    assert loaded.convention == "ibug68-300w"


def test_version_2_weights_are_read_without_an_outline(tmp_path):
    """Every format version written is read: version 2 (inner points only, faces68's own
    convention) gives results without an outline; version 3 with one (17, 2)."""
    from core.landmarks.descent import WEIGHTS_NAME, load_descent_model
    from core.io.storage import save_weights
    meta = {"format_version": 2, "data": "none", "command": "test", "metrics": {}}
    save_weights(WEIGHTS_NAME, _zero_arrays(outline=None), meta, tmp_path)
    old = load_descent_model(tmp_path)
    assert old.outline_steps is None and old.convention == "faces68"
    grey = np.zeros((200, 200), np.float32)
    corners = np.array([[60, 80], [88, 80], [112, 80], [140, 80], [75, 150], [125, 150]], float)
    assert old.run(grey, corners).outline is None
    save_weights(WEIGHTS_NAME, _zero_arrays(), dict(meta, format_version=3), tmp_path)
    new = load_descent_model(tmp_path).run(grey, corners)
    assert new.positions.shape == (len(POINTS), 2)
    np.testing.assert_allclose(new.outline, 100.0)          # zero steps from its mean
    # A convention correction moves the found inner points (here the nose tip, 5% of the
    # 80 px eye distance up the face) and nothing else; with the steps off it is not applied.
    correction = np.zeros((len(POINTS), 2))
    correction[6] = (0.0, 0.05)
    save_weights(WEIGHTS_NAME, dict(_zero_arrays(), convention_correction=correction),
                 dict(meta, format_version=3), tmp_path)
    corrected = load_descent_model(tmp_path)
    moved = corrected.run(grey, corners)
    np.testing.assert_allclose(moved.positions[6] - new.positions[6], [0.0, -4.0], atol=1e-9)
    np.testing.assert_array_equal(np.delete(moved.positions, 6, 0),
                                  np.delete(new.positions, 6, 0))
    np.testing.assert_array_equal(moved.outline, new.outline)
    off = corrected.run(grey, corners, DescentConfig(steps=0))
    np.testing.assert_array_equal(off.positions, off.path[0])


def test_outline_prior_recovers_a_linear_outline():
    """An outline that is an exact linear function of the inner points (plus a constant)
    is recovered from new inner points (the prior's ridge is tiny against the scatter)."""
    rng = np.random.default_rng(8)
    inner = rng.normal(100, 5, (2000, 10, 2))
    mix = rng.normal(0, 0.2, (20, 6))
    outline = (inner.reshape(2000, 20) @ mix - 30).reshape(2000, 3, 2)
    prior = fit_outline_prior(inner, outline, ridge=1e-9)
    new = rng.normal(100, 5, (4, 10, 2))
    np.testing.assert_allclose(prior.start(new), (new.reshape(4, 20) @ mix - 30).reshape(4, 3, 2),
                               atol=1e-4)
    assert prior.start(new[0]).shape == (3, 2)


def test_side_light_darkens_one_side_across_a_sharp_edge():
    rng = np.random.default_rng(9)
    settings = dict(AUGMENT, side_angle=0.0, side_place=0.0, side_edge=(3.0, 3.0),
                    side_depth=(0.6, 0.6))
    for _ in range(4):
        s = side_light((200, 200), rng, settings)
        assert s.dtype == np.float32 and s.max() <= 1.0 and s.min() > 0.35
        left, right = s[:, :80].mean(), s[:, 120:].mean()
        assert abs(left - right) > 0.55                   # one side lit, one in shadow
        assert min(left, right) == pytest.approx(0.4, abs=0.01)
        np.testing.assert_allclose(s[:, 120:].std(), 0, atol=1e-3)   # flat away from the edge


def test_outline_steps_find_a_synthetic_jaw_line():
    """Round trip for the outline: spots at six inner points and at four outline points that
    move on their own; outline steps trained from the conditional mean given displaced inner
    points (as ``core.training.descent.train`` makes them) bring the outline closer on new
    images, run through FaceDescent as the pipeline runs it."""
    from core.landmarks.descent import FaceDescent
    rng = np.random.default_rng(10)
    inner_mean = np.array([[60, 80], [88, 80], [112, 80], [140, 80], [75, 150], [125, 150]],
                          float)
    jaw_mean = np.array([[35, 120], [60, 170], [140, 170], [165, 120]], float)

    def draw(n):
        inner = inner_mean + rng.normal(0, 3, (n, 6, 2))
        jaw = jaw_mean + rng.normal(0, 5, (n, 4, 2))
        return (np.array([_spots(np.concatenate([a, b]), rng) for a, b in zip(inner, jaw)]),
                inner, jaw)

    grey, inner, jaw = draw(150)
    prior = fit_prior(inner)
    oprior = fit_outline_prior(inner, jaw)
    steps = DescentSteps(cells=(16, 8), copies=2, prior=prior).fit(grey, inner).model()
    starts = oprior.start(displace(inner, 3, rng))
    osteps = DescentSteps(cells=(16, 8)).fit(grey, jaw, starts=starts).model()
    stage = FaceDescent(steps, prior, osteps, oprior, "test")
    tg, ti, tj = draw(20)
    found = [stage.run(g, c) for g, c in zip(tg, ti)]
    before = np.linalg.norm(oprior.start(ti) - tj, axis=-1).mean()
    after = np.linalg.norm(np.array([f.outline for f in found]) - tj, axis=-1).mean()
    assert after < 0.6 * before, (before, after)
    assert found[0].positions.shape == (6, 2) and found[0].outline.shape == (4, 2)



def test_shipped_weights_name_their_convention_and_carry_the_outline():
    """The committed descent says which convention its points follow (the model's) and which
    points core.training.convention moved; it was trained on the annotation moved to that
    convention (no correction at run time), and it locates the outline."""
    import json
    from core.io.storage import WEIGHTS_DIR
    from core.landmarks.descent import load_descent_model
    from core.training.convention import APPLIED, CONVENTION, FACES68_FROM_IBUG
    meta = json.loads((WEIGHTS_DIR / "descent.json").read_text())
    assert meta["convention"] == CONVENTION
    assert meta["convention_applied_ibug"] == list(APPLIED)
    model = load_descent_model()
    assert model.convention == CONVENTION
    assert model.correction is None and "--keep-inner" not in meta["command"]
    np.testing.assert_allclose(meta["convention_offsets"], np.round(FACES68_FROM_IBUG, 5))
    assert model.outline_steps is not None and len(model.outline_prior.mean) == len(OUTLINE)


def test_version_4_int8_weights_read_back_as_the_float_steps(tmp_path):
    """Version 4 stores each step's weights as int8 with one scale per feature row
    (core.training.descent.quantised); read back they lie within half a step of the scale of
    the float weights, a zero row stays zero, the row's largest weight is exact, and a scale
    that does not fit the weights is refused."""
    from core.errors import InvalidModelFile
    from core.landmarks.descent import WEIGHTS_NAME, dequantised, load_descent_model
    from core.io.storage import save_weights
    from core.training.descent import quantised
    rng = np.random.default_rng(3)
    arrays = _zero_arrays()
    w = rng.normal(0, 1e-3, arrays["weights"].shape).astype(np.float32)
    w[0, 5] = 0.0
    w[0, 7, 3] = 0.05                                    # one large weight in a row
    del arrays["weights"]
    arrays.update(quantised(w))
    assert arrays["weights"].dtype == np.int8 and arrays["weights_scale"].shape == w.shape[:2]
    back = dequantised(arrays, "weights")
    step = arrays["weights_scale"][..., None]
    assert np.all(np.abs(back - w) <= 0.5 * step + 1e-9)
    assert np.all(back[0, 5] == 0) and back[0, 7, 3] == pytest.approx(0.05, rel=1e-6)
    meta = {"format_version": 4, "data": "none", "command": "test", "metrics": {},
            "convention": "ibug68-300w"}
    save_weights(WEIGHTS_NAME, arrays, meta, tmp_path)
    model = load_descent_model(tmp_path)
    np.testing.assert_allclose(model.steps.weights, back)
    arrays["weights_scale"] = arrays["weights_scale"][:, :-1]
    save_weights(WEIGHTS_NAME, arrays, meta, tmp_path)
    with pytest.raises(InvalidModelFile, match="scale"):
        load_descent_model(tmp_path)
