"""Synthetic training crops of the descent's inner steps (core.training.descent_synthetic) and
the trainer's --synthetic option (core.training.descent): seeded, exact targets on the face in
the real targets' convention, and no change at share 0."""

import numpy as np
import pytest

from core.landmarks.points import POINTS
from core.training import descent as trainer
from core.training import descent_synthetic
from core.training.descent_synthetic import descent_crops
from core.training.synthetic_crops import SyntheticCropConfig

NOISE_ONLY = SyntheticCropConfig(photo_background=0.0)
NOSE = 6                    # POINTS index of the nose tip (iBUG 30)


@pytest.fixture(scope="module")
def crops():
    return descent_crops(8, seed=3, config=NOISE_ONLY, cache_dir=None, with_regions=True)


def test_crops_are_deterministic_by_seed_and_face_index():
    a = descent_crops(3, seed=11, config=NOISE_ONLY, cache_dir=None)
    b = descent_crops(2, seed=11, config=NOISE_ONLY, cache_dir=None)
    c = descent_crops(2, seed=12, config=NOISE_ONLY, cache_dir=None)
    assert a[0].shape == (3, 200, 200) and a[0].dtype == np.uint8
    assert a[1].shape == (3, len(POINTS), 2)
    np.testing.assert_array_equal(a[0][:2], b[0])
    np.testing.assert_array_equal(a[1][:2], b[1])
    assert np.abs(a[0][:2].astype(int) - c[0]).mean() > 5


def test_cache_returns_what_was_drawn(tmp_path):
    a = descent_crops(2, seed=5, config=NOISE_ONLY, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    b = descent_crops(2, seed=5, config=NOISE_ONLY, cache_dir=tmp_path)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def near(regions, point, kinds, radius):
    x, y = np.round(point).astype(int)
    window = regions[max(y - radius, 0):y + radius + 1, max(x - radius, 0):x + radius + 1]
    return bool(np.isin(window, kinds).any())


def test_targets_lie_on_the_rendered_face_framed_as_real_crops(crops):
    grey, points, regions = crops
    eye = np.linalg.norm(points[:, 3] - points[:, 0], axis=1)
    assert np.all((eye > 50) & (eye < 110))          # reference_square: 2.72 face extents
    assert np.all((points > 10) & (points < 190))
    assert np.all(points[:, 0, 0] < points[:, 3, 0])  # mirrored ones swap their points too
    lids = [POINTS.index(i) for i in (37, 38, 40, 41, 43, 44, 46, 47)]
    for p, r in zip(points, regions):
        assert near(r, p[NOSE], [1], 0)               # the nose tip on a skin pixel
        assert all(near(r, q, [1, 2, 3], 2) for q in p)   # every target on the face
        assert all(near(r, p[i], [2], 3) for i in lids)   # the lids at the eyeball


def test_targets_follow_the_measured_vertices_not_the_model_list():
    from core.model.morphable_model import load_model
    own = load_model().landmarks68[list(POINTS)]
    _, measured = descent_crops(6, seed=4, config=NOISE_ONLY, cache_dir=None)
    _, model = descent_crops(6, seed=4, config=NOISE_ONLY, cache_dir=None, vertices=own)
    # The table's nose tip lies 3 mm below the model's (about 2.5% of the face's height):
    # lower in every crop (y down), by more than a pixel on average.
    drop = measured[:, NOSE, 1] - model[:, NOSE, 1]
    assert np.all(drop > 0) and drop.mean() > 1.0
    # Points the table leaves on the model's vertex (the lids, iBUG 37) do not move beyond
    # the framing's change (the square follows the six corners, which move too).
    lid = POINTS.index(37)
    assert np.abs(measured[:, lid] - model[:, lid]).max() < 2.0


def fake_set(n, rng):
    """Random crops and plausible-looking points: (grey, inner, outline, people)."""
    base = rng.uniform(40, 160, (1, len(POINTS) + 17, 2))
    pts = base + rng.normal(0, 3, (n, len(POINTS) + 17, 2))
    grey = rng.integers(0, 256, (n, 200, 200)).astype(np.uint8)
    return grey, pts[:, :len(POINTS)], pts[:, len(POINTS):], np.array([f"p{i}" for i in range(n)])


def test_share_zero_gives_the_training_data_unchanged():
    rng = np.random.default_rng(0)
    ga = rng.integers(0, 256, (20, 200, 200)).astype(np.uint8)
    pa = rng.normal(100, 10, (20, len(POINTS), 2))
    gi, pi, record = trainer.with_synthetic(ga, pa, 10, 0.0)
    assert gi is ga and pi is pa and record == {"share": 0.0}


def test_a_share_replaces_augmented_copies_only_and_is_seeded():
    rng = np.random.default_rng(0)
    ga = rng.integers(0, 256, (20, 200, 200)).astype(np.uint8)
    pa = rng.normal(100, 10, (20, len(POINTS), 2))
    fake = (np.zeros((5, 200, 200), np.uint8), np.zeros((5, len(POINTS), 2)))
    gi, pi, record = trainer.with_synthetic(ga, pa, 10, 0.25, seed=3, crops=fake)
    again = trainer.with_synthetic(ga, pa, 10, 0.25, seed=3, crops=fake)
    np.testing.assert_array_equal(gi, again[0])
    replaced = np.nonzero((pi != pa).any(axis=(1, 2)))[0]
    assert len(replaced) == 5 and replaced.min() >= 10 and record["faces"] == 5
    np.testing.assert_array_equal(gi[:10], ga[:10])
    keep = np.setdiff1d(np.arange(20), replaced)
    np.testing.assert_array_equal(gi[keep], ga[keep])
    assert (gi[replaced] == 0).all() and ga.any()     # the input arrays are not changed
    with pytest.raises(ValueError):
        trainer.with_synthetic(ga, pa, 10, 0.6, crops=fake)


def test_a_tiny_training_with_synthetic_faces_runs_to_its_end(tmp_path, monkeypatch):
    """The whole train() path (data, synthetic share, both step sets, metadata, saving,
    loading) on 40 random crops, with a zero ridge solution standing in for the solve."""
    from core.io.storage import load_weights
    from core.landmarks.descent import READABLE_VERSIONS, REMAKE, WEIGHTS_NAME
    data = fake_set(40, np.random.default_rng(1))
    monkeypatch.setattr(trainer, "outline_set", lambda convention=True: data)
    monkeypatch.setattr(trainer, "fit_ridge",
                        lambda x, y, ridge: (np.zeros((x.shape[1], y.shape[1])),
                                             y.mean(axis=0)))
    drawn = []

    def fake_crops(k, seed=0, log=None):
        drawn.append((k, seed))
        g, p, _, _ = fake_set(k, np.random.default_rng(seed))
        return g, p
    monkeypatch.setattr(descent_synthetic, "descent_crops", fake_crops)
    plain = tmp_path / "plain"
    mixed = tmp_path / "mixed"
    trainer.train(plain, log=lambda s: None)
    trainer.train(mixed, log=lambda s: None, synthetic=0.25, synthetic_seed=2,
                  outline_from=plain)
    assert drawn == [(20, 2)]                          # 0.25 of 40 crops + 40 copies
    a, meta_a = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, plain, REMAKE)
    b, meta_b = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, mixed, REMAKE)
    assert meta_a["synthetic"] == {"share": 0.0} and meta_a["command"] == trainer.COMMAND
    assert meta_b["synthetic"]["share"] == 0.25 and meta_b["synthetic"]["faces"] == 20
    assert "--synthetic 0.25 --synthetic-seed 2 --outline-from" in meta_b["command"]
    for k in a:
        if k.startswith("outline"):
            np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["offsets"], b["offsets"])   # the inner steps saw other data
    from core.landmarks.descent import load_descent_model
    assert load_descent_model(mixed).outline_steps is not None
