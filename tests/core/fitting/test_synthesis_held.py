"""The analysis-by-synthesis with some expression shapes held at the start's weights
(``SynthesisConfig.held_expressions``)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from core.fitting import synthesis as S
from core.fitting.synthetic import synthetic_face
from core.landmarks import points as lm

JAW = ("jawOpen", "jawLeft", "jawRight")


def test_held_expressions_keep_the_start_weights(model, colour):
    with pytest.raises(InvalidInput, match="held_expressions"):
        S.SynthesisConfig(held_expressions="jawOpen")
    assert S.SynthesisConfig().held_expressions == ()
    face = synthetic_face(model, colour, np.random.default_rng(13))
    inner = list(lm.POINTS)
    q, ids = face.points68[inner], model.landmarks68[inner]
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    small = dict(samples=300, blur_cm=(0.2, 0.0), iterations=(2, 2), point_weights=(1.0, 0.5))
    names = list(model.expression_names)
    held = [names.index(n) for n in JAW]
    free = [names.index(n) for n in OBSERVABLE_EXPRESSIONS if n not in JAW]
    fit = S.fit_synthesis(face.image, start, q, ids, model,
                          S.SynthesisConfig(**small, held_expressions=JAW), colour=colour)
    assert np.array_equal(fit.expression[held], start.expression[held])
    assert not np.array_equal(fit.expression[free], start.expression[free])
    assert fit.cost <= fit.cost_start
