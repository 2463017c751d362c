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


def test_a_feathered_paste_blends_the_square_in_and_none_is_the_hard_paste():
    faces = _faces(np.random.default_rng(5))
    hard = he.composites(faces, 30, seed=3)
    again = he.composites(faces, 30, seed=3, feather=0.0)
    soft = he.composites(faces, 30, seed=3, feather=0.3)
    assert len(hard) == len(again) == len(soft) > 3
    for (gh, sh, bh), (ga, _, _), (gs, ss, bs) in zip(hard, again, soft):
        np.testing.assert_array_equal(gh, ga)
        np.testing.assert_array_equal(sh, ss)
        np.testing.assert_array_equal(bh, bs)
        changed = gh != gs
        assert changed.any()
        # the small face's centre is pasted as it is; nothing outside the hard square moves
        c = np.round(ss.mean(0)).astype(int)
        assert gs[c[1], c[0]] == gh[c[1], c[0]]
    w = he.paste_weight((40, 40), (20, 20), 20, (True,) * 4, 0.3)
    assert w[20, 20] == 1 and w[0, 0] == 0 and 0 < w[20, 37] < 1
    assert (np.diff(w[20, 20:]) <= 1e-7).all()           # falls from the centre out
    cut = he.paste_weight((40, 40), (10, 20), 20, (False, True, True, True), 0.3)
    assert cut[20, 0] < 0.05 and cut[20, 10] == 1 and cut[20, 1] > cut[20, 0]
    np.testing.assert_array_equal(he.paste_weight((5, 7), (2, 2), 3, (True,) * 4, 0.0),
                                  np.ones((5, 7), np.float32))


def test_composites_from_donors_paste_the_donors_square():
    faces = _faces(np.random.default_rng(6))
    donors = [(np.full_like(g, 7.0), p, w) for g, p, w in faces]
    got = he.composites(faces, 30, seed=4, donors=donors)
    assert got
    for grey, small, big in got:
        c = np.round(small.mean(0)).astype(int)
        assert abs(grey[c[1], c[0]] - 7.0) < 0.01
