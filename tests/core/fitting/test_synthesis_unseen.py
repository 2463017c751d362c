"""The analysis-by-synthesis with the colour term confined to the identity directions the
points do not determine (``SynthesisConfig.identity_unseen``)."""

from types import SimpleNamespace

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import synthesis as S
from core.fitting import synthesis_steps as steps


def _hand_made(rng):
    """(problem, blocks, V, s2, w): a problem stand-in with offsets for 6 identity columns
    and 4 others; a point block whose weighted identity Jacobian has right singular vectors
    V (columns) and squared singular values s2 (two of them 0), a second point block (the
    outline's) of zeros, and a colour block (r, w, J, cost) of random numbers."""
    K, P = 6, 10
    V, _ = np.linalg.qr(rng.normal(size=(K, K)))
    s2 = np.array([10.0, 2.0, 0.5, 0.1, 0.0, 0.0])
    U, _ = np.linalg.qr(rng.normal(size=(8, 8)))
    w = np.full(8, 4.0)                           # the rows' weight: J is Jp / sqrt(w)
    Jp = U[:, :K] @ np.diag(np.sqrt(s2)) @ V.T
    J = np.zeros((8, P))
    J[:, :K] = Jp / np.sqrt(w)[:, None]
    J[:, K:] = rng.normal(size=(8, P - K))
    points = (rng.normal(size=8), w, J)
    outline = (rng.normal(size=4), np.ones(4), np.zeros((4, P)))
    colour = (rng.normal(size=30), np.full(30, 0.5), rng.normal(size=(30, P)), 7.0)
    problem = SimpleNamespace(offsets=np.array([0, K, K + 1, K + 2, K + 3, K + 4, K + 4,
                                                P]))
    return problem, [points, outline, colour], V, s2, w


def test_the_colour_rows_lose_exactly_the_seen_directions(rng):
    problem, blocks, V, s2, _ = _hand_made(rng)
    out = steps.identity_unseen(problem, blocks, 1.0)          # seen: s2 10 and 2
    assert out[0] is blocks[0] and out[1] is blocks[1]      # the points' blocks unchanged
    J0, J1 = blocks[2][2], out[2][2]
    seen, unseen = V[:, s2 >= 1.0], V[:, s2 < 1.0]
    assert np.abs(J0[:, :6] @ seen).max() > 0.1
    assert np.allclose(J1[:, :6] @ seen, 0.0, atol=1e-12)
    assert np.allclose(J1[:, :6] @ unseen, J0[:, :6] @ unseen, atol=1e-12)
    assert np.array_equal(J1[:, 6:], J0[:, 6:])              # the other columns as they were
    assert out[2][0] is blocks[2][0] and out[2][1] is blocks[2][1] and out[2][3] == 7.0
    # The ratio counts the rows' weights: at 0.3 the s2 0.5 direction is seen too; at 20
    # nothing is, and the colour block is left whole.
    J3 = steps.identity_unseen(problem, blocks, 0.3)[2][2]
    assert np.allclose(J3[:, :6] @ V[:, :3], 0.0, atol=1e-12)
    assert np.allclose(J3[:, :6] @ V[:, 3:], J0[:, :6] @ V[:, 3:], atol=1e-12)
    assert np.allclose(steps.identity_unseen(problem, blocks, 20.0)[2][2], J0, atol=1e-12)


def test_no_colour_block_nothing_changes(rng):
    problem, blocks, _, _, _ = _hand_made(rng)
    assert steps.identity_unseen(problem, blocks[:2], 1.0) == blocks[:2]


def test_identity_unseen_config():
    with pytest.raises(InvalidInput, match="identity_unseen"):
        S.SynthesisConfig(identity_unseen=-1.0)
    assert S.SynthesisConfig().identity_unseen == 0.0


def test_identity_unseen_changes_the_fit_and_never_raises_the_cost(model, colour,
                                                                    small_synthesis):
    face, q, ids, start, small = small_synthesis(model, colour, 13)
    whole = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**small),
                            colour=colour)
    off = S.fit_synthesis(face.image, start, q, ids, model,
                          S.SynthesisConfig(**small, identity_unseen=0.0), colour=colour)
    assert np.array_equal(off.identity, whole.identity)
    for ratio in (1.0, 3.0):
        fit = S.fit_synthesis(face.image, start, q, ids, model,
                              S.SynthesisConfig(**small, identity_unseen=ratio), colour=colour)
        assert not np.array_equal(fit.identity, whole.identity)
        assert fit.cost <= fit.cost_start
