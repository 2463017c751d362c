"""The corner network trainer's mix of synthetic crops (core.training.cnn.epoch_crops)."""

import numpy as np

from core.training.cnn import epoch_crops


def test_without_synthetic_crops_an_epoch_is_the_real_crops():
    grey = np.zeros((10, 200, 200), np.uint8)
    seven = np.random.default_rng(0).normal(size=(10, 7, 2))
    g, s, keep = epoch_crops(grey, seven, None, np.random.default_rng(1))
    assert g is grey and s is seven and keep is None


def test_a_share_of_each_epoch_is_synthetic_and_their_nose_is_dropped():
    rng = np.random.default_rng(0)
    grey = np.full((20, 200, 200), 1, np.uint8)
    seven = rng.normal(size=(20, 7, 2))
    gs = np.full((7, 200, 200), 2, np.uint8)
    ss = rng.normal(size=(7, 7, 2)) + 100
    g, s, keep = epoch_crops(grey, seven, (gs, ss, 0.25, 6), np.random.default_rng(1))
    assert len(g) == 20 and (g[:, 0, 0] == 2).sum() == 5    # the epoch keeps its size
    assert (s[:15] < 50).all() and (s[15:] > 50).all()
    assert len({tuple(r) for r in s[:15, 0]}) == 15           # real crops drawn without repeats
    keep = keep.reshape(20, 7)
    assert keep[:15].all() and keep[15:, :6].all() and not keep[15:, 6].any()
    _, _, keep7 = epoch_crops(grey, seven, (gs, ss, 0.25, 7), np.random.default_rng(1))
    assert keep7.all()


def test_evaluate_against_another_training_pairs_with_its_file(tmp_path):
    """``evaluate(..., against=DIR)`` (``--evaluate-against``): the reference is DIR's network,
    so a file scored against itself pairs to zero and against another file does not."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parents[1] / "landmarks"))
    from test_cnn_ensemble import POINTS, fixture_model, other_network, single_file
    from core.training.cnn import evaluate
    first, _ = fixture_model()
    a = single_file(tmp_path / "a", first, 0, 1)
    b = single_file(tmp_path / "b", other_network(first, 5), 1, 1)
    rng = np.random.default_rng(6)
    cache = tmp_path / "cache.npz"
    np.savez(cache, grey=rng.integers(0, 255, (4, 200, 200)).astype(np.uint8),
             points=POINTS + rng.normal(0, 2, (4, 7, 2)),
             truth=POINTS + rng.normal(0, 2, (4, 7, 2)))
    rows = {}
    for name, against in (("self", a), ("other", b)):
        lines = []
        evaluate(cache, str(a), lines.append, iterations=(1,), blends=(0.5,), against=str(against))
        rows[name] = lines[1]
    zero = "against the reference +0.00000 se 0.00000"
    assert zero in rows["self"] and zero not in rows["other"]
