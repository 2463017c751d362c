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


def test_a_set_option_reads_a_name_and_a_literal():
    # --set NAME=VALUE of hog_evaluation, hog_free and bench/detection.py: one parser.
    assert ev.constant_setting("HOG_CONTEXT=None") == ("HOG_CONTEXT", None)
    assert ev.constant_setting(" HOG_LONE = -2.0 ") == ("HOG_LONE", -2.0)
    assert ev.constant_setting("HOG_INNER=((0.5,), (0.0,))") == ("HOG_INNER", ((0.5,), (0.0,)))
    with pytest.raises((ValueError, SyntaxError)):
        ev.constant_setting("HOG_LONE=on")          # not a literal: refused, not a string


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


def test_turned_faces_carry_their_points_and_a_turned_box_holds_them():
    """turned_faces turns photo and points together (+angle, then -angle); a detection box
    with the angle of the turn, placed where the upright box maps, holds the turned points,
    and not without its angle."""
    from core.detection.detection import Detection
    from core.training.face_boxes import box_holds
    from core.training.detector_common import CORNERS
    rng = np.random.default_rng(3)
    grey = rng.uniform(0, 255, (120, 160)).astype(np.float32)
    p68 = np.zeros((68, 2))
    p68[:] = (80, 60)
    p68[CORNERS] = [(62, 50), (72, 50), (88, 50), (98, 50), (70, 78), (90, 78)]
    grey[50, 62] = 1000.0                               # a marked pixel at one corner
    up = (60.0, 46.0, 40.0, 36.0)                       # tight about the corners
    assert box_holds(up, p68[CORNERS])
    (t1, q1, _), (t2, q2, _) = ev.turned_faces([(grey, p68, None)] * 2, 25.0)
    for t, q, a in ((t1, q1, 25.0), (t2, q2, -25.0)):
        y, x = np.unravel_index(np.argmax(t), t.shape)
        assert np.hypot(x - q[CORNERS][0][0], y - q[CORNERS][0][1]) <= 1.5
        c = q.mean(0) + ((np.array([80.0, 64.0]) - p68.mean(0)) @ ev.rotation(a).T)
        box = (c[0] - 20, c[1] - 18, 40.0, 36.0)
        assert ev.holds_turned(Detection(box, 0.9, 1.0, angle=a), q[CORNERS])
        assert not ev.holds_turned(Detection(box, 0.9, 1.0, angle=0.0), q[CORNERS])


def test_copies_threshold_reaches_the_config_and_the_json(monkeypatch, tmp_path):
    import json

    seen = []
    monkeypatch.setattr(ev, "calibration_records", lambda quick=False: [])
    monkeypatch.setattr(ev, "load_faces", lambda records: [])
    monkeypatch.setattr(ev, "evaluate", lambda det, faces, config: seen.append(config) or [])
    monkeypatch.setattr(ev, "summary", lambda per_face: {})
    out = tmp_path / "f.json"
    ev.main(["--copies", "--copies-threshold", "0.3", "--json", str(out)])
    ev.main(["--copies"])
    assert seen[0].copies_threshold == 0.3 and json.loads(out.read_text())["copies_threshold"] == 0.3
    assert seen[1].copies_threshold == ev.DetectionConfig().copies_threshold


def test_person_folds_keep_each_person_in_one_fold():
    calib = ev.calibration_records()
    fold = ev.person_folds(calib)
    assert set(fold.tolist()) == set(range(5))
    by_person = {}
    for r, f in zip(calib, fold):
        by_person.setdefault(r.person, set()).add(int(f))
    assert all(len(v) == 1 for v in by_person.values())


def _table(rows):
    """{split: {run: summary}} from {split: [(found 0.1, best 0.1, wrong 0.1, found 0.5,
    best 0.5, wrong 0.5)] * 3 runs}."""
    out = {}
    for split, runs in rows.items():
        out[split] = {name: {"0.1": {"found": a, "best_face": b, "wrong_per_photo": c},
                             "0.5": {"found": d, "best_face": e, "wrong_per_photo": f}}
                      for name, (a, b, c, d, e, f) in zip(("image", "copies", "turned"), runs)}
    return out


def test_choose_split_takes_faces_first_then_fewer_wrong_boxes():
    good = (0.99, 0.99, 0.02, 0.98, 0.98, 0.004)
    table = _table({
        -0.3: [good, good, (0.99, 0.99, 0.05, 0.98, 0.98, 0.03)],   # more wrong boxes
        -0.1: [good, good, (0.99, 0.99, 0.04, 0.98, 0.98, 0.02)],
        0.0: [good, good, (0.99, 0.99, 0.04, 0.98, 0.98, 0.03)],    # ties at 0.1, more at 0.5
        9.0: [good, good, (0.98, 0.98, 0.01, 0.97, 0.97, 0.01)],    # a face fewer
    })
    assert ev.choose_split(table) == -0.1
    del table[-0.1]
    assert ev.choose_split(table) == 0.0
    table[0.0]["turned"]["0.5"]["found"] = 0.97
    assert ev.choose_split(table) == -0.3


def test_split_cv_runs_with_the_settings_and_writes_the_choice(monkeypatch, tmp_path):
    import json

    seen = []
    table = _table({-0.1: [(0.99, 0.99, 0.02, 0.98, 0.98, 0.004)] * 3,
                    0.0: [(0.98, 0.98, 0.01, 0.97, 0.97, 0.004)] * 3})

    def fake(det, records, faces, splits):
        seen.append((hog_proposals.HOG_REACH, splits))
        return table

    monkeypatch.setattr(ev, "calibration_records", lambda quick=False: [])
    monkeypatch.setattr(ev, "load_faces", lambda records: [])
    monkeypatch.setattr(ev, "split_validation", fake)
    before = hog_proposals.HOG_REACH
    out = tmp_path / "cv.json"
    ev.main(["--split-cv=-0.1,0", "--set", f"HOG_REACH={before + 1}", "--json", str(out)])
    assert seen == [(before + 1, [-0.1, 0.0])] and hog_proposals.HOG_REACH == before
    assert json.loads(out.read_text())["chosen"] == -0.1
