"""The context stage's trainer (``core.training.hog_context``): which of the HOG path's boxes
become positives and negatives, the decoys' moved annotation, the placed negatives on the
head, and a seeded, reproducible fit."""

import numpy as np
import pytest

from core.detection import hog
from core.detection.detection import Detection
from core.training import hog_context as hc
from core.training.detector_common import CORNERS
from core.training.hog_detector import face_box

from hog_toy_faces import toy_faces

FACE = np.array([[110, 110], [130, 110], [114, 110], [126, 110], [114, 130], [126, 130.0]])


class Fake:
    """A detector that returns the same boxes for every picture."""

    def __init__(self, found):
        self.found = found

    def detect(self, grey, config):
        return list(self.found)


def _found():
    return [Detection((90.0, 90.0, 60.0, 60.0), 0.95, 1.0),       # holds FACE: a positive
            Detection((155.0, 100.0, 25.0, 25.0), 0.3, -0.4),      # beside it: a negative
            Detection((155.0, 100.0, 25.0, 25.0), 0.3, 0.7),       # decision above the gate
            Detection((10.0, 10.0, 25.0, 25.0), 0.2, -0.4)]        # too far away


def test_search_rows_take_the_face_and_the_gated_boxes_beside_it():
    grey = np.random.default_rng(1).uniform(0, 255, (240, 260)).astype(np.float32)
    X, y, counts = hc.search_rows(Fake(_found()), [(grey, FACE, [])])
    assert counts == (1, 1)
    assert X.shape == (4, len(hc.SIDES), hog.TEMPLATE, hog.TEMPLATE, hog.BINS)
    assert y.tolist() == [1, 0, 1, 0]                      # as they are, then mirrored
    assert not np.allclose(X[0], X[2])                     # the mirror is another picture
    # a decoy's box is a negative; a box on a face not to find is neither
    X, y, counts = hc.search_rows(Fake(_found()), [(grey, FACE, [])], decoy=True)
    assert counts == (0, 1)
    X, y, counts = hc.search_rows(Fake(_found()[:2]), [(grey, None, [FACE + [50, 0]])])
    assert counts == (0, 1)                                # nothing holds the moved face
    X, y, counts = hc.search_rows(Fake(_found()[:2]), [(grey, None, [FACE])])
    assert counts == (0, 1)                                # the big box holds FACE: not taken


def test_decoy_donors_move_the_annotation_off_the_face():
    rng = np.random.default_rng(2)
    faces = toy_faces(rng, 30, shape=(200, 220))
    donors = hc.decoy_donors(faces, np.random.default_rng(3))
    for (g, p, w), (g2, p2, w2) in zip(faces, donors):
        assert g2 is g
        side = face_box(w)[2]
        shift = (p2 - p)[CORNERS]
        assert np.allclose(shift, shift[0])
        assert 0.8 * side - 1e-6 <= np.hypot(*shift[0]) <= 1.4 * side + 1e-6
        np.testing.assert_allclose(w2[:2] - w[:2], shift[0])
    again = hc.decoy_donors(faces, np.random.default_rng(3))
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(donors, again))


def test_placed_negatives_are_seeded():
    faces = toy_faces(np.random.default_rng(4), 3, shape=(200, 220))
    a = hc.placed_negatives(faces, np.random.default_rng(5), per_face=6)
    b = hc.placed_negatives(faces, np.random.default_rng(5), per_face=6)
    assert len(a) == 2 * 3 * 6
    np.testing.assert_array_equal(a, b)


def test_the_fit_is_reproducible():
    pytest.importorskip("sklearn")
    rng = np.random.default_rng(6)
    X = rng.uniform(0, 0.2, (80, 2, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)).astype(np.float32)
    y = (X[:, 0, 0, 0, 0] > 0.1).astype(np.int8)
    w1, b1, _ = hc.fit_context(X, y, 1.0)
    w2, b2, m = hc.fit_context(X, y, 1.0)
    np.testing.assert_array_equal(w1, w2)
    assert b1 == b2 and w1.shape == X.shape[1:]
    assert (m.predict(X.reshape(80, -1)) == y).mean() > 0.8


def test_the_detectors_training_searches_without_the_context_stage(monkeypatch):
    """train_hog (the detector's HOG stage) runs its searches with the context stage off,
    whatever its run-time default, and puts the default back: the context stage is trained
    on the detector's boxes afterwards, so the detector must not depend on it."""
    from core.detection import hog_proposals
    from core.training import hog_detector
    seen = []

    def filters(*args, **kwargs):
        seen.append(hog_proposals.HOG_CONTEXT)
        return None, None, 1, 2

    def calibrate(*args, **kwargs):
        seen.append(hog_proposals.HOG_CONTEXT)
        return {}, {}
    monkeypatch.setattr(hog_detector, "train_filters", filters)
    monkeypatch.setattr(hog_detector, "mean_filters", lambda runs: (None, None))
    monkeypatch.setattr(hog_detector, "calibrate", calibrate)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", True)
    hog_detector.train_hog([], [], {})
    assert seen == [None, None]
    assert hog_proposals.HOG_CONTEXT is True
