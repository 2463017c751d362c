"""The synthetic crops' nose rule (core.training.descent_synthetic ``nose``, the trainer's
--synthetic-nose): the faces' geometry replayed without rendering, the crop map, the default
giving the old targets exactly, "model" moving only the tip and the bridge."""

import numpy as np
import pytest

from core.landmarks.points import POINTS, POINTS_MIRROR
from core.training import descent as trainer
from core.training import descent_synthetic
from core.training.descent_synthetic import (MODEL_NOSE, crop_map, descent_crops,
                                             nose_vertices)
from core.training.synthetic_crops import SyntheticCropConfig, face_geometry, render_face

NOISE_ONLY = SyntheticCropConfig(photo_background=0.0)
NOSE = [POINTS.index(i) for i in MODEL_NOSE]


@pytest.fixture(scope="module")
def model():
    from core.model.morphable_model import load_model
    return load_model()


def test_face_geometry_is_the_rendered_face(model):
    from core.fitting.synthesis import colour_model_or_standin
    colour = colour_model_or_standin(model)
    for seed in ([4, 0], [4, 1], [9, 7]):
        r = render_face(model, colour, np.random.default_rng(seed), NOISE_ONLY)
        X, pose = face_geometry(model, np.random.default_rng(seed), NOISE_ONLY)
        np.testing.assert_array_equal(X, r.face.vertices)
        np.testing.assert_array_equal(pose.rotation, r.face.pose.rotation)
        np.testing.assert_array_equal(pose.translation, r.face.pose.translation)
        assert pose.scale == r.face.pose.scale


def test_nose_vertices_change_only_the_tip_and_bridge(model):
    ids = np.arange(len(POINTS)) + 100
    np.testing.assert_array_equal(nose_vertices(model, ids, "table"), ids)
    out = nose_vertices(model, ids, "model")
    assert sorted(np.flatnonzero(out != ids)) == sorted(NOSE)
    np.testing.assert_array_equal(out[NOSE], model.landmarks68[list(MODEL_NOSE)])
    with pytest.raises(ValueError):
        nose_vertices(model, ids, "view")


@pytest.mark.parametrize("mirrored", [False, True])
def test_crop_map_carries_a_hand_made_similarity_and_its_mirror(mirrored):
    rng = np.random.default_rng(2)
    original = rng.uniform(100, 400, (len(POINTS), 2))
    angle, zoom, shift = 0.1, 0.37, np.array([-20.0, 15.0])
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])

    def crop_of(p):
        q = p @ R.T * zoom + shift
        if mirrored:
            q = q[list(POINTS_MIRROR)]
            q[:, 0] = 199 - q[:, 0]
        return q
    apply = crop_map(original, crop_of(original), POINTS_MIRROR)
    other = rng.uniform(100, 400, (len(POINTS), 2))
    np.testing.assert_allclose(apply(other), crop_of(other), atol=1e-9)
    bent = crop_of(original)
    bent[5] += 3.0                                     # no longer a similarity
    with pytest.raises(ValueError):
        crop_map(original, bent, POINTS_MIRROR)


def test_default_is_the_old_targets_and_model_moves_only_the_nose(model, tmp_path):
    from core.landmarks.vertices import measured_vertices
    old = descent_crops(5, seed=6, config=NOISE_ONLY, cache_dir=tmp_path)
    table = descent_crops(5, seed=6, config=NOISE_ONLY, cache_dir=tmp_path, nose="table")
    np.testing.assert_array_equal(old[0], table[0])
    np.testing.assert_array_equal(old[1], table[1])
    grey, moved = descent_crops(5, seed=6, config=NOISE_ONLY, cache_dir=tmp_path, nose="model")
    assert len(list(tmp_path.glob("*.npz"))) == 1      # the same crops, no new cache
    np.testing.assert_array_equal(grey, old[0])
    others = [k for k in range(len(POINTS)) if k not in NOSE]
    np.testing.assert_array_equal(moved[:, others], old[1][:, others])
    # the faces rendered directly with the model's nose vertices: the framing follows the
    # six corners, which did not change, so the same crops and these targets
    direct = descent_crops(5, seed=6, config=NOISE_ONLY, cache_dir=None,
                           vertices=nose_vertices(model, measured_vertices(model), "model"))
    np.testing.assert_array_equal(direct[0], grey)
    np.testing.assert_allclose(direct[1], moved, atol=1e-9)
    # the model's tip lies above the table's (3 mm on the mean face) in every crop (y down)
    tip = POINTS.index(30)
    rise = old[1][:, tip, 1] - moved[:, tip, 1]
    assert np.all(rise > 0.5) and rise.mean() > 1.5


def fake_set(n, rng):
    base = rng.uniform(40, 160, (1, len(POINTS) + 17, 2))
    pts = base + rng.normal(0, 3, (n, len(POINTS) + 17, 2))
    grey = rng.integers(0, 256, (n, 200, 200)).astype(np.uint8)
    return grey, pts[:, :len(POINTS)], pts[:, len(POINTS):], np.array([f"p{i}" for i in range(n)])


def test_the_trainer_passes_the_rule_and_records_it(tmp_path, monkeypatch):
    from core.io.storage import load_weights
    from core.landmarks.descent import READABLE_VERSIONS, REMAKE, WEIGHTS_NAME
    data = fake_set(40, np.random.default_rng(1))
    monkeypatch.setattr(trainer, "outline_set", lambda convention=True: data)
    monkeypatch.setattr(trainer, "fit_ridge",
                        lambda x, y, ridge, **kw: (np.zeros((x.shape[1], y.shape[1])),
                                                   y.mean(axis=0)))
    drawn = []

    def fake_crops(k, seed=0, log=None, **kw):
        drawn.append(kw)
        g, p, _, _ = fake_set(k, np.random.default_rng(seed))
        return g, p
    monkeypatch.setattr(descent_synthetic, "descent_crops", fake_crops)
    trainer.train(tmp_path / "plain", log=lambda s: None)
    trainer.train(tmp_path / "table", log=lambda s: None, synthetic=0.25,
                  outline_from=tmp_path / "plain")
    trainer.train(tmp_path / "model", log=lambda s: None, synthetic=0.25,
                  outline_from=tmp_path / "plain", synthetic_nose="model")
    assert drawn == [{}, {"nose": "model"}]            # the default calls as before
    _, meta_t = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "table", REMAKE)
    _, meta_m = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "model", REMAKE)
    assert "--synthetic-nose" not in meta_t["command"]
    assert meta_t["synthetic"]["nose"]["rule"] == "table"
    assert "--synthetic-seed 0 --synthetic-nose model --outline-from" in meta_m["command"]
    assert meta_m["synthetic"]["nose"] == {
        "rule": "model", "points_ibug": [27, 28, 29, 30],
        "convention": meta_m["synthetic"]["nose"]["convention"]}
    assert "landmark vertices" in meta_m["synthetic"]["nose"]["convention"]
    with pytest.raises(ValueError):
        trainer.train(tmp_path / "x", log=lambda s: None, synthetic_nose="model")
    with pytest.raises(ValueError):
        trainer.with_synthetic(data[0], data[1], 20, 0.25, nose="view")
