"""Work the HOG path reuses (issue 19, session 26): the first stage's responses handed to
hog.cascade_responses, a Pyramid's hog_cache between two searches of the same image, and the
numpy turned copy; each gives what the work done afresh gives, bit for bit."""

import numpy as np

from conftest import SMOKE
from core.detection import hog
from core.detection.detection import DetectionConfig, _turned
from core.detection.proposals import Pyramid
from core.io.images import read_image
from core.io.imageops import to_grey


def _grey():
    return to_grey(read_image(SMOKE / "eos_lfpw" / "image_0010.png"))


def test_cascade_with_given_coarse_responses_is_the_cascade(rng):
    F = rng.uniform(0, 0.2, (40, 47, hog.BINS)).astype(np.float32)
    W = rng.normal(0, 1, (3, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)).astype(np.float32)
    b = rng.normal(0, 1, 3)
    coarse = hog.coarse_responses(F, W, b).max(0)
    for first in (-1.0, 0.5, 3.0):
        R, complete = hog.cascade_responses(F, W, b, first)
        R2, complete2 = hog.cascade_responses(F, W, b, first, coarse)
        assert np.array_equal(R, R2) and np.array_equal(complete, complete2)


def test_a_cached_pyramid_gives_the_boxes_of_a_fresh_one(det):
    grey = _grey()
    config = DetectionConfig(proposals="hog")
    pyramid = Pyramid(grey)
    pyramid.hog_cache = {}
    for below in (0.0, 0.08, 0.0):          # the second look's lower threshold, and back
        look = DetectionConfig(proposals="hog", hog_below=below)
        fresh = det.hog_boxes(grey, look)
        cached = det.hog_boxes(grey, look, pyramid)
        assert all(np.array_equal(a, b) for a, b in zip(fresh, cached))
    assert any(k[0] == "maps" for k in pyramid.hog_cache)
    cached, fresh = det.hog_scored(grey, config, pyramid), det.hog_scored(grey, config)
    assert len(cached) == len(fresh) > 0
    for a, b in zip(cached, fresh):
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_the_numpy_turned_copy_samples_as_every_px_would():
    from core.io.imageops import bilinear_sample
    grey = _grey()[:90, :70]
    h, w = grey.shape
    for angle in (-30.0, 25.0):
        canvas, to_original = _turned(grey, angle, True)
        ch, cw = canvas.shape
        u, v = np.meshgrid(np.arange(cw, dtype=np.float64), np.arange(ch, dtype=np.float64))
        p = to_original(np.stack([u.ravel(), v.ravel()], 1))
        inside = (p[:, 0] >= 0) & (p[:, 0] <= w - 1) & (p[:, 1] >= 0) & (p[:, 1] <= h - 1)
        every = np.where(inside, bilinear_sample(np.asarray(grey, np.float32), p[:, 0], p[:, 1]),
                         128.0).reshape(ch, cw)
        assert canvas.dtype == every.dtype and np.array_equal(canvas, every)


def test_a_large_photo_s_copies_are_made_reduced_and_their_faces_map_back(det, monkeypatch):
    import cv2
    from core.detection.proposals import box_overlap
    # the HOG stage's copies are reduced by the power of two its first level samples from:
    # none at 1080 px (the bench's 1080p pictures and every calibration photo), 2 at 1600 px
    assert det.copies_reduction(0.06 * 1080) == 1
    assert det.copies_reduction(0.06 * 1600) == 2 and det.copies_reduction(0.06 * 3000) == 4
    grey = _grey()                                      # 1280x1024, one frontal face
    big = cv2.resize(grey, (2000, 1600), interpolation=cv2.INTER_LINEAR)
    config = DetectionConfig(proposals="hog", roll_angles=(-30.0,), mirror=True)
    upright = det.detect(big, DetectionConfig(proposals="hog", roll_angles=(), mirror=False))
    assert upright and upright[0].score >= 0.9
    seen = []
    search = type(det)._search
    monkeypatch.setattr(type(det), "_search", lambda self, g, c, f: (
        seen.append((g.shape, c.min_face)), search(self, g, c, f))[1])
    found = det._search_copies(big, config, None)
    # the mirror image is the image reduced by 2, searched from half the smallest face
    assert seen[0] == ((800, 1000), 0.06 * 1600 / 2)
    assert seen[1][0][0] > 800 and seen[1][0][0] < 1600          # the turned canvas, reduced
    mirror = [d for d in found if d.angle == 0.0]
    assert mirror and mirror[0].score >= 0.9
    assert box_overlap(mirror[0].box, [upright[0].box])[0][0] > 0.7
