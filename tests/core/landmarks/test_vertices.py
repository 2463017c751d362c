"""Which model vertex each inner point is fitted on (core.landmarks.vertices): the model's
list, the shipped table, and the pipeline's choice between them."""

import json

import numpy as np
import pytest

from conftest import SMOKE
from core.errors import InvalidInput, InvalidModelFile, UnsupportedVersion
from core.landmarks import vertices
from core.landmarks.points import POINTS
from core.landmarks.vertices import POINT_VERTICES, inner_vertices, measured_vertices
from core.pipeline import ReconstructionConfig, reconstruct

PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
PTS = SMOKE / "eos_lfpw" / "image_0010.pts"


def _table(model, path, ids, **changes):
    own = [int(v) for v in model.landmarks68[list(POINTS)]]
    data = {"format": "point_vertices", "format_version": 1, "convention": "test",
            "vertices": [int(v) for v in ids], "model_vertices": own,
            "n_vertices": model.n_vertices, **changes}
    path.write_text(json.dumps(data))
    return path


def test_model_choice_is_the_models_own_list(model):
    np.testing.assert_array_equal(inner_vertices(model, "model"),
                                  model.landmarks68[list(POINTS)])


def test_the_shipped_table_names_its_convention_and_fits_the_model(model):
    data = json.loads(POINT_VERTICES.read_text())
    assert data["format"] == "point_vertices" and data["format_version"] == 1
    assert "faces68" in data["convention"] and "model's convention" in data["convention"]
    assert data["command"].startswith("python -m core.training.point_vertices")
    ids = inner_vertices(model, "measured")
    assert ids.shape == (51,) and ids.dtype == np.int64
    lo, hi = model.regions["face"]
    assert ((ids >= lo) & (ids < hi)).all()
    assert len(data["per_point"]) == 51


def test_a_table_for_another_model_or_version_is_refused(model, tmp_path):
    ids = model.landmarks68[list(POINTS)]
    with pytest.raises(InvalidModelFile, match="another face model"):
        measured_vertices(model, _table(model, tmp_path / "a.json", ids, n_vertices=5000))
    with pytest.raises(UnsupportedVersion, match="version 1"):
        measured_vertices(model, _table(model, tmp_path / "b.json", ids, format_version=2))
    with pytest.raises(InvalidInput, match="point_vertices"):
        ReconstructionConfig(point_vertices="dlib")


@pytest.fixture(scope="module")
def moved(model, tmp_path_factory):
    """A table with the nose tip and a brow point on other vertices."""
    ids = model.landmarks68[list(POINTS)].copy()
    ids[POINTS.index(30)], ids[POINTS.index(19)] = 4553, 439
    return ids, _table(model, tmp_path_factory.mktemp("pv") / "pv.json", ids)


def test_the_pipeline_fits_found_points_on_the_table_when_asked(model, moved, monkeypatch):
    ids, path = moved
    monkeypatch.setattr(vertices, "POINT_VERTICES", path)
    on = reconstruct(PHOTO, None, ReconstructionConfig(point_vertices="measured"), model=model)
    np.testing.assert_array_equal(on.fit_vertices, ids)
    off = reconstruct(PHOTO, None, ReconstructionConfig(), model=model)
    np.testing.assert_array_equal(off.fit_vertices, model.landmarks68[list(POINTS)])
    np.testing.assert_allclose(on.fit_points, off.fit_points)       # the same points found
    assert np.abs(on.vertices - off.vertices).max() > 1e-4          # fitted another way


def test_given_points_are_fitted_on_the_models_list(model, moved, monkeypatch):
    monkeypatch.setattr(vertices, "POINT_VERTICES", moved[1])
    r = reconstruct(PHOTO, PTS, ReconstructionConfig(point_vertices="measured"), model=model)
    np.testing.assert_array_equal(r.fit_vertices, model.landmarks68[list(POINTS)])
