"""The corner pipeline on real faces with the shipped weights: occlusion robustness (paper,
Fig. 1), output shapes and frames, weight size.  Skipped when the data or weights are absent."""

import numpy as np
import pytest

from core.corners import CornerConfig, load_corner_models, locate_corners
from core.crop import crop_square
from core.errors import MissingModelFile
from core.imageio import read_image
from core.landmarks import NAMES
from core.storage import WEIGHTS_DIR
from core.training.corner_data import reference_square
from core.training.datasets import data_dir, faces68, person_split


@pytest.fixture(scope="module")
def models():
    try:
        return load_corner_models()
    except MissingModelFile as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def faces():
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    _, val = person_split(faces68())
    out = []
    for rec in val[::60][:8]:
        truth = np.array([rec.points[n] for n in NAMES[:6]])
        crop = crop_square(read_image(rec.image), *reference_square(truth))
        out.append((crop, crop.from_original(truth)))
    return out


def test_weights_are_small_and_versioned(models):
    size = sum(p.stat().st_size for p in WEIGHTS_DIR.glob("corners.*"))
    assert size < 20e6
    assert models.meta["format_version"] == 1 and "faces68" in models.meta["data"]


def test_result_frames(models, faces):
    crop, truth = faces[0]
    res = locate_corners(crop, CornerConfig(), models)
    assert res.points.shape == (7, 2) and res.points_original.shape == (7, 2)
    np.testing.assert_allclose(crop.from_original(res.points_original), res.points, atol=1e-9)
    assert set(res.landmarks()) == set(NAMES)
    assert res.refinement.blobs.sum(axis=(1, 2)).min() >= 25
    assert np.linalg.norm(res.points[:6] - truth, axis=1).mean() < 10


def test_covering_one_eye_barely_moves_the_other_corners(models, faces):
    """Paper, Fig. 1: a white rectangle over the image-left eye; the other four corners'
    mean error rises by less than 25%."""
    clean, covered = [], []
    for crop, truth in faces:
        err = lambda c: np.linalg.norm(  # noqa: E731
            locate_corners(c, CornerConfig(), models).points[2:6] - truth[2:6], axis=1).mean()
        clean.append(err(crop))
        img = crop.image.copy()
        x0, x1 = truth[:2, 0].min() - 8, truth[:2, 0].max() + 8
        yc = truth[:2, 1].mean()
        img[int(yc - 14):int(yc + 14), int(x0):int(x1)] = 255
        covered.append(err(type(crop)(img, crop.origin, crop.side)))
    assert np.mean(covered) < 1.25 * np.mean(clean), (np.mean(clean), np.mean(covered))
