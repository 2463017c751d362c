"""Inexact steps of the analysis-by-synthesis fit (``core.fitting.synthesis``): the colour
term's Jacobian narrowed before the shape's Gauss-Newton step, so that the photo's pixels
move only some of the parameters (``SynthesisConfig.expressions_lips_cm``,
``identity_unseen``).  The total cost still measures every term, and a step that raises it
is refused.

Both take the iteration's residual blocks [(r, w, J[, robust cost])] (the colour term's
block last, with its robust cost) and return them with the colour block's J replaced."""

import numpy as np

from .synthesis_band import near_points

__all__ = ["expressions_out", "identity_unseen"]


def expressions_out(problem, blocks, fixed):
    """The blocks with the colour term's rows of the samples within
    ``config.expressions_lips_cm`` of the lips' points (iBUG 48-67, mean face) taken off the
    expression weights' columns: those samples do not move the expressions in the step (the
    total cost still measures them)."""
    if _colour(blocks) is None:
        return blocks
    near = near_points(problem.model, fixed["samples"], range(48, 68),
                       problem.config.expressions_lips_cm)
    if not near.any():
        return blocks
    o = problem.offsets
    Jm = _colour(blocks).copy()
    rows = np.repeat(near, 3)                      # the residual's three channels per sample
    Jm[np.ix_(rows, np.arange(o[1], o[2]))] = 0.0
    return _with_colour(blocks, Jm)


def identity_unseen(problem, blocks, ratio):
    """The blocks with the colour term's identity columns Jc (rows of the last block, when it
    is the colour term's) replaced by Jc V_u V_u^T: V_u (K,u) the right singular vectors of
    the point blocks' weighted identity Jacobian Jp = diag(sqrt(w)) J[:, identity] (the
    inner points and the outline, each row times the square root of its weight, so
    Jp^T Jp is their Gauss-Newton information on c) whose squared singular value is below
    ``ratio`` times the prior's precision (||c||^2: 1 in the Gauss-Newton terms of
    ``synthesis._normal_equations``), and the directions Jp does not reach at all (s = 0).
    The points' blocks are returned as they are; so the colour term moves the identity only
    where the points determine it less than the prior does (an inexact step: the total
    cost still measures everything)."""
    if _colour(blocks) is None:
        return blocks
    o = problem.offsets
    ident = np.arange(o[0], o[1])
    Jp = np.concatenate([blk[2][:, ident] * np.sqrt(blk[1])[:, None]
                         for blk in blocks[:-1] if len(blk) == 3 and blk[2] is not None])
    _, s, Vt = np.linalg.svd(Jp, full_matrices=True)
    s2 = np.zeros(len(ident))
    s2[:len(s)] = s ** 2
    Vu = Vt[s2 < ratio].T                          # (K,u) the unseen directions
    Jm = _colour(blocks).copy()
    Jm[:, ident] = (Jm[:, ident] @ Vu) @ Vu.T
    return _with_colour(blocks, Jm)


def _colour(blocks):
    """The colour term's Jacobian (the last block's, when it has a robust cost), or None: no
    colour block this iteration."""
    last = blocks[-1]
    return last[2] if len(last) == 4 else None


def _with_colour(blocks, J):
    """The blocks with the colour block's Jacobian replaced by J."""
    r, w, _, rho = blocks[-1]
    return blocks[:-1] + [(r, w, J, rho)]
