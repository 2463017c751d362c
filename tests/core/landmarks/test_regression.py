"""Corner regression (paper, Sec. 2.2): numpy prediction equals scikit-learn, and the vote."""

import numpy as np
import pytest
from sklearn.kernel_ridge import KernelRidge

from core.errors import InvalidInput
from core.landmarks.points import CORNERS
from core.landmarks.regression import (RegressionConfig, downscale, predict_windows, rbf,
                                       regress_corners, vote, window_offsets, windows)
from core.training.corner_models import RegressorArrays


def smooth_faces(rng, n):
    """n random smooth 200x200 'images' and six corner targets that depend on them."""
    base = rng.normal(size=(n, 20, 20)).repeat(10, 1).repeat(10, 2)
    grey = 128 + 40 * base
    corners = 100 + 10 * base[:, 50:110:10, 60].reshape(n, 6, 1) + rng.normal(size=(n, 6, 2))
    return grey.astype(np.float32), corners


def test_numpy_prediction_equals_sklearn_kernel_ridge(rng):
    grey, corners = smooth_faces(rng, 40)
    est = RegressorArrays(gamma=0.02, ridge=0.5, window=9, scale=0.1).fit(grey[:30], corners[:30])
    model = est.model()
    pred = np.array([predict_windows(model, g) for g in grey[30:]])        # (10, 144, 6, 2)
    small = downscale(grey, 20)
    x = windows(small, window_offsets(20, 9), 9)
    y = corners[:30].reshape(30, -1)
    for w in (0, 77, 143):
        ref = KernelRidge(alpha=0.5, kernel="rbf", gamma=0.02).fit(x[w, :30], y - y.mean(0))
        np.testing.assert_allclose(est.dual_coef_[w], ref.dual_coef_, rtol=1e-4, atol=1e-4)
        expect = ref.predict(x[w, 30:]) + y.mean(0)
        np.testing.assert_allclose(pred[:, w].reshape(10, -1), expect, atol=1e-3)


def test_downscale_averages_areas():
    img = np.arange(200 * 200, dtype=np.float32).reshape(200, 200)
    small = downscale(img, 20)
    assert small.shape == (20, 20)
    np.testing.assert_allclose(small[0, 0], img[:10, :10].mean(), rtol=1e-5)
    np.testing.assert_allclose(downscale(img, 30).mean(), img.mean(), rtol=1e-4)


def test_windows_are_normalised_and_cover_the_grid():
    offsets = window_offsets(20, 9)
    assert offsets.tolist() == list(range(12))
    w = windows(np.random.default_rng(1).uniform(0, 255, (3, 20, 20)), offsets, 9)
    assert w.shape == (144, 3, 81)
    np.testing.assert_allclose(w.mean(-1), 0, atol=1e-5)
    np.testing.assert_allclose(w.std(-1), 1, atol=1e-4)


def test_vote_takes_the_fullest_bin(rng):
    scattered = rng.uniform(0, 200, (134, 2))
    cluster = np.array([[50.2, 60.1]] * 6 + [[50.4, 59.8]] * 4)
    pos, count = vote(np.vstack([scattered, cluster]))
    assert count >= 10
    np.testing.assert_allclose(pos, [50.28, 59.98], atol=0.05)


def test_vote_breaks_ties_by_neighbourhood():
    # Two bins of 3 votes: the one with neighbours wins.
    votes = np.array([[10, 10]] * 3 + [[80, 80]] * 3 + [[81, 80], [80, 81]], float)
    pos, count = vote(votes)
    assert count == 3
    np.testing.assert_allclose(pos, [80, 80])


def test_regress_corners_checks_the_crop(rng):
    grey, corners = smooth_faces(rng, 12)
    model = RegressorArrays(gamma=0.02, ridge=0.5).fit(grey, corners).model()
    res = regress_corners(grey[0], model)
    assert res.positions.shape == (len(CORNERS), 2) and res.predictions.shape == (144, 6, 2)
    med = regress_corners(grey[0], model, RegressionConfig(vote="median"))
    np.testing.assert_allclose(med.positions, np.median(res.predictions, 0))
    with pytest.raises(InvalidInput):
        regress_corners(grey[0][:100], model)


def plain_predict_windows(model, grey):
    """The prediction as it was before kernel_terms: cut and normalise every training window
    ((144, N, k*k) float32), then the same kernel and dual coefficients."""
    train = windows(model.images, model.offsets, model.window)
    train_sq = np.einsum("wnd,wnd->wn", train, train)
    x = windows(downscale(grey, model.small_size), model.offsets, model.window)[:, 0]
    dot = np.einsum("wnd,wd->wn", train, x)
    k = rbf(train_sq, np.einsum("wd,wd->w", x, x)[:, None], dot, model.gamma)
    out = np.einsum("wn,wno->wo", k, model.dual_coef.astype(np.float32)) + model.target_mean
    return out.reshape(144, len(CORNERS), 2)


def test_kernel_terms_are_the_windows_statistics(rng):
    grey, corners = smooth_faces(rng, 20)
    grey[3, 40:120, 30:150] = 255                                # flat windows: sd under the floor
    model = RegressorArrays(gamma=0.02, ridge=0.5, window=7, scale=0.1).fit(grey, corners).model()
    images, mean, scale, sq = model.kernel_terms
    view = np.lib.stride_tricks.sliding_window_view(model.images.astype(np.float64), (7, 7),
                                                    axis=(1, 2))
    raw = view[:, model.offsets][:, :, model.offsets].reshape(20, 144, 49).transpose(1, 0, 2)
    centred = raw - model.images.astype(np.float64).mean(axis=(1, 2))[None, :, None]
    assert (raw.std(-1) < 1).any() and (raw.std(-1) > 1).any()
    np.testing.assert_allclose(mean, centred.mean(-1), atol=1e-4)
    np.testing.assert_allclose(scale, 1 / np.maximum(raw.std(-1), 1), rtol=1e-5)
    plain = windows(model.images, model.offsets, model.window)
    np.testing.assert_allclose(sq, np.einsum("wnd,wnd->wn", plain, plain), rtol=1e-5, atol=1e-5)
    pixels = images.reshape(20, -1)[:, model.window_pixels]          # (N, 144, 49)
    np.testing.assert_allclose(pixels.transpose(1, 0, 2), centred, atol=1e-4)


def test_prediction_from_the_images_equals_the_plain_windows_on_random_crops(rng):
    grey, corners = smooth_faces(rng, 40)
    model = RegressorArrays(gamma=0.02, ridge=0.5, window=7, scale=0.1).fit(grey[:30],
                                                                           corners[:30]).model()
    occluded = grey[30].copy()
    occluded[20:100, 10:190] = 255
    crops = [*grey[30:34], rng.uniform(0, 255, (200, 200)), np.full((200, 200), 77.0), occluded]
    for crop in crops:
        np.testing.assert_allclose(predict_windows(model, crop), plain_predict_windows(model, crop),
                                   atol=1e-3)


def test_prediction_from_the_images_equals_the_plain_windows_on_real_crops():
    # The shipped regressors (2400 training crops) on faces68 training people's crops, one
    # with an eye covered; their own float32 rounding is ~0.006 px (float64 windows against
    # float32), so 0.01 px is rounding and a wrong window, offset or floor is pixels.
    from core.landmarks.locating import load_corner_models
    from core.detection.crop import crop_square
    from core.io.imageops import to_grey
    from core.io.images import read_image
    from core.training.corner_data import cover_eye, reference_square
    from core.training.datasets import data_dir, faces68, person_split
    from core.landmarks.points import NAMES
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    model = load_corner_models().regression
    train, _ = person_split(faces68())
    for n, rec in enumerate(train[::400][:3]):
        truth = np.array([rec.points[p] for p in NAMES[:6]])
        crop = crop_square(read_image(rec.image), *reference_square(truth))
        grey = to_grey(crop.image)
        if n == 2:
            grey = cover_eye(grey, crop.from_original(truth), 0)
        np.testing.assert_allclose(predict_windows(model, grey), plain_predict_windows(model, grey),
                                   atol=0.01)
