import numpy as np
import pytest

from core.errors import InvalidModelFile, MissingModelFile
from core.model.morphable_model import load_model


def test_model_arrays(model):
    assert model.n_vertices == 26719
    assert model.identity.dtype == np.float32 and model.identity.shape == (100, 26719, 3)
    assert len(model.expression_names) == 53
    assert model.triangles.shape[1] == 3 and model.triangles.max() < model.n_vertices
    assert set(model.landmark_vertices) == {"right_eye_outer", "right_eye_inner",
                                            "left_eye_inner", "left_eye_outer", "mouth_right",
                                            "mouth_left", "nose_tip"}
    # The subject's right eye is at model -x (image left), the nose in front.
    lv = model.landmark_vertices
    assert model.mean[lv["right_eye_outer"], 0] < 0 < model.mean[lv["left_eye_outer"], 0]
    assert model.mean[lv["nose_tip"], 2] > model.mean[lv["mouth_left"], 2]


def test_shape_is_linear(model, rng):
    c = rng.standard_normal(100)
    e = rng.uniform(0, 1, 53)
    direct = model.mean + np.tensordot(c, model.identity, 1) + np.tensordot(e, model.expression, 1)
    assert np.allclose(model.shape(c, e), direct, atol=1e-4)
    assert np.array_equal(model.shape(), model.mean)


def test_missing_model_file_says_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.delenv("LIKENESS_MODEL", raising=False)
    with pytest.raises(MissingModelFile) as err:
        load_model(tmp_path / "nope.npz")
    assert "nope.npz" in str(err.value) and "LIKENESS_MODEL" in str(err.value)


def test_environment_variable_is_used(tmp_path, monkeypatch):
    monkeypatch.setenv("LIKENESS_MODEL", str(tmp_path / "from_env.npz"))
    with pytest.raises(MissingModelFile, match="from_env.npz"):
        load_model()


def test_truncated_model_file(tmp_path, model):
    bad = tmp_path / "truncated.npz"
    bad.write_bytes(model.path.read_bytes()[:100_000])
    with pytest.raises(InvalidModelFile, match="damaged"):
        load_model(bad)


def test_foreign_npz(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    with pytest.raises(InvalidModelFile, match="not the ICT Face Model Light"):
        load_model(foreign)


def test_not_an_archive(tmp_path):
    text = tmp_path / "model.npz"
    text.write_text("hello")
    with pytest.raises(InvalidModelFile):
        load_model(text)


def test_the_last_model_is_kept_while_its_file_is_unchanged(tmp_path, model):
    """Loading the same unchanged file again gives the same model (and its derived arrays);
    another file, or the same file rewritten, is read afresh."""
    import os
    import shutil
    copy = tmp_path / "ict.npz"
    shutil.copy(model.path, copy)
    first = load_model(copy)
    assert load_model(copy) is first
    assert load_model(model.path) is not first
    again = load_model(copy)
    assert again is not first                       # only the last one is kept
    stat = copy.stat()
    os.utime(copy, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert load_model(copy) is not again
