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
