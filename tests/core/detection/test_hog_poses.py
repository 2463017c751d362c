"""Any number of HOG pose filters at run time (issue 19, session 20: ``core.training.
hog_detector --far-split`` writes three, frontal, turned and far, the last two run mirrored
too): the run-time path takes the filters and their mirror flags from the file, in any
order; its responses are the best of the filters and of the flagged ones' mirror images."""

import numpy as np

from core.detection import hog
from core.detection.detection import DetectionConfig, Detector
from conftest import SMOKE
from core.io.images import read_image

CONFIG = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)


def _with_filters(det, w, b, mirror):
    arrays = dict(det.arrays, hog_w=np.asarray(w, np.float32), hog_b=np.asarray(b, np.float32),
                  hog_mirror=np.array(mirror, np.uint8))
    return Detector(arrays, det.meta)


def _photo():
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    return image, image[..., 1].astype(np.float32)


def test_three_poses_load_and_run(det):
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    assert len(w) == 2
    dead = np.zeros_like(w[:1])
    # frontal, a filter that never responds, turned: the turned one now third, run mirrored
    three = _with_filters(det, np.concatenate([w[:1], dead, w[1:]]),
                          np.r_[b[:1], -100.0, b[1:]], (0, 1, 1))
    assert three.hog_filters_.shape == (5,) + w.shape[1:]
    np.testing.assert_array_equal(three.hog_filters_[4], hog.mirror_filter(w[1]))
    np.testing.assert_array_equal(three.hog_filters_[3], hog.mirror_filter(dead[0]))
    image, grey = _photo()
    _, level = det.hog_levels(grey, CONFIG)[0]
    F = hog.hog_features(level)
    direct = hog.responses(F, np.stack([w[0], w[1], hog.mirror_filter(w[1])]),
                           np.r_[b[0], b[1], b[1]]).max(0)
    np.testing.assert_allclose(three.hog_maps(level)[0][np.isfinite(three.hog_maps(level)[0])],
                               direct[np.isfinite(three.hog_maps(level)[0])], atol=1e-4)
    # the same boxes as the shipped two filters, and the same faces
    got, want = three.hog_boxes(grey, CONFIG), det.hog_boxes(grey, CONFIG)
    assert len(want[0])
    np.testing.assert_allclose(got[0], want[0], atol=1e-3)
    np.testing.assert_allclose(got[2], want[2], atol=1e-4)
    found, shipped = three.detect(image, CONFIG), det.detect(image, CONFIG)
    assert [d.box for d in found] == [d.box for d in shipped]
    assert all(0.0 <= d.score <= 1.0 for d in found)


def test_the_third_filter_counts(det):
    """With the frontal and turned filters dead and the turned one third, the responses are
    the turned filter's and its mirror image's alone: fewer boxes than the shipped file's
    (so the third filter and its mirror flag are what is run)."""
    w, b = det.arrays["hog_w"], det.arrays["hog_b"]
    dead = np.zeros_like(w[:1])
    only = _with_filters(det, np.concatenate([dead, dead, w[1:]]), np.r_[-100.0, -100.0, b[1:]],
                         (0, 1, 1))
    unmirrored = _with_filters(det, np.concatenate([dead, dead, w[1:]]),
                               np.r_[-100.0, -100.0, b[1:]], (0, 1, 0))
    _, grey = _photo()
    _, level = det.hog_levels(grey, CONFIG)[0]
    F = hog.hog_features(level)
    turned = hog.responses(F, w[1:], b[1:]).max(0)
    both = np.maximum(turned, hog.responses(F, hog.mirror_filter(w[1])[None], b[1:]).max(0))
    R, _ = only.hog_maps(level)
    Ru, _ = unmirrored.hog_maps(level)
    seen = np.isfinite(R) & np.isfinite(Ru)
    assert seen.any()
    np.testing.assert_allclose(R[seen], both[seen], atol=1e-4)
    np.testing.assert_allclose(Ru[seen], turned[seen], atol=1e-4)
    assert not np.allclose(both[seen], turned[seen])
    assert only.hog_filters_.shape[0] == 5 and unmirrored.hog_filters_.shape[0] == 4
