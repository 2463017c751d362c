"""The analysis-by-synthesis with some expression shapes held at the start's weights
(``SynthesisConfig.held_expressions``)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS
from core.fitting import synthesis as S
from core.fitting import synthesis_steps as steps

JAW = ("jawOpen", "jawLeft", "jawRight")


def test_held_expressions_keep_the_start_weights(model, colour, small_synthesis):
    with pytest.raises(InvalidInput, match="held_expressions"):
        S.SynthesisConfig(held_expressions="jawOpen")
    assert S.SynthesisConfig().held_expressions == ()
    face, q, ids, start, small = small_synthesis(model, colour, 13)
    names = list(model.expression_names)
    held = [names.index(n) for n in JAW]
    free = [names.index(n) for n in OBSERVABLE_EXPRESSIONS if n not in JAW]
    fit = S.fit_synthesis(face.image, start, q, ids, model,
                          S.SynthesisConfig(**small, held_expressions=JAW), colour=colour)
    assert np.array_equal(fit.expression[held], start.expression[held])
    assert not np.array_equal(fit.expression[free], start.expression[free])
    assert fit.cost <= fit.cost_start


def test_expressions_kept_out_of_the_image_term_near_the_lips(model, colour, small_synthesis):
    """expressions_lips_cm: the colour term's rows of the samples near the lips lose their
    expression columns (and only those); on, the fit changes and never raises the cost."""
    from core.fitting.synthesis_band import near_points
    from core.fitting.synthesis_cost import _Problem, _State
    from core.texture.shading import N_SH
    with pytest.raises(InvalidInput, match="expressions_lips_cm"):
        S.SynthesisConfig(expressions_lips_cm=-1.0)
    assert S.SynthesisConfig().expressions_lips_cm == 0.0
    face, q, ids, start, small = small_synthesis(model, colour, 13)
    names = list(model.expression_names)
    cfg = S.SynthesisConfig(**small, expressions_lips_cm=2.0)
    problem = _Problem(model, colour, q, ids, None, cfg,
                       [names.index(n) for n in OBSERVABLE_EXPRESSIONS], 640, 480,
                       start.pose.scale)
    problem.e0 = start.expression[problem.chosen].astype(np.float64)
    c0 = np.zeros(problem.K)
    c0[:len(start.identity)] = start.identity
    st = _State(c0, problem.e0.copy(), np.zeros(problem.Kb), start.pose, np.zeros((N_SH, 3)))
    fixed = problem.refresh(st, 1.0)
    level = S._Level(face.image / 255.0, np.zeros(2), 0.0)
    st.L = problem.light(st, fixed, level)
    blocks, _ = problem.terms(st, fixed, level)
    out = steps.expressions_out(problem, blocks, fixed)
    o = problem.offsets
    near = np.repeat(near_points(model, fixed["samples"], range(48, 68), 2.0), 3)
    assert 0 < near.sum() < len(near)
    J0, J1 = blocks[-1][2], out[-1][2]
    e = np.arange(o[1], o[2])
    assert np.abs(J0[np.ix_(near, e)]).max() > 0 and not J1[np.ix_(near, e)].any()
    assert np.array_equal(J1[np.ix_(~near, e)], J0[np.ix_(~near, e)])
    rest = np.r_[0:o[1], o[2]:o[-1]]
    assert np.array_equal(J1[:, rest], J0[:, rest])
    for a, b in zip(out[:-1], blocks[:-1]):                          # the points' blocks
        assert a is b
    free = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**small),
                           colour=colour)
    fit = S.fit_synthesis(face.image, start, q, ids, model, cfg, colour=colour)
    assert not np.array_equal(fit.expression, free.expression)
    assert fit.cost <= fit.cost_start
