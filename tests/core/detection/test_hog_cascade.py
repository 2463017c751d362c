"""The HOG filters' cascade (core.detection.hog.cascade_responses and the proposals built on
it): the first stage and the sparse responses equal the full correlation where they are
evaluated, an anchor is left out only when every first-stage anchor next to it is below the
first stage's threshold, and the proposals' maxima are the full maxima minus exactly those."""

import numpy as np
import pytest

from conftest import SMOKE
import core.detection.hog_proposals as hog_proposals
from core.detection import hog
from core.detection.detection import DetectionConfig, load_detector
from core.detection.hog import local_maxima as _local_maxima
from core.io.images import read_image
from core.io.imageops import to_grey

K = hog.CELL // hog.STRIDE


@pytest.fixture(scope="module")
def level_features():
    """Features of a real photo's level (the HOG pyramid's first), the shipped filters."""
    det = load_detector()
    if det.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    grey = to_grey(read_image(SMOKE / "eos_lfpw" / "image_0010.png"))
    _, level = det.hog_levels(grey, DetectionConfig(proposals="hog"))[0]
    return hog.hog_features(level), det


@pytest.mark.parametrize("shape", [(31, 36), (30, 41), (19, 20)])
def test_coarse_and_sparse_responses_equal_the_full_ones(rng, shape):
    F = rng.uniform(0, 0.2, shape + (hog.BINS,)).astype(np.float32)
    W = rng.normal(0, 1, (3, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)).astype(np.float32)
    b = rng.normal(0, 1, 3)
    R = hog.responses(F, W, b)
    np.testing.assert_allclose(hog.coarse_responses(F, W, b), R[:, ::K, ::K], atol=1e-4)
    iy, ix = rng.integers(0, R.shape[1], 40), rng.integers(0, R.shape[2], 40)
    np.testing.assert_allclose(hog.responses_at(F, W, b, iy, ix), R[:, iy, ix], atol=1e-4)


@pytest.mark.parametrize("below", [0.0, 0.7, 2.0])
def test_the_cascade_leaves_out_only_anchors_whose_first_stage_is_below(level_features, below):
    F, det = level_features
    W, b = det.hog_filters_, det.hog_biases_
    full = hog.responses(F, W, b).max(0)
    first = det.hog_t_ - below
    R, complete = hog.cascade_responses(F, W, b, first)
    seen = np.isfinite(R)
    np.testing.assert_allclose(R[seen], full[seen], atol=1e-4)
    # every anchor next to (within one of) a first-stage anchor at or above `first` is
    # complete, its 3x3 neighbourhood evaluated; no other anchor is
    passed = np.zeros(full.shape, bool)
    passed[::K, ::K] = full[::K, ::K] >= first
    near = np.zeros_like(passed)
    P = np.pad(passed, 1)
    for dy in range(3):
        for dx in range(3):
            near |= P[dy:dy + full.shape[0], dx:dx + full.shape[1]]
    assert (complete == near).all()
    Pseen = np.pad(seen, 1, constant_values=True)          # no anchors beyond the map
    for dy in range(3):
        for dx in range(3):
            assert Pseen[dy:dy + full.shape[0], dx:dx + full.shape[1]][complete].all()
    # the maxima: the full ones, less exactly those with no first-stage neighbour passed
    got = set(zip(*_local_maxima(R, det.hog_t_, complete)))
    want = {(i, j) for i, j in zip(*_local_maxima(full, det.hog_t_)) if near[i, j]}
    assert got == want and want


def test_the_cascade_with_no_first_threshold_gives_the_full_proposals(level_features,
                                                                        monkeypatch):
    _, det = level_features
    grey = to_grey(read_image(SMOKE / "eos_lfpw" / "image_0010.png"))
    config = DetectionConfig(proposals="hog")
    monkeypatch.setattr(hog_proposals, "HOG_FIRST", None)
    full = det.hog_boxes(grey, config)
    monkeypatch.setattr(hog_proposals, "HOG_FIRST", np.inf)
    for a, b in zip(det.hog_boxes(grey, config), full):
        np.testing.assert_allclose(a, b, atol=1e-4)
    monkeypatch.setattr(hog_proposals, "HOG_FIRST", -np.inf)     # nothing passes
    assert len(det.hog_boxes(grey, config)[0]) == 0


def test_each_box_sends_at_most_hog_full_windows_to_the_full_svm(level_features,
                                                                 monkeypatch):
    """The full SVM scores a box's HOG_FULL windows best by the small stage, and there
    agrees with scoring every window."""
    _, det = level_features
    grey = to_grey(read_image(SMOKE / "eos_lfpw" / "image_0010.png"))
    rects, counts, _ = det.hog_boxes(grey, DetectionConfig(proposals="hog"))
    x, _, group, counts = det._rule_windows(grey, rects, counts, det.hog_rule_, 2)
    every = det.score_windows(x)
    monkeypatch.setattr(hog_proposals, "HOG_FULL", 3)
    d = det.hog_decisions(x, group, len(counts))
    kept = np.isfinite(d)
    np.testing.assert_allclose(d[kept], every[kept], atol=1e-3)   # float32 batches
    assert (np.bincount(group[kept], minlength=len(counts)) <= 3).all()
    assert not kept[~np.isfinite(every)].any()
    assert np.isfinite(every[group == group[np.argmax(every)]]).sum() > 3 and kept.any()


def test_a_box_inside_a_more_probable_one_is_left_out():
    """An eye found as a small face inside the face is dropped; a box holding a more
    probable one, or overlapping it only in part, is kept."""
    face = ((100.0, 100.0, 80.0, 80.0), 1.0, 1.0, 1.0, 0.9)
    eye = ((110.0, 120.0, 20.0, 20.0), 0.0, 1.0, 0.8, 0.3)          # inside the face
    half = ((160.0, 100.0, 40.0, 40.0), 0.0, 1.0, 0.8, 0.3)         # half inside
    head = ((60.0, 60.0, 160.0, 160.0), 0.0, 1.0, 0.8, 0.2)         # holds the face
    assert hog_proposals._outside_better([eye, face, half, head]) == [face, half, head]
    weak_face = face[:4] + (0.1,)
    assert hog_proposals._outside_better([eye, weak_face]) == [eye, weak_face]
