"""The corner pipeline on real faces with the shipped weights: occlusion robustness (paper,
Fig. 1), output shapes and frames, weight size.  Skipped when the faces68 data is absent; the
weights are committed, so without them (or with a damaged file) the tests fail."""

import numpy as np
import pytest

from core.landmarks.cnn import CnnConfig
from core.landmarks.locating import CornerConfig, load_corner_models, locate_corners
from core.detection.crop import REFERENCE_SIZE as REFERENCE, FaceCrop, crop_square
from core.io.images import read_image
from core.landmarks.points import NAMES
from core.io.storage import WEIGHTS_DIR
from core.training.corner_data import cover_eye, reference_square
from core.training.datasets import data_dir, faces68, person_split


@pytest.fixture(scope="module")
def models():
    # The weights are committed: a missing, damaged or foreign file fails here, not skips.
    return load_corner_models()


@pytest.fixture(scope="module")
def faces():
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    _, val = person_split(faces68())
    out = []
    for rec in val[::40][:12]:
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


@pytest.mark.parametrize("eye", [0, 1])
def test_covering_one_eye_barely_moves_the_other_corners(models, faces, eye):
    """Paper, Fig. 1: a white rectangle over one eye (0: image-left, 1: image-right); the
    other four corners' mean error (whole pipeline) rises by less than 25%."""
    others = [2, 3, 4, 5] if eye == 0 else [0, 1, 4, 5]
    clean, covered = [], []
    for crop, truth in faces:
        def err(image):
            c = FaceCrop(image, crop.origin, crop.side)
            pts = locate_corners(c, CornerConfig(), models).points
            return np.linalg.norm(pts[others] - truth[others], axis=1).mean()
        clean.append(err(crop.image))
        covered.append(err(cover_eye(crop.image.transpose(2, 0, 1), truth[None].repeat(3, 0),
                                     eye).transpose(1, 2, 0)))
    assert np.mean(covered) < 1.25 * np.mean(clean), (np.mean(clean), np.mean(covered))


def test_landmarks_cli(models, tmp_path):
    """`python -m core landmarks` with the detector, and with a given box (the detector's),
    writes the seven points near the annotation, and the candidates for display."""
    import json
    from core.cli import main
    from core.detection.detection import detect_faces
    from core.training.datasets import smoke_faces
    from core.training.face_boxes import matching_detection
    rec = next(r for r in smoke_faces() if r.source == "lfpw")
    truth = np.array([rec.points[n] for n in NAMES[:6]])
    det = matching_detection(detect_faces(read_image(rec.image)), truth)
    out = tmp_path / "out.json"
    iod = np.linalg.norm(truth[3] - truth[0])
    for extra in ([], ["--box", ",".join(str(v) for v in det.box)]):
        assert main(["landmarks", str(rec.image), "--json", str(out), *extra]) == 0
        face = json.loads(out.read_text())["faces"][0]
        assert list(face["landmarks"]) == list(NAMES)
        est = np.array([face["landmarks"][n] for n in NAMES[:6]])
        assert np.linalg.norm(est - truth, axis=1).mean() < 0.15 * iod
        assert set(face["candidates"]["blobs"]) == set(NAMES[:6])
        assert len(face["candidates"]["configurations"]) > 0
        steps = len(models.descent.steps.cells) + CornerConfig().descent.repeat_last
        assert len(face["candidates"]["descent"]) == steps
    assert main(["landmarks", str(rec.image), "--json", str(out), "--box", "1,2,3"]) == 2

def test_a_face_rolled_in_its_crop_is_located_again_upright(models):
    """locate_in_image: val faces turned by 25 degrees in an axis-aligned crop are located
    again in the square of what was found, turned upright by the roll found, and come out
    nearer the annotation."""
    import cv2
    from core.landmarks.locating import locate_in_image, roll_in_crop
    from core.detection.crop import face_square, rotation
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    _, val = person_split(faces68())
    once, again = [], []
    for k, rec in enumerate(val[::60][:8]):
        image = read_image(rec.image)
        truth = np.array([rec.points[n] for n in NAMES[:6]])
        c = truth.mean(0)
        R = rotation(25.0 if k % 2 else -25.0)
        m = np.concatenate([R, (c - R @ c)[:, None]], axis=1)
        turned = cv2.warpAffine(image, m, image.shape[1::-1], flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
        moved = (truth - c) @ R.T + c
        crop = crop_square(turned, *reference_square(moved))
        first = locate_corners(crop, CornerConfig(mirror=False), models)   # as the first pass
        used, found = locate_in_image(turned, crop, models=models)
        roll = roll_in_crop(first.points)
        assert abs(used.angle - roll) < 1e-9                        # turned by what was found
        centre, side = face_square(first.points_original, roll)
        assert np.allclose(used.centre, centre) and np.isclose(used.side, side)
        assert abs(roll_in_crop(found.points)) < 8                  # upright now
        iod = np.linalg.norm(moved[3] - moved[0])
        once.append(np.linalg.norm(first.points_original[:6] - moved, axis=1).mean() / iod)
        again.append(np.linalg.norm(found.points_original[:6] - moved, axis=1).mean() / iod)
    assert np.mean(again) < 0.92 * np.mean(once)     # NME 0.056 -> 0.049 when written
    # Off (second_pass False): the first crop's result as it is (the corner network after it
    # as after any last pass: tests/core/landmarks/test_cnn.py).
    plain = CornerConfig(second_pass=False, cnn=CnnConfig(enabled=False))
    used, found = locate_in_image(turned, crop, plain, models)
    assert used is crop
    assert np.allclose(found.points, locate_corners(crop, plain, models).points)


def test_the_mirrored_pass_on_a_mirrored_crop_gives_the_mirrored_points(models, faces):
    """CornerConfig.mirror: the stages on the crop and on its left-right flip, averaged.  The
    same crop flipped then gives the same points flipped (x -> 199 - x, each point its
    mirror partner), all 51 inner points and the outline; the stages alone do not."""
    from core.landmarks.points import OUTLINE_MIRROR, POINTS_MIRROR

    def flipped(p, table):
        p = np.asarray(p)[list(table)].copy()
        p[:, 0] = REFERENCE - 1 - p[:, 0]
        return p

    asymmetry = []
    for crop, _ in faces[:3]:
        mirror = FaceCrop(crop.image[:, ::-1].copy(), crop.origin, crop.side)
        for config, tol in ((CornerConfig(), 1e-3), (CornerConfig(mirror=False), None)):
            a = locate_corners(crop, config, models).descent
            b = locate_corners(mirror, config, models).descent
            gap = max(np.abs(flipped(b.positions, POINTS_MIRROR) - a.positions).max(),
                      np.abs(flipped(b.outline, OUTLINE_MIRROR) - a.outline).max())
            if tol is not None:
                assert gap < tol, gap
            else:
                asymmetry.append(gap)
    assert max(asymmetry) > 0.1          # without the mirror the stages are not symmetric


def test_corner_config_refuses_a_mirror_that_is_not_a_bool():
    from core.errors import InvalidInput
    with pytest.raises(InvalidInput, match="mirror"):
        CornerConfig(mirror="yes")


def test_a_rendered_scans_exact_landmarks_are_found_within_2_px():
    """The james 3D scan rendered frontally under soft light (bench/shape.py): its landmarks
    are exact by construction (the scan's own 68, projected).  The automatic six corners
    lie within 2 crop px of them on average, the nose tip too (issue 18)."""
    import sys
    from conftest import DATA, ROOT
    from core.landmarks.points import POINTS
    from core.pipeline import locate_points
    if not (DATA / "scans" / "james").exists():
        pytest.skip("the james scan (../shared/data/scans/james) is not there")
    sys.path.insert(0, str(ROOT / "bench"))
    from shape import load_scan, load_scan_points68, render_pose, render_scan
    scan = load_scan()
    truth = render_pose(scan, 0.0, 640).project(load_scan_points68())[list(POINTS)]
    image, _ = render_scan(scan, 0.0, 640)
    found = locate_points(image)
    error = np.linalg.norm(found.crop.from_original(found.inner)
                           - found.crop.from_original(truth), axis=1)
    assert error[:6].mean() < 2.0, error[:6]
    assert error[6] < 2.0
