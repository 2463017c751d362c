"""The lone-face stage's training (``core.training.hog_lone``): the face-free crop is
away from the face; the random boxes are seeded; the examples are labelled by the face they
hold and the gate, the face's own surroundings left out."""

import numpy as np

from core.detection.detection import Detection
from core.training import hog_lone


def _points(rng, centre, side):
    return np.asarray(centre) + rng.uniform(-side / 2, side / 2, (68, 2))


def test_the_face_free_crop_lies_away_from_the_face():
    # The crop is the largest of the four rectangles beside the grown face box (left, right,
    # above, below); it holds none of the face's pixels; below 40 px a side there is none.
    rng = np.random.default_rng(20)
    for shape, centre, side in (((300, 400), (300, 150), 60), ((200, 90), (45, 120), 40)):
        grey = np.zeros(shape, np.float32)
        p68 = _points(rng, centre, side)
        x0, y0 = np.floor(p68.min(0)).astype(int)
        x1, y1 = np.ceil(p68.max(0)).astype(int)
        grey[y0:y1 + 1, x0:x1 + 1] = 255                  # the face's box, marked
        crop = hog_lone.face_free(grey, p68)
        assert crop is not None and min(crop.shape) >= 40 and crop.max() == 0
        colour = np.repeat(grey[..., None], 3, axis=2)    # a colour photo: the same rectangle
        np.testing.assert_array_equal(hog_lone.face_free(colour, p68)[..., 0], crop)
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
