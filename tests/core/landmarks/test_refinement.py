"""SVM refinement (paper, Sec. 2.3): numpy decision equals scikit-learn's SVC, the blob rule,
and the placement of the 31x31 window."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.landmarks.refinement import (REFERENCE, WINDOW, ClassifierModel, RefinementConfig, blob_mask,
                             refine_corners, window_patches)
from core.training.corner_models import CornerClassifier


def test_numpy_decision_equals_sklearn_svc(rng):
    x = rng.normal(size=(300, WINDOW * WINDOW)).astype(np.float32)
    labels = (x[:, :10].sum(1) + 0.3 * rng.normal(size=300) > 0).astype(int)
    est = CornerClassifier(components=16, C=2.0).fit(x[:200], labels[:200])
    model = est.model(REFERENCE[0])
    z = (x[200:] - est.mean_) @ est.basis_.T
    np.testing.assert_allclose(model.decision_function(x[200:]),
                               est.svc_.decision_function(z), rtol=1e-4, atol=1e-4)


def test_numpy_decision_equals_sklearn_svc_on_raw_inputs(rng):
    # With an identity basis the SVM is exactly sklearn's SVC on the windows themselves.
    from sklearn.svm import SVC
    x = rng.normal(size=(120, 8))
    y = (x[:, 0] * x[:, 1] > 0).astype(int)
    svc = SVC(C=3.0, gamma=0.2).fit(x[:80], y[:80])
    m = ClassifierModel(np.zeros(8, np.float32), np.eye(8, dtype=np.float32),
                        svc.support_vectors_.astype(np.float32),
                        svc.dual_coef_.ravel().astype(np.float32), float(svc.intercept_[0]),
                        0.2, (8, 15))
    np.testing.assert_allclose(m.decision_function(x[80:]), svc.decision_function(x[80:]),
                               rtol=1e-4, atol=1e-4)


def test_blob_keeps_pixels_above_zero_when_enough():
    s = -np.ones((19, 19))
    s[2:8, 3:9] = 0.5                                          # 36 positive pixels
    mask, t = blob_mask(s)
    assert t == 0 and mask.sum() == 36 and mask[2:8, 3:9].all()


def test_blob_lowers_the_threshold_until_r_pixels():
    s = -np.arange(19 * 19, dtype=float).reshape(19, 19) / 100  # all <= 0, distinct
    s[0, 0] = 1.0
    mask, t = blob_mask(s, 0.0, 25)
    assert mask.sum() == 25 and t < 0
    assert mask.ravel()[:25].all()                              # the 25 highest


def test_window_reference_point_placement():
    grey = np.zeros((200, 200), np.float32)
    grey[100, 60] = 255
    for ref in ((8, 15), (22, 15)):
        p = window_patches(grey, [60], [100], ref).reshape(WINDOW, WINDOW)
        r, c = np.unravel_index(np.argmax(p), p.shape)
        assert (c, r) == ref


def test_refine_corners_searches_around_the_estimates(rng):
    x = rng.normal(size=(60, WINDOW * WINDOW)).astype(np.float32)
    clf = CornerClassifier(components=4).fit(x, (np.arange(60) % 2))
    models = {c: clf.model(REFERENCE[c]) for c in (0, 1, 4)}
    grey = rng.uniform(0, 255, (200, 200))
    est = np.array([[60, 80], [85, 80], [115, 80], [140, 80], [75, 140], [125, 140]], float)
    res = refine_corners(grey, est, models, RefinementConfig())
    assert res.scores.shape == (6, 19, 19)
    assert (res.blobs.sum((1, 2)) >= 25).all()
    np.testing.assert_array_equal(res.origins, est - 9)
    pts, scores = res.blob_points(2)
    assert (np.abs(pts - est[2]).max(1) <= 9).all() and len(scores) == len(pts)
    with pytest.raises(InvalidInput):
        refine_corners(grey, est[:5], models)
