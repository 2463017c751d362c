"""bench/detection.py's ``--weights DIR``: our columns read the detector in DIR (a weights
directory other than core/weights), and the shipped one without it; its turned-away row
(``--yaw``): the |yaw| fitted to a record's annotated inner points is small for a frontal
faces68 face and large for a turned one."""

import os
import shutil
import sys

import numpy as np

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
