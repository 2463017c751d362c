"""The HOG path's calibration evaluation (core.training.hog_evaluation): its figures from
hand-made records, the module constants restored after a run, the calibration people."""

import numpy as np
import pytest

from core.detection import hog_proposals
from core.training import hog_evaluation as ev


def test_summary_counts_found_best_face_and_wrong_boxes():
    per_face = [
        (0.9, 0.9, True, np.array([0.3, 0.05])),     # found, best; one wrong box >= 0.1
        (0.4, 0.6, False, np.array([0.6])),          # found, outranked by a wrong box
        (0.0, 0.2, False, np.array([0.2])),          # missed
        (0.15, 0.15, True, np.zeros(0)),             # found at 0.1 only
    ]
    s = ev.summary(per_face, thresholds=(0.1, 0.5))
    assert s["0.1"] == {"found": 0.75, "best_face": 0.5, "wrong_per_photo": 0.75}
    assert s["0.5"] == {"found": 0.25, "best_face": 0.25, "wrong_per_photo": 0.25}


def test_constants_are_set_inside_and_restored_after():
    before = hog_proposals.HOG_REACH
    with ev.constants({"HOG_REACH": before + 1, "HOG_INNER": ((0.5,), (0.0,))}):
        assert hog_proposals.HOG_REACH == before + 1
        assert hog_proposals.HOG_INNER == ((0.5,), (0.0,))
    assert hog_proposals.HOG_REACH == before and hog_proposals.HOG_INNER is None
    with pytest.raises(ValueError):
        with ev.constants({"NO_SUCH_CONSTANT": 1}):
            pass
    assert hog_proposals.HOG_REACH == before


def test_calibration_people_are_not_validation_people():
    from core.training.datasets import faces68, person_split
    calib = ev.calibration_records()
    _, validation = person_split(faces68())
    assert len(calib) == 522
    assert not {r.person for r in calib} & {r.person for r in validation}
    assert [r.image for r in ev.calibration_records(quick=True)] == [r.image for r in calib[:60]]


def test_wrong_boxes_on_the_head_are_counted_apart():
    per_face = [
        (0.9, 0.9, True, np.array([0.3, 0.05]), np.array([True, True])),   # one on the head
        (0.4, 0.6, False, np.array([0.6, 0.2]), np.array([False, True])),
    ]
    s = ev.summary(per_face, thresholds=(0.1, 0.5))
    assert s["0.1"]["wrong_per_photo"] == 1.5 and s["0.1"]["wrong_on_head_per_photo"] == 1.0
    assert s["0.5"]["wrong_per_photo"] == 0.5 and s["0.5"]["wrong_on_head_per_photo"] == 0.0


def test_on_head_is_beside_the_face_box_at_its_size():
    from core.training.hog_detector import face_box
    window = np.array([100.0, 100.0, 80.0])
    x, y, side = face_box(window)
    cx, cy = x + side / 2, y + side / 2
    ear = (cx + 0.8 * side - side / 2, cy - side / 2, side, side)
    far = (cx + 3 * side - side / 2, cy - side / 2, side, side)
    small_ear = (cx + 0.8 * side - 0.15 * side, cy - 0.15 * side, 0.3 * side, 0.3 * side)
    tiny = (cx + 0.8 * side - 0.05 * side, cy - 0.05 * side, 0.1 * side, 0.1 * side)
    assert ev.on_head(ear, window) and ev.on_head(small_ear, window)
    assert not ev.on_head(far, window) and not ev.on_head(tiny, window)
