"""bench/detection.py's ``--weights DIR``: our columns read the detector in DIR (a weights
directory other than core/weights), and the shipped one without it; its turned-away row
(``--yaw``): the |yaw| fitted to a record's annotated inner points is small for a frontal
faces68 face and large for a turned one; the column of the default path with the HOG
second look: named by its threshold, and on 19x19 patches the Haar column's verdict or else
the HOG column's at that threshold; the face-free pictures tiled from crops; ``--context``
with ``--interleaved``: one more HOG path with the context stage on, off for the others; the
HOG column with the cascade's second look (``--hog-second-look``): named by its threshold, and
on 19x19 patches the HOG column's verdict or else the cascade column's at that threshold; the
HOG column with its own look below the filter threshold (``--hog-second-look hog_below``): its
name, the patch verdict (the HOG verdict or else the lowered one) and its interleaved path."""

import os
import shutil
import sys
from dataclasses import replace

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
_threads = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
import detection as bench  # noqa: E402  (it sets the thread variables for its own runs)
for _k, _v in _threads.items():        # not for the rest of the test run's subprocesses
    if _v is None:
        os.environ.pop(_k, None)
    else:
        os.environ[_k] = _v


def test_weights_option_reads_the_detector_of_its_directory(tmp_path):
    shipped = bench._detector()
    for name in ("detector.npz", "detector.json"):
        shutil.copy(ROOT / "core" / "weights" / name, tmp_path / name)
    other = bench._detector(str(tmp_path))
    assert set(other.arrays) == set(shipped.arrays)
    for k in shipped.arrays:
        np.testing.assert_array_equal(other.arrays[k], shipped.arrays[k])
    ours = bench.Ours(bench.DetectionConfig(proposals="hog"), bench.DetectionConfig(),
                      str(tmp_path))
    assert ours.det.meta == other.meta
    (tmp_path / "detector.npz").unlink()
    try:
        bench._detector(str(tmp_path))
    except Exception:
        pass
    else:
        raise AssertionError("a directory without detector.npz must not fall back to core/weights")


def test_fitted_yaw_tells_a_turned_face_from_a_frontal_one():
    from core.training.hog_evaluation import calibration_records
    by_name = {r.image.name: r for r in calibration_records()}
    frontal, turned = (by_name["test_Agbani_Darego_00.jpg"], by_name["test_Abdullah_Gul_11.jpg"])
    yaws = bench.fitted_yaws([frontal, turned])
    assert yaws.shape == (2,) and (yaws >= 0).all()
    assert yaws[0] < 10 and yaws[1] > 25


@pytest.fixture(scope="module")
def patches():
    from core.training.datasets import cbcl19
    cb = cbcl19()
    rng = np.random.default_rng(17)
    return np.concatenate([cb["test_faces"][rng.choice(len(cb["test_faces"]), 60, False)],
                           cb["test_nonfaces"][rng.choice(len(cb["test_nonfaces"]), 60, False)]])


def test_the_second_look_column_is_the_haar_verdict_or_the_hog_one(patches):
    haar = bench.DetectionConfig(proposals="haar", second_look=None)
    plain = bench.Ours(haar, haar)
    assert "second look" not in plain.name
    added = {}
    for p in (0.1, 0.7):
        look = bench.Ours(replace(haar, second_look=p), haar, det=plain.det)
        assert look.name.endswith(f"HOG second look {p:g}")
        s, face = look.patch_scores(patches)
        s0, face0 = plain.patch_scores(patches)
        _, hog = bench.Ours(replace(haar, proposals="hog", threshold=p), haar,
                            det=plain.det).patch_scores(patches)
        np.testing.assert_array_equal(s, s0)
        np.testing.assert_array_equal(face, face0 | hog)
        added[p] = int((face & ~face0).sum())
    # the HOG verdict adds faces the Haar verdict rejects (so the test can fail), fewer at 0.7
    assert added[0.1] > 0 and added[0.7] <= added[0.1]


def test_the_hog_column_with_the_cascade_look_is_the_hog_verdict_or_the_cascade_one():
    from core.training.datasets import cbcl19
    # every cbcl19 test face: the cascade accepts few of them (a handful at p >= 0.01)
    patches = cbcl19()["test_faces"]
    hog = bench.DetectionConfig(proposals="hog", second_look=None)
    plain = bench.Ours(hog, hog)
    assert plain.second is None and "second look" not in plain.name
    added = {}
    for p in (0.01, 0.7):
        look = bench.Ours(replace(hog, second_look=p, second_look_after=("haar", "hog")), hog,
                          det=plain.det)
        assert look.second == "cascade" and look.name.endswith(f"cascade second look {p:g}")
        s, face = look.patch_scores(patches)
        s0, face0 = plain.patch_scores(patches)
        _, cascade = bench.Ours(replace(hog, proposals="cascade", threshold=p), hog,
                                det=plain.det).patch_scores(patches)
        np.testing.assert_array_equal(s, s0)
        np.testing.assert_array_equal(face, face0 | cascade)
        added[p] = int((face & ~face0).sum())
    # the cascade's verdict adds faces the HOG verdict rejects (so the test can fail)
    assert added[0.01] > 0 and added[0.7] <= added[0.01]


def test_the_hog_column_with_the_look_below_the_threshold_is_the_hog_verdict_or_the_lower_one(
        patches):
    from core.detection import hog_proposals
    hog = bench.DetectionConfig(proposals="hog", second_look=None)
    plain = bench.Ours(hog, hog)
    for p in (0.1, 0.7):
        look = bench.Ours(replace(hog, second_look=p, second_look_after=("haar", "hog_below")),
                          hog, det=plain.det)
        assert look.second == "hog_below"
        assert look.name.endswith(f"HOG below-threshold second look {p:g}")
        s, face = look.patch_scores(patches)
        s0, face0 = plain.patch_scores(patches)
        lower = replace(hog, hog_below=hog_proposals.SECOND_BELOW, threshold=p)
        _, below = bench.Ours(lower, hog, det=plain.det).patch_scores(patches)
        _, at = bench.Ours(replace(lower, hog_below=0.0), hog, det=plain.det).patch_scores(
            patches)
        np.testing.assert_array_equal(s, s0)
        np.testing.assert_array_equal(face, face0 | below)
        assert (below >= at).all()         # the lower threshold passes more patches, not fewer


def test_the_interleaved_times_name_the_hog_path_s_second_look(monkeypatch, capsys):
    from core.detection.detection import Detector
    seen = []

    def detect(self, image, config=None, frame=None):
        seen.append(config.second_look_after if config.proposals == "hog" else None)
        return []
    monkeypatch.setattr(Detector, "detect", detect)
    image = np.zeros((40, 50, 3), np.uint8)
    bench.interleaved([], {"small": image}, [image], 1, None, hog_second_look="hog_below")
    out = capsys.readouterr().out
    assert "HOG + hog_below second look:" in out and "HOG:" in out
    assert ("haar", "hog_below") in seen and ("haar",) in seen


def test_the_face_free_picture_is_tiled_from_the_crops():
    rng = np.random.default_rng(3)
    crops = [rng.integers(0, 255, (h, w, 3), dtype=np.uint8) for h, w in ((50, 70), (30, 200))]
    pic = bench.tiled(crops, 320, 120)
    assert pic.shape == (120, 320, 3) and pic.dtype == np.uint8
    np.testing.assert_array_equal(pic[:30, :200], crops[1])       # the largest first
    np.testing.assert_array_equal(pic[:50, 200:270], crops[0])
    np.testing.assert_array_equal(pic[:30, 270:320], crops[1][:, :50])   # cut at the edge


def test_the_context_path_of_the_interleaved_times_has_the_stage_on_and_only_it(
        monkeypatch, capsys):
    from core.detection import hog_proposals
    from core.detection.detection import Detector
    seen = []

    def detect(self, image, config=None, frame=None):
        seen.append((config.proposals, hog_proposals.HOG_CONTEXT))
        return []
    monkeypatch.setattr(Detector, "detect", detect)
    monkeypatch.setattr(hog_proposals, "HOG_CONTEXT", None)
    image = np.zeros((40, 50, 3), np.uint8)
    bench.interleaved([], {"small": image}, [image, image], 2, None, context=True)
    out = capsys.readouterr().out
    assert "HOG + context:" in out and "HOG:" in out and "Haar:" in out
    # per run: Haar (frame, image), HOG (frame, image), HOG + context (frame, image); every
    # other run in the reverse order
    assert seen == [("haar", None)] * 2 + [("hog", None)] * 2 + [("hog", True)] * 2 \
        + [("hog", True)] * 2 + [("hog", None)] * 2 + [("haar", None)] * 2
    assert hog_proposals.HOG_CONTEXT is None
