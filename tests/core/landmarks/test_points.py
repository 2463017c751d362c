"""Landmarks as a user gives them, parsed once into one value (core.landmarks.points)."""

import json

import numpy as np
import pytest

from core.errors import InvalidInput
from core.landmarks.points import (CORNERS, IBUG68, IBUG68_CORNERS, MARKED, NAMES, OUTLINE,
                                   POINTS, GivenPoints, parse_landmarks)


def _pts(path, points68):
    body = "\n".join(f"{x:.3f} {y:.3f}" for x, y in points68)
    path.write_text(f"version: 1\nn_points: {len(points68)}\n{{\n{body}\n}}\n")
    return path


@pytest.fixture
def points68(rng):
    return rng.uniform(10, 90, size=(68, 2))


def test_tables():
    assert CORNERS == NAMES[:6] and IBUG68_CORNERS == (36, 39, 42, 45, 48, 54)
    assert len(POINTS) == 51 and len(set(POINTS)) == 51
    assert POINTS[:7] == tuple(IBUG68[n] for n in NAMES)
    assert min(POINTS) == 17                          # the jaw line is not an inner point


def test_a_pts_file_gives_the_named_and_the_inner_points(tmp_path, points68):
    given = parse_landmarks(_pts(tmp_path / "a.pts", points68), (100, 100))
    assert isinstance(given, GivenPoints)
    assert np.allclose(given.inner, points68[list(POINTS)], atol=1e-3)
    assert np.allclose(given.named["nose_tip"], points68[30], atol=1e-3)
    assert np.allclose(given.outline, points68[:17], atol=1e-3)     # the jaw line, read once


def test_a_json_file_and_a_dict_give_named_points_only(tmp_path, points68):
    named = {n: [float(points68[i, 0]), float(points68[i, 1])] for n, i in IBUG68.items()}
    (tmp_path / "p.json").write_text(json.dumps(named))
    for given in (parse_landmarks(tmp_path / "p.json"), parse_landmarks(named)):
        assert given.inner is None and given.outline is None and given.named == named


def test_an_array_is_the_inner_points(points68):
    inner = points68[list(POINTS)]
    given = parse_landmarks(inner, (100, 100))
    assert given.inner is not None and np.array_equal(given.inner, inner)
    assert given.named["right_eye_outer"] == list(inner[0])
    assert parse_landmarks(given) is given
    assert given.outline is None                      # 51 points hold no outline


def test_an_array_of_68_is_the_inner_points_then_the_outline(tmp_path, points68):
    """The markers' order (MARKED): the same points as the iBUG .pts file gives."""
    assert len(MARKED) == 68 and sorted(MARKED) == list(range(68))
    assert MARKED == POINTS + OUTLINE
    given = parse_landmarks(points68[list(MARKED)], (100, 100))
    from_file = parse_landmarks(_pts(tmp_path / "a.pts", points68), (100, 100))
    np.testing.assert_allclose(given.inner, from_file.inner, atol=1e-3)
    np.testing.assert_allclose(given.outline, from_file.outline, atol=1e-3)
    assert given.named.keys() == from_file.named.keys()
    with pytest.raises(InvalidInput, match="not finite"):
        bad = points68[list(MARKED)]
        bad[60] = np.nan                              # an outline point
        parse_landmarks(bad)


def test_refusals_say_the_rule(tmp_path, points68):
    with pytest.raises(InvalidInput, match=r"\(51, 2\).*\(68, 2\)"):
        parse_landmarks(np.zeros((7, 2)))
    with pytest.raises(InvalidInput, match="not finite"):
        parse_landmarks(np.full((51, 2), np.nan))
    with pytest.raises(InvalidInput, match="does not exist"):
        parse_landmarks(tmp_path / "missing.pts")
    with pytest.raises(InvalidInput, match="68 iBUG points"):
        parse_landmarks(_pts(tmp_path / "short.pts", points68[:20]))
    with pytest.raises(InvalidInput, match="missing"):
        parse_landmarks({"nose_tip": [1, 2]})
    with pytest.raises(InvalidInput, match="outside"):
        parse_landmarks(points68[list(POINTS)] + 500, (100, 100))


def test_the_mirror_table_is_an_involution_that_swaps_the_named_sides():
    from core.landmarks.points import IBUG68_MIRROR
    m = np.array(IBUG68_MIRROR)
    assert sorted(m) == list(range(68)) and np.array_equal(m[m], np.arange(68))
    assert m[IBUG68["right_eye_outer"]] == IBUG68["left_eye_outer"]
    assert m[IBUG68["mouth_right"]] == IBUG68["mouth_left"]
    assert m[IBUG68["nose_tip"]] == IBUG68["nose_tip"]


def test_the_descents_mirror_tables_follow_the_68_point_table():
    """POINTS_MIRROR / OUTLINE_MIRROR: positions within POINTS / OUTLINE of each point's
    mirror partner; involutions, the seven names swapped side for side, the jaw reversed."""
    from core.landmarks.points import IBUG68_MIRROR, OUTLINE, OUTLINE_MIRROR, POINTS_MIRROR
    for table, ids in ((POINTS_MIRROR, POINTS), (OUTLINE_MIRROR, OUTLINE)):
        m = np.array(table)
        assert np.array_equal(m[m], np.arange(len(ids)))
        assert [ids[j] for j in m] == [IBUG68_MIRROR[i] for i in ids]
    assert POINTS_MIRROR[:7] == (3, 2, 1, 0, 5, 4, 6)
    assert OUTLINE_MIRROR == tuple(range(16, -1, -1))
