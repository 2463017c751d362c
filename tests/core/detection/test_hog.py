"""HOG proposals (core.detection.hog): the features and filter responses equal a direct
(slow) computation, the mirrored filter is the filter of the mirror image, training is
reproducible, the detector gives the same boxes without OpenCV, and both detector file
versions load."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SMOKE
from core.detection import hog
from core.detection.detection import Detector, DetectionConfig, load_detector
from core.detection.scoring import READ_VERSIONS
from core.errors import InvalidInput
from core.io.images import read_image
from core.io.storage import WEIGHTS_DIR, load_weights, save_weights

ROOT = Path(__file__).resolve().parents[3]


def slow_features(level):
    """HOG features pixel by pixel and cell by cell, with arctan2 for the orientation."""
    L = np.asarray(level, np.float64)
    h, w = L.shape
    S, K = hog.STRIDE, hog.CELL
    hc, wc = h // S - K // S + 1, w // S - K // S + 1
    C = np.zeros((hc, wc, hog.BINS))
    for i in range(hc):
        for j in range(wc):
            for y in range(S * i, S * i + K):
                for x in range(S * j, S * j + K):
                    gx = L[y, x + 1] - L[y, x - 1] if 0 < x < w - 1 else 0.0
                    gy = L[y + 1, x] - L[y - 1, x] if 0 < y < h - 1 else 0.0
                    t = np.arctan2(gy, gx)      # (-180, 180]: the half plane y >= 0
                    t = t + np.pi if t < 0 else t
                    C[i, j, min(int(t / np.pi * hog.BINS), hog.BINS - 1)] += np.hypot(gx, gy)
    k = K // S

    def block(i, j):        # energy of the block with top-left cell (i, j), clamped inside
        i = min(max(i, 0), hc - 1 - k)
        j = min(max(j, 0), wc - 1 - k)
        return sum((C[a, b] ** 2).sum() for a in (i, i + k) for b in (j, j + k))

    F = np.zeros_like(C)
    for i in range(hc):
        for j in range(wc):
            for oy in (-k, 0):
                for ox in (-k, 0):
                    F[i, j] += np.minimum(C[i, j] / np.sqrt(block(i + oy, j + ox) + hog.EPS),
                                          hog.CLIP) / 4
    return F


def test_hog_features_equal_a_direct_computation(rng):
    level = rng.uniform(0, 255, (22, 27)).astype(np.float32)
    np.testing.assert_allclose(hog.hog_features(level), slow_features(level), atol=2e-5)


@pytest.mark.parametrize("T", [6, hog.TEMPLATE])
def test_filter_responses_equal_a_direct_correlation(rng, T):
    """Filters of either side (format 3's 6 cells, today's hog.TEMPLATE) respond as a direct
    correlation."""
    F = rng.uniform(0, 0.2, (31, 36, hog.BINS)).astype(np.float32)
    W = rng.normal(0, 1, (3, T, T, hog.BINS)).astype(np.float32)
    b = rng.normal(0, 1, 3)
    R = hog.responses(F, W, b)
    k = hog.CELL // hog.STRIDE
    span = (T - 1) * k
    assert R.shape == (3, 31 - span, 36 - span)
    for p in range(3):
        for i in range(R.shape[1]):
            for j in range(R.shape[2]):
                direct = sum(F[i + a * k, j + c * k] @ W[p, a, c]
                             for a in range(T) for c in range(T))
                assert abs(R[p, i, j] - (direct + b[p])) < 1e-4
    # A level smaller than the filter has no anchors.
    assert hog.responses(F[:span, :span], W, b).shape == (3, 0, 0)


def test_mirrored_filter_scores_the_mirror_image(rng):
    level = rng.uniform(0, 255, (60, 64)).astype(np.float32)        # even width: same cells
    W = rng.normal(0, 1, (1, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)).astype(np.float32)
    R = hog.responses(hog.hog_features(level), W, [0.0])[0]
    Rm = hog.responses(hog.hog_features(level[:, ::-1]), hog.mirror_filter(W[0])[None], [0.0])[0]
    np.testing.assert_allclose(Rm[:, ::-1], R, atol=1e-4)


@pytest.mark.parametrize("T", [6, hog.TEMPLATE])
def test_level_boxes_are_the_filter_square_shrunk_by_the_context(T):
    box = hog.level_boxes(np.array([3]), np.array([5]), 2.0, T)[0]
    side = hog.template_side(T) * 2.0
    assert box[2] == box[3] == pytest.approx(side / hog.CONTEXT)
    assert box[0] + box[2] / 2 == pytest.approx(5 * hog.STRIDE * 2.0 + side / 2)
    assert box[1] + box[3] / 2 == pytest.approx(3 * hog.STRIDE * 2.0 + side / 2)


def test_shipped_hog_stage_finds_the_smoke_faces():
    det = load_detector()
    if det.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    found = det.detect(image, DetectionConfig(proposals="hog", roll_angles=(), mirror=False))
    assert found and found[0].score > 0.5
    rects, counts, responses = det.hog_boxes(image[..., 1].astype(np.float32), DetectionConfig())
    assert len(rects) and (counts >= 1).all() and (responses >= det.hog_t_).all()
    assert (np.diff(responses) <= 0).all()          # best first


def test_platt_with_the_filter_response_recovers_known_coefficients(rng):
    """fit_platt_features on labels drawn from a known sigmoid of (decision, log count,
    response) gives its coefficients back, and hog_probability is that sigmoid."""
    from core.training.detector_common import fit_platt_features
    n = 40000
    F = np.column_stack([rng.normal(0, 1, n), np.log(rng.integers(1, 9, n)),
                         rng.normal(1, 0.5, n)])
    A, B, C, D = -3.0, 1.5, -0.8, -2.0
    p = 1 / (1 + np.exp(A * F[:, 0] + B + C * F[:, 1] + D * F[:, 2]))
    y = rng.uniform(0, 1, n) < p
    got = fit_platt_features(F, y)
    np.testing.assert_allclose(got, (A, B, C, D), atol=0.15)
    det = load_detector()
    if det.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    # The sigmoid alone: no decision floor (test_hog_floor.py tests it).
    plain = {k: v for k, v in det.arrays.items() if k != "hog_floor"}
    arrays = dict(plain, platt_hog=np.array([A, B, C, D], np.float32))
    d4 = Detector(arrays, det.meta)
    np.testing.assert_allclose(d4.hog_probability(F[:50, 0], np.exp(F[:50, 1]), F[:50, 2]),
                               p[:50], rtol=1e-5)
    # A format 2 file's three coefficients: no response term.
    d3 = Detector(dict(plain, platt_hog=np.array([A, B, C], np.float32)), det.meta)
    assert d3.platt_hog_response_ == 0.0
    np.testing.assert_allclose(d3.hog_probability(F[:50, 0], np.exp(F[:50, 1]), F[:50, 2]),
                               1 / (1 + np.exp(A * F[:50, 0] + B + C * F[:50, 1])), rtol=1e-5)


def test_training_is_reproducible(tmp_path):
    """Two runs of the training with one seed on a few faces (and the re-scorer, an option)
    give the same arrays."""
    from core.training.datasets import faces68, person_split
    from core.training.detector_common import load_faces
    from core.training.hog_detector import train_hog
    train, _ = person_split(faces68())
    fit, calib = person_split(train, validation_fraction=0.15, salt="likeness-calibration")
    fit_faces, calib_faces = load_faces(fit[:45]), load_faces(calib[:12])
    arrays, _ = load_weights("detector", set(READ_VERSIONS))
    base = {k: v for k, v in arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    runs = [train_hog(fit_faces, calib_faces, base, seed=3, quick=True, say=lambda *a: None,
                      rescore_c=0.1) for _ in range(2)]
    assert set(runs[0][0]) - {"hog_floor"} == {"hog_w", "hog_b", "hog_mirror", "hog_t",
                                               "hog_rule", "platt_hog", "hog_rescore_w",
                                               "hog_rescore_b"}
    assert len(runs[0][0]["platt_hog"]) == 5 and "rescorer" in runs[0][1]
    assert ("hog_floor" in runs[0][0]) == ("floor" in runs[0][1])
    for k in runs[0][0]:
        np.testing.assert_array_equal(runs[0][0][k], runs[1][0][k])
    assert json.dumps(runs[0][1]) == json.dumps(runs[1][1])


def test_the_same_boxes_without_opencv(tmp_path):
    """The HOG path, turned and mirrored copies included, never uses OpenCV: with cv2 made
    unimportable it gives the same detections."""
    det = load_detector()
    if det.hog_rule_ is None:
        pytest.skip("the shipped detector has no HOG stage")
    image = read_image(SMOKE / "dlib_examples_faces" / "2008_001009.jpg")
    np.save(tmp_path / "image.npy", np.ascontiguousarray(image))
    config = dict(proposals="hog", copies_below=2.0)      # always search the copies too
    script = (
        "import sys, json, numpy as np\n"
        "sys.modules['cv2'] = None\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "from core.detection import DetectionConfig, detect_faces\n"
        f"image = np.load({str(tmp_path / 'image.npy')!r})\n"
        f"found = detect_faces(image, DetectionConfig(**{config!r}))\n"
        "print(json.dumps([[*d.box, d.score, d.angle] for d in found]))\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr
    without = json.loads(run.stdout)
    with_cv2 = [[*d.box, d.score, d.angle] for d in det.detect(image, DetectionConfig(**config))]
    assert with_cv2 and len(without) == len(with_cv2)
    # The same boxes and angles exactly; the scores to float rounding (the child's BLAS may run
    # on another number of threads than this process's, which sums in another order).
    assert [r[:4] + r[5:] for r in without] == [r[:4] + r[5:] for r in with_cv2]
    np.testing.assert_allclose([r[4] for r in without], [r[4] for r in with_cv2], rtol=0,
                               atol=1e-6)


def test_version_1_file_still_loads_and_refuses_hog(tmp_path):
    arrays, meta = load_weights("detector", set(READ_VERSIONS), directory=WEIGHTS_DIR)
    v1 = {k: v for k, v in arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    meta1 = {k: v for k, v in meta.items() if k not in ("sha256", "arrays", "hog")}
    meta1["format_version"] = 1
    save_weights("detector", v1, meta1, directory=tmp_path)
    a1, m1 = load_weights("detector", set(READ_VERSIONS), directory=tmp_path)
    det1 = Detector(a1, m1)
    assert m1["format_version"] == 1 and det1.hog_rule_ is None
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    with pytest.raises(InvalidInput, match="no HOG proposal stage"):
        det1.detect(image, DetectionConfig(proposals="hog"))
    # Its Haar path is the version 2 file's, box for box.
    det2 = Detector(arrays, meta)
    config = DetectionConfig(proposals="haar")
    assert det1.detect(image, config) == det2.detect(image, config)
    assert meta["format_version"] in READ_VERSIONS


def _saved_as(directory, version, arrays, meta, **replaced):
    """(Detector, metadata) of the shipped ``arrays``/``meta`` with ``replaced`` arrays,
    saved as a format ``version`` file in ``directory`` and loaded back."""
    old = {k: v for k, v in meta.items() if k not in ("sha256", "arrays")}
    old["format_version"] = version
    save_weights("detector", dict(arrays, **replaced), old, directory=directory)
    loaded, loaded_meta = load_weights("detector", set(READ_VERSIONS), directory=directory)
    return Detector(loaded, loaded_meta), loaded_meta


def test_version_2_file_still_loads(tmp_path):
    """A format 2 file (Platt's three HOG coefficients, no response term) loads and its HOG
    path scores with D = 0."""
    arrays, meta = load_weights("detector", set(READ_VERSIONS), directory=WEIGHTS_DIR)
    if "platt_hog" not in arrays:
        pytest.skip("the shipped detector has no HOG stage")
    arrays = {k: v for k, v in arrays.items() if not k.startswith("hog_rescore")}
    det2, m2 = _saved_as(tmp_path, 2, arrays, meta,
                         platt_hog=np.asarray(arrays["platt_hog"])[:3])
    assert m2["format_version"] == 2 and det2.platt_hog_response_ == 0.0
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    found = det2.detect(image, DetectionConfig(proposals="hog", roll_angles=(), mirror=False))
    assert found and all(0.0 <= d.score <= 1.0 for d in found)


def test_training_modules_import_without_a_circle():
    """core.training.hog_detector imports the shared helpers (detector_common), never the
    SVM cascade's training (detector), which imports it: a fresh interpreter importing
    hog_detector loads no core.training.detector, and detector re-exports the same helpers."""
    script = (
        "import sys\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "import core.training.hog_detector as h\n"
        "assert 'core.training.detector' not in sys.modules\n"
        "import core.training.detector as d, core.training.detector_common as c\n"
        "assert d.load_faces is c.load_faces is h.load_faces\n"
        "assert d.BOX_RULE is c.BOX_RULE is h.BOX_RULE\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert run.returncode == 0, run.stderr


def test_version_3_file_still_loads(tmp_path):
    """A format 3 file (pose filters of 6x6 cells) loads and its HOG path runs with its own
    filter side: boxes of the 6-cell square's size."""
    arrays, meta = load_weights("detector", set(READ_VERSIONS), directory=WEIGHTS_DIR)
    if "hog_w" not in arrays:
        pytest.skip("the shipped detector has no HOG stage")
    w = np.asarray(arrays["hog_w"])
    c = (w.shape[1] - 6) // 2
    # A format 3 file has no re-scorer (format 5) and Platt's four coefficients.
    arrays = {k: v for k, v in arrays.items() if not k.startswith("hog_rescore")}
    det3, m3 = _saved_as(tmp_path, 3, arrays, meta, platt_hog=np.asarray(arrays["platt_hog"])[:4],
                         hog_w=w[:, c:c + 6, c:c + 6])      # 6x6 filters of the right layout
    assert m3["format_version"] == 3 and det3.hog_template_ == 6
    image = read_image(SMOKE / "eos_lfpw" / "image_0010.png")
    grey = image[..., 1].astype(np.float32)
    config = DetectionConfig(proposals="hog", roll_angles=(), mirror=False)
    rects, _, _ = det3.hog_boxes(grey, config)
    sides = [hog.template_side(6) * s / hog.CONTEXT for s in det3.hog_scales(grey.shape, config)]
    assert len(rects) and all(np.isclose(sides, r[2]).any() for r in rects)
    assert all(0.0 <= d.score <= 1.0 for d in det3.detect(image, config))


def test_pose_split_by_yaw_and_roll():
    """pose_of: a face turned (nose off the eyes' midpoint) is "turned", mirrored when its
    nose points left; a rolled frontal face is "tilted" (with roll_split), mirrored when
    rolled the negative way; the mirror image of a face has the opposite roll."""
    from core.training.hog_detector import pose_of, poses, roll
    p = np.zeros((68, 2))
    p[36], p[45], p[30] = (40, 50), (80, 50), (60, 70)

    def turn(q, deg):
        a = np.radians(deg)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        return (q - (60, 60)) @ R.T + (60, 60)

    assert pose_of(p) == ("frontal", None) and pose_of(p, 8.0) == ("frontal", None)
    for deg in (12, -12):
        q = turn(p, deg)
        assert roll(q) == pytest.approx(deg)
        assert pose_of(q) == ("frontal", None)
        assert pose_of(q, 8.0) == ("tilted", deg < 0)
        mirrored = q * (-1, 1)
        mirrored[[36, 45]] = mirrored[[45, 36]]          # the eyes swap names
        assert roll(mirrored) == pytest.approx(-deg)
    q = p.copy()
    q[30, 0] += 8                                         # nose 0.2 eye distances right
    assert pose_of(q, 8.0) == ("turned", False)
    q[30, 0] -= 16
    assert pose_of(q, 8.0) == ("turned", True)
    assert poses(0.0)[0] == ("frontal", "turned") and list(poses(8.0)[1]) == [0, 1, 1]


def test_mining_keeps_its_windows_when_one_crosses_the_threshold(monkeypatch):
    """A window whose response crosses the mining threshold (float noise in another sum
    order) adds or removes itself alone: the other windows mined from the photo stay the
    same (a random draw over the candidates would change most of them)."""
    import core.training.hog_detector as hd
    rng = np.random.default_rng(5)
    T, k = hog.TEMPLATE, hog.CELL // hog.STRIDE
    n = 30
    F = rng.uniform(0, 1, (T * k + n, T * k + n, hog.BINS)).astype(np.float32)
    iy, ix = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    anchors = np.stack([iy.ravel(), ix.ravel()], 1)
    resp = rng.uniform(-1, 2, len(anchors))
    boxes = np.column_stack([anchors[:, 1] * 40.0 + 1000, anchors[:, 0] * 40.0 + 1000,
                             np.full(len(anchors), 30.0), np.full(len(anchors), 30.0)])
    face = [(np.zeros((8, 8), np.float32), None, np.array([0.0, 0.0, 20.0]))]

    def mined(keep):
        monkeypatch.setattr(hd, "scan", lambda *a: [(F, anchors[keep], boxes[keep], resp[keep])])
        got = hd.mine(None, face, None, 100, seed=7)
        return {tuple(np.round(w[0, 0, :2], 6)) for w in got}

    everything = np.arange(len(anchors))
    full = mined(everything)
    assert len(full) in (100, 101)                 # the cap, and the best one always
    for drop in rng.choice(len(anchors), 20, replace=False):
        fewer = mined(np.delete(everything, drop))
        assert len(full ^ fewer) <= 2              # the dropped one out, at most one other in
    # the keys: a window's own, whatever else is on the level; seeds give other keys
    a = hd.stable_keys(3, 1, 2, anchors)
    np.testing.assert_array_equal(hd.stable_keys(3, 1, 2, anchors[5:9]), a[5:9])
    assert len(np.unique(a)) == len(a)
    assert np.mean(hd.stable_keys(4, 1, 2, anchors) == a) < 0.01
