"""The trainer's --synthetic-skip (core.training.descent): the masked ridge solve equals the
solve on the real rows alone for the masked outputs and the plain solve for the others; share
0 goes through the unmasked solve exactly as before; a tiny training with skipped groups runs
to its end."""

import numpy as np
import pytest

from core.landmarks.points import POINTS
from core.training import descent as trainer
from core.training import descent_synthetic


def reference_ridge(x, y, ridge, chunk=4096):
    """fit_ridge as it was before the rows/outputs option (session 16), for the share-0 check."""
    mx, my = x.mean(axis=0, dtype=np.float64), y.mean(axis=0)
    a = np.zeros((x.shape[1],) * 2)
    b = np.zeros((x.shape[1], y.shape[1]))
    for i in range(0, len(x), chunk):
        xc = x[i:i + chunk] - mx
        a += xc.T @ xc
        b += xc.T @ (y[i:i + chunk] - my)
    a[np.diag_indices_from(a)] += ridge * len(x)
    w = np.linalg.solve(a, b)
    return w, my - mx @ w


def problem(seed=0, n=700, f=12, d=6):
    rng = np.random.default_rng(seed)
    x = (rng.normal(0, 1, (n, f)) + rng.normal(0, 3, f)).astype(np.float32)
    y = x.astype(np.float64) @ rng.normal(0, 1, (f, d)) + rng.normal(0, 0.5, (n, d))
    rows = rng.random(n) < 0.7
    # The other rows follow another rule for the masked outputs (as the synthetic crops'
    # nose does): the masked solve must not see them.
    y[~rows, 1] += 5 + 2 * x[~rows, 0]
    return x, y, rows


@pytest.mark.parametrize("chunk", [4096, 97])
def test_masked_outputs_equal_the_solve_on_their_rows_alone(chunk):
    x, y, rows = problem()
    outputs = [1, 4]
    w, b = trainer.fit_ridge(x, y, 0.05, chunk=chunk, rows=rows, outputs=outputs)
    w_r, b_r = trainer.fit_ridge(x[rows], y[rows], 0.05, chunk=chunk)
    w_a, b_a = trainer.fit_ridge(x, y, 0.05, chunk=chunk)
    np.testing.assert_allclose(w[:, outputs], w_r[:, outputs], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(b[outputs], b_r[outputs], rtol=1e-9, atol=1e-11)
    others = [0, 2, 3, 5]
    np.testing.assert_array_equal(w[:, others], w_a[:, others])
    np.testing.assert_array_equal(b[others], b_a[others])
    # and the rows alone differ from all rows where the other rows follow another rule
    assert np.abs(w_a[:, 1] - w_r[:, 1]).max() > 0.1


def test_no_mask_is_the_solve_as_before_bit_for_bit():
    x, y, rows = problem(1)
    want = reference_ridge(x, y, 0.02, chunk=97)
    for kw in ({}, dict(rows=np.ones(len(x), bool), outputs=[0, 1]),
               dict(rows=rows, outputs=[]), dict(rows=rows)):
        got = trainer.fit_ridge(x, y, 0.02, chunk=97, **kw)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_skip_points_names_the_nose_groups():
    groups, ibug, index = trainer.skip_points("tip,bridge")
    assert groups == ["tip", "bridge"] and ibug == [27, 28, 29, 30]
    assert [POINTS[i] for i in index] == ibug
    assert trainer.skip_points("") == ([], [], [])
    with pytest.raises(ValueError):
        trainer.skip_points("nose")


def fake_set(n, rng):
    """Random crops and plausible-looking points: (grey, inner, outline, people)."""
    base = rng.uniform(40, 160, (1, len(POINTS) + 17, 2))
    pts = base + rng.normal(0, 3, (n, len(POINTS) + 17, 2))
    grey = rng.integers(0, 256, (n, 200, 200)).astype(np.uint8)
    return grey, pts[:, :len(POINTS)], pts[:, len(POINTS):], np.array([f"p{i}" for i in range(n)])


@pytest.fixture()
def tiny(monkeypatch):
    """train() on 30 random crops (no faces68, no renders): the data and the synthetic crops
    faked; the real ridge solve, on the first 64 descriptor columns only (a small, quick
    problem that still depends on the crops)."""
    data = fake_set(30, np.random.default_rng(1))
    monkeypatch.setattr(trainer, "outline_set", lambda convention=True: data)
    calls = []
    real_fit = trainer.fit_ridge

    def small_fit(x, y, ridge, **kw):
        calls.append(sorted(kw))
        w, b = real_fit(np.ascontiguousarray(x[:, :64]), y, ridge, **kw)
        full = np.zeros((x.shape[1], y.shape[1]))
        full[:64] = w
        return full, b
    monkeypatch.setattr(trainer, "fit_ridge", small_fit)

    def fake_crops(k, seed=0, log=None):
        g, p, _, _ = fake_set(k, np.random.default_rng(seed + 100))
        p[:, POINTS.index(30), 1] += 6.0          # the synthetic nose tip lower
        return g, p
    monkeypatch.setattr(descent_synthetic, "descent_crops", fake_crops)
    return calls


def test_share_zero_gives_the_arrays_of_the_unmasked_solve(tmp_path, tiny, monkeypatch):
    from core.io.storage import load_weights
    from core.landmarks.descent import READABLE_VERSIONS, REMAKE, WEIGHTS_NAME
    trainer.train(tmp_path / "now", log=lambda s: None)
    assert tiny and all(kw == [] for kw in tiny)   # no rows / outputs reach the solve
    # the same training with the solve as it was before the option: the same arrays
    monkeypatch.setattr(trainer, "fit_ridge",
                        lambda x, y, ridge: (lambda w, b: (np.pad(w, ((0, x.shape[1] - 64),
                                                                      (0, 0))), b))(
                            *reference_ridge(np.ascontiguousarray(x[:, :64]), y, ridge)))
    trainer.train(tmp_path / "before", log=lambda s: None)
    a, _ = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "now", REMAKE)
    b, _ = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "before", REMAKE)
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    with pytest.raises(ValueError):
        trainer.train(tmp_path / "x", log=lambda s: None, synthetic_skip="tip")


def test_a_tiny_training_skipping_the_nose_runs_to_its_end(tmp_path, tiny):
    from core.io.storage import load_weights
    from core.landmarks.descent import READABLE_VERSIONS, REMAKE, WEIGHTS_NAME, load_descent_model
    trainer.train(tmp_path / "plain", log=lambda s: None)
    trainer.train(tmp_path / "mix", log=lambda s: None, synthetic=0.25, synthetic_seed=2,
                  outline_from=tmp_path / "plain")
    del tiny[:]
    trainer.train(tmp_path / "skip", log=lambda s: None, synthetic=0.25, synthetic_seed=2,
                  outline_from=tmp_path / "plain", synthetic_skip="tip,bridge")
    assert tiny == [["outputs", "rows"]] * len(trainer.CELLS)   # the inner steps only
    m, _ = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "mix", REMAKE)
    s, meta = load_weights(WEIGHTS_NAME, READABLE_VERSIONS, tmp_path / "skip", REMAKE)
    assert meta["synthetic"]["skip"]["ibug"] == [27, 28, 29, 30]
    assert "--synthetic-seed 2 --synthetic-skip tip,bridge --outline-from" in meta["command"]
    off_m, off_s = m["offsets"].reshape(len(trainer.CELLS), -1, 2), \
        s["offsets"].reshape(len(trainer.CELLS), -1, 2)
    skipped = [POINTS.index(i) for i in (27, 28, 29, 30)]
    kept = [i for i in range(len(POINTS)) if i not in skipped]
    # the other points' first step is the mix's; the skipped ones' learned without the
    # synthetic crops' lower nose tip
    np.testing.assert_array_equal(off_s[0, kept], off_m[0, kept])
    assert not np.allclose(off_s[0, POINTS.index(30)], off_m[0, POINTS.index(30)])
    assert load_descent_model(tmp_path / "skip").outline_steps is not None
