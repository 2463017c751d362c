"""The lone-face stage's training (``core.training.hog_lone``): the face-free crop is
bench/detection.py's; the random boxes are seeded; the examples are labelled by the face they
hold and the gate, the face's own surroundings left out."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from core.detection.detection import Detection
from core.training import hog_lone

BENCH = Path(__file__).resolve().parents[3] / "bench" / "detection.py"


def _points(rng, centre, side):
    return np.asarray(centre) + rng.uniform(-side / 2, side / 2, (68, 2))


def test_the_face_free_crop_is_the_benchs(monkeypatch):
    pytest.importorskip("cv2")
    monkeypatch.syspath_prepend(str(BENCH.parent))
    spec = importlib.util.spec_from_file_location("bench_detection_for_test", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rng = np.random.default_rng(20)
    for shape, centre, side in (((300, 400), (300, 150), 60), ((200, 90), (45, 120), 40),
                                ((120, 120), (60, 60), 80)):
        grey = rng.uniform(0, 255, shape).astype(np.float32)
        p68 = _points(rng, centre, side)
        ours, theirs = hog_lone.face_free(grey, p68), bench.face_free_crop(grey, p68)
        assert (ours is None) == (theirs is None)
        if ours is not None:
            np.testing.assert_array_equal(ours, theirs)
    assert hog_lone.face_free(np.zeros((120, 120), np.float32),
                              _points(rng, (60, 60), 80)) is None


def test_the_random_boxes_are_seeded_and_inside():
    rng = np.random.default_rng(1)
    pictures = [rng.uniform(0, 255, (80, 120)).astype(np.float32) for _ in range(2)]
    a = hog_lone.random_boxes(pictures, np.random.default_rng(5), per=3)
    b = hog_lone.random_boxes(pictures, np.random.default_rng(5), per=3)
    c = hog_lone.random_boxes(pictures, np.random.default_rng(6), per=3)
    assert a.shape[0] == 2 * 2 * 3            # and each mirrored
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0


def test_the_examples_are_labelled_by_the_face_and_the_gate():
    # a fake detector: a face box holding the corners, a weak box on the face (off the
    # negatives: its centre within half a side of the face's), a weak lone box far away
    face = Detection((40.0, 40.0, 60.0, 60.0), 0.45, 0.3)
    on_face = Detection((55.0, 50.0, 30.0, 30.0), 0.2, -0.5)
    far = Detection((200.0, 60.0, 40.0, 40.0), 0.2, -0.5)
    strong_far = Detection((200.0, 140.0, 40.0, 40.0), 0.99, 1.5)   # decision >= the gate's

    class Fake:
        def detect(self, grey, config):
            return [strong_far, face, on_face, far]

    grey = np.random.default_rng(2).uniform(0, 255, (200, 300)).astype(np.float32)
    corners = np.array([[55.0, 60], [65, 60], [75, 60], [85, 60], [60, 85], [80, 85]])
    X, y, counts = hog_lone.lone_rows(Fake(), [(grey, corners, (40.0, 40.0, 60.0))])
    assert counts == (1, 1)
    assert y.tolist() == [1, 0, 1, 0]           # face, far; then the same mirrored
    X2, y2, counts2 = hog_lone.lone_rows(Fake(), [(grey, None, None)])   # a face-free picture
    assert counts2 == (0, 3)                     # every judged box a negative
