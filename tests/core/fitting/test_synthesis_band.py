"""The image term's skin without the band along the jaw (``SynthesisConfig.jaw_band_cm``,
``core.fitting.synthesis_band``)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import synthesis as S
from core.fitting.synthesis_band import jaw_band, without_jaw_band
from core.fitting.synthesis_cost import skin_vertices


def _polyline_distance(points, line):
    d = np.full(len(points), np.inf)
    for a, b in zip(line[:-1], line[1:]):
        t = np.clip((points - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        d = np.minimum(d, np.linalg.norm(points - (a + t[:, None] * (b - a)), axis=1))
    return d


def test_the_band_is_near_or_beneath_the_jaw_line(model):
    skin = skin_vertices(model)
    X = model.mean[skin].astype(np.float64)
    J = model.mean[model.landmarks68[:17]].astype(np.float64)
    band = jaw_band(model, skin, 1.5)
    d = _polyline_distance(X, J)
    assert band[d < 1.5].all()                           # everything near the line is out
    kept = X[~band]
    # What is kept lies above the jaw line: every kept vertex over the chin's x range is
    # higher than the chin point, and none is within the band.
    assert (_polyline_distance(kept, J) >= 1.5).all()
    chin = np.abs(kept[:, 0] - J[8, 0]) < 1.0
    assert (kept[chin, 1] > J[8, 1]).all()
    # The band is the lower face only: the nose tip and the eyes' region stay in.
    nose = model.landmarks68[30]
    assert not jaw_band(model, np.array([nose]), 1.5)[0]
    assert 0.05 < band.mean() < 0.4
    wider = jaw_band(model, skin, 3.0)
    assert wider[band].all() and wider.sum() > band.sum()


def test_no_band_keeps_every_skin_vertex_and_the_fit_unchanged(model, colour, small_synthesis):
    skin = skin_vertices(model)
    assert np.array_equal(without_jaw_band(model, skin, 0.0), skin)
    with pytest.raises(InvalidInput, match="jaw_band_cm"):
        S.SynthesisConfig(jaw_band_cm=-1.0)
    face, q, ids, start, small = small_synthesis(model, colour, 7)
    plain = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**small),
                            colour=colour)
    banded = S.fit_synthesis(face.image, start, q, ids, model,
                             S.SynthesisConfig(**small, jaw_band_cm=2.0), colour=colour)
    # Off by default (0: the skin as before, the same sample order); a band samples none of
    # its vertices, where the plain fit does, and never returns a worse total cost.
    assert S.SynthesisConfig().jaw_band_cm == 0.0
    out = jaw_band(model, skin, 2.0)
    assert not np.isin(banded.samples, skin[out]).any()
    assert np.isin(plain.samples, skin[out]).any()
    assert banded.cost <= banded.cost_start


def test_the_band_alone_is_the_complement(model):
    skin = skin_vertices(model)
    out = without_jaw_band(model, skin, 2.0)
    only = without_jaw_band(model, skin, 2.0, only=True)
    assert len(out) + len(only) == len(skin) and not np.isin(out, only).any()
    assert jaw_band(model, only, 2.0).all()
    with pytest.raises(InvalidInput, match="jaw_band_only"):
        S.SynthesisConfig(jaw_band_only=1)


def test_the_nose_is_kept_out_within_its_radius(model):
    from core.fitting.synthesis_band import image_skin, near_nose
    skin = skin_vertices(model)
    X = model.mean[skin].astype(np.float64)
    N = model.mean[model.landmarks68[27:36]].astype(np.float64)
    d = np.min(np.linalg.norm(X[:, None] - N[None], axis=2), 1)
    assert np.array_equal(near_nose(model, skin, 1.2), d < 1.2)
    kept = image_skin(model, skin, S.SynthesisConfig(nose_cm=1.2))
    assert len(kept) == (d >= 1.2).sum() and not near_nose(model, kept, 1.2).any()
    assert np.array_equal(image_skin(model, skin, S.SynthesisConfig()), skin)
    both = image_skin(model, skin, S.SynthesisConfig(nose_cm=1.2, jaw_band_cm=1.0))
    assert not jaw_band(model, both, 1.0).any() and not near_nose(model, both, 1.2).any()
    with pytest.raises(InvalidInput, match="nose_cm"):
        S.SynthesisConfig(nose_cm=-0.5)


def test_the_lips_are_kept_out_within_their_radius(model):
    from core.fitting.synthesis_band import image_skin, near_points
    skin = skin_vertices(model)
    X = model.mean[skin].astype(np.float64)
    L = model.mean[model.landmarks68[48:68]].astype(np.float64)
    d = np.min(np.linalg.norm(X[:, None] - L[None], axis=2), 1)
    kept = image_skin(model, skin, S.SynthesisConfig(lips_cm=1.0))
    assert len(kept) == (d >= 1.0).sum() and not near_points(model, kept, range(48, 68), 1.0).any()
    with pytest.raises(InvalidInput, match="lips_cm"):
        S.SynthesisConfig(lips_cm=-1.0)
