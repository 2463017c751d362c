"""The composite pictures of ``core.training.hog_evaluation --composites`` (a second face pasted
small close beside a face): seeded, the small face at the drawn share of the big face's size
and distance from it, inside the picture, the big face's corners uncovered; and their summary
counts the small face, the big face and the boxes holding neither."""

import numpy as np

from core.detection.detection import Detection
from core.training import hog_evaluation as he
from core.training.detector_common import CORNERS
from core.training.hog_detector import face_box

from hog_toy_faces import toy_faces


def _faces(rng, n=4):
    return toy_faces(rng, n, shape=(240, 260), features=False)


def test_composites_are_seeded_and_put_the_small_face_where_drawn():
    faces = _faces(np.random.default_rng(5))
    a = he.composites(faces, 40, seed=3)
    b = he.composites(faces, 40, seed=3)
    assert len(a) > 5 and len(a) == len(b)
    for (ga, sa, ba), (gb, sb, bb) in zip(a, b):
        np.testing.assert_array_equal(ga, gb)
        np.testing.assert_array_equal(sa, sb)
    extent = [np.ptp(np.asarray(p)[CORNERS], 0).max() for _, p, _ in faces]
    sides = [face_box(w)[2] for _, _, w in faces]
    assert np.allclose(np.array(extent) / np.array(sides), extent[0] / sides[0])
    for grey, small, big in a:
        H, W = grey.shape
        assert (small >= 0).all() and (small[:, 0] < W).all() and (small[:, 1] < H).all()
        share = np.ptp(small, 0).max() / np.ptp(big, 0).max()
        assert 0.4 - 0.02 <= share <= 0.75 + 0.02
        # the corners' centres: 0.6-1.0 big face sides apart (the box centre 0.1 sides lower)
        side = np.ptp(big, 0).max() * sides[0] / extent[0]
        gap = abs(small.mean(0)[0] - big.mean(0)[0]) / side
        assert 0.6 - 0.05 <= gap <= 1.0 + 0.05


def test_the_summary_counts_each_face_and_the_boxes_on_neither():
    small = np.array([[10, 10], [20, 10], [12, 10], [18, 10], [12, 20], [18, 20.0]])
    big = small * 4 + 100
    pictures = [(np.zeros((300, 300), np.float32), small, big)] * 2

    class Fake:
        def detect(self, grey, config):
            return [Detection((90.0, 90.0, 100.0, 100.0), 0.9, 1.0),     # the big face
                    Detection((5.0, 5.0, 20.0, 20.0), 0.3, -0.2),        # the small face
                    Detection((200.0, 0.0, 30.0, 30.0), 0.15, -0.5)]     # neither
    f = he.composite_summary(Fake(), pictures, he.DetectionConfig(proposals="hog"))
    assert f["0.1"] == {"small_found": 1.0, "big_found": 1.0, "wrong_per_picture": 1.0}
    assert f["0.2"] == {"small_found": 1.0, "big_found": 1.0, "wrong_per_picture": 0.0}
    assert f["0.5"] == {"small_found": 0.0, "big_found": 1.0, "wrong_per_picture": 0.0}
