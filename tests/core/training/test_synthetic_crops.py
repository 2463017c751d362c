"""Synthetic training crops of model faces (core.training.synthetic_crops): seeded, and their
exact landmarks on the rendered face."""

import numpy as np
import pytest

from core.training.synthetic_crops import SyntheticCropConfig, synthetic_crops

NOISE_ONLY = SyntheticCropConfig(photo_background=0.0)


@pytest.fixture(scope="module")
def crops():
    return synthetic_crops(8, seed=3, config=NOISE_ONLY, cache_dir=None, with_regions=True)


def test_crops_are_deterministic_by_seed_and_face_index():
    a = synthetic_crops(3, seed=11, config=NOISE_ONLY, cache_dir=None)
    b = synthetic_crops(2, seed=11, config=NOISE_ONLY, cache_dir=None)
    c = synthetic_crops(2, seed=12, config=NOISE_ONLY, cache_dir=None)
    assert a[0].shape == (3, 200, 200) and a[0].dtype == np.uint8 and a[1].shape == (3, 7, 2)
    np.testing.assert_array_equal(a[0][:2], b[0])
    np.testing.assert_array_equal(a[1][:2], b[1])
    assert np.abs(a[0][:2].astype(int) - c[0]).mean() > 5


def test_cache_returns_what_was_drawn(tmp_path):
    a = synthetic_crops(2, seed=5, config=NOISE_ONLY, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    b = synthetic_crops(2, seed=5, config=NOISE_ONLY, cache_dir=tmp_path)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_the_targets_are_framed_as_the_real_training_crops(crops):
    _, points, _ = crops
    eye = np.linalg.norm(points[:, 3] - points[:, 0], axis=1)
    # face_square: side 2.72 face extents; the outer corners about 0.8 extents apart.
    assert np.all((eye > 50) & (eye < 110))
    assert np.all(points[:, 0, 0] < points[:, 1, 0])        # right eye: outer left of inner
    assert np.all(points[:, 1, 0] < points[:, 2, 0])        # inner corners in order
    assert np.all(points[:, 2, 0] < points[:, 3, 0])
    assert np.all(points[:, 4, 0] < points[:, 5, 0])        # mouth corners
    assert np.all(points[:, 6, 1] > points[:, :4, 1].max(1))  # nose below the eyes ...
    assert np.all(points[:, 6, 1] < points[:, 4:6, 1].min(1))  # ... above the mouth
    assert np.all((points > 15) & (points < 185))


def near(regions, point, kind, radius):
    x, y = np.round(point).astype(int)
    window = regions[max(y - radius, 0):y + radius + 1, max(x - radius, 0):x + radius + 1]
    return bool((window == kind).any())


def test_exact_landmarks_lie_on_the_rendered_face(crops):
    grey, points, regions = crops
    for g, p, r in zip(grey, points, regions):
        assert near(r, p[6], 1, 0)                          # nose tip on a skin pixel
        # eye corners at the eyeball: the outer ones within 2 px of its pixels, the inner ones
        # within 5 (the caruncle, drawn as skin, lies between the eyeball and the canthus)
        for k, radius in zip(range(4), (2, 5, 5, 2)):
            assert near(r, p[k], 2, radius), k
        for k in (4, 5):                                    # mouth corners on the face
            assert near(r, p[k], 1, 1), k
        # the eyeballs' pixels lie between the eye corners, not elsewhere
        ys, xs = np.nonzero(r == 2)
        assert xs.min() > p[0, 0] - 4 and xs.max() < p[3, 0] + 4
        assert ys.max() < p[6, 1]


def test_a_hard_side_light_darkens_one_side():
    from core.fitting.synthesis import colour_model_or_standin
    from core.model.morphable_model import load_model
    from core.training.synthetic_crops import render_face
    model = load_model()
    colour = colour_model_or_standin(model)
    config = SyntheticCropConfig(side_light=1.0, photo_background=0.0, max_yaw=0.0)
    r = render_face(model, colour, np.random.default_rng(4), config)
    assert r.side_light
    grey = r.image.mean(2)
    skin = r.regions == 1
    xs = np.nonzero(skin)[1]
    mid = np.median(xs)
    left = grey[skin & (np.arange(grey.shape[1])[None, :] < mid)].mean()
    right = grey[skin & (np.arange(grey.shape[1])[None, :] >= mid)].mean()
    assert max(left, right) > 1.5 * min(left, right)


def test_the_shipped_pipeline_finds_a_synthetic_renders_exact_corners():
    """Three renders of a seed no training used: the shipped corner stages (detector, corner
    stages, descent and network, as the reconstruction runs them) put the six corners within a
    few crop px of the model's projected landmark vertices (bench/corners.py --sets synthetic
    measures more faces)."""
    from core.detection.crop import crop_square
    from core.detection.detection import crop_face, detect_faces
    from core.fitting.synthesis import colour_model_or_standin
    from core.landmarks.locating import locate_in_image
    from core.model.morphable_model import load_model
    from core.training.corner_data import reference_square
    from core.training.face_boxes import matching_detection
    from core.training.synthetic_crops import IBUG_SEVEN, render_face
    model = load_model()
    colour = colour_model_or_standin(model)
    errors = []
    for i in range(3):
        r = render_face(model, colour, np.random.default_rng([1000, i]), NOISE_ONLY)
        truth = r.points68[IBUG_SEVEN]
        det = matching_detection(detect_faces(r.image), truth[:6])
        crop = (crop_face(r.image, det) if det is not None
                else crop_square(r.image, *reference_square(truth[:6])))
        _, found = locate_in_image(r.image, crop)
        e = np.linalg.norm(crop.from_original(found.points_original)[:6]
                           - crop.from_original(truth[:6]), axis=1)
        errors.append(e.mean())
    assert np.mean(errors) < 4.0 and max(errors) < 6.0, errors
