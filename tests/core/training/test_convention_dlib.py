"""faces68's annotation against dlib's points (core.training.convention, session 21): the
tables' names, the run-time correction's agreement with training's, and the people-bootstrap
on hand-made residuals."""

import numpy as np

from core.landmarks.correction import (CONVENTION_NAMES, CORRECTIONS, FACES68_MINUS_DLIB,
                                       LEARNED, corrected)
from core.landmarks.points import POINTS
from core.training.convention import (CONVENTION, CONVENTIONS, FACES68_FROM_IBUG, FAILED,
                                      kept_faces, person_bootstrap, symmetrise,
                                      to_model_convention)


def test_what_the_run_time_correction_assumes_was_learned_is_training_s_table():
    np.testing.assert_array_equal(LEARNED, FACES68_FROM_IBUG)
    np.testing.assert_array_equal(CONVENTIONS[CONVENTION], FACES68_FROM_IBUG)
    np.testing.assert_array_equal(CONVENTIONS["ibug68-dlib"], FACES68_MINUS_DLIB)
    for name in CORRECTIONS:
        assert CONVENTION_NAMES[name] in CONVENTIONS


def test_training_by_name_and_the_run_time_correction_give_the_same_points():
    """A face whose points are faces68's annotation moved as the shipped weights learned it
    (``to_model_convention`` with the default table), corrected at run time, lands where
    training in the named convention would put it, for every correction."""
    rng = np.random.default_rng(7)
    ann = rng.uniform(0, 200, (68, 2))
    ann[36], ann[45] = (60.0, 90.0), (140.0, 95.0)
    learned = to_model_convention(ann)
    for name, points in CORRECTIONS.items():
        target = to_model_convention(ann, CONVENTION_NAMES[name])
        got = corrected(learned[list(POINTS)], name)
        # Exact up to the eye frame: the correction reads it from the moved outer corners.
        np.testing.assert_allclose(got, target[list(POINTS)], atol=0.05, err_msg=name)
        if points:
            assert np.abs(target - learned).max() > 0.5


def test_person_bootstrap_counts_people_not_frames():
    """Ten people, twenty near-identical frames each: the mean is the faces' (symmetrised),
    and the standard error that of ten people, about sqrt(20) times the naive one."""
    rng = np.random.default_rng(0)
    people = rng.normal(0, 0.01, (10, 68, 2))
    res = np.repeat(people, 20, axis=0) + rng.normal(0, 0.0005, (200, 68, 2))
    names = np.repeat([f"p{i}" for i in range(10)], 20)
    mean, se = person_bootstrap(res, names, rounds=400)
    np.testing.assert_allclose(mean, symmetrise(res.mean(axis=0)), atol=1e-12)
    naive = np.array([symmetrise(r) for r in res]).std(axis=0)[17:].mean() / np.sqrt(200)
    assert se[17:].mean() > 3 * naive
    sym_people = np.array([symmetrise(p) for p in people])
    np.testing.assert_allclose(se[17:].mean(), sym_people.std(axis=0)[17:].mean() / np.sqrt(10),
                               rtol=0.3)


def test_kept_faces_drops_failed_and_non_finite_predictions():
    r = np.zeros((3, 68, 2))
    r[1] += FAILED * 2
    r[2, 5, 0] = np.nan
    np.testing.assert_array_equal(kept_faces(r), [True, False, False])
