"""The analysis-by-synthesis with some expression shapes held at the start's weights
(``SynthesisConfig.held_expressions``)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS
from core.fitting import synthesis as S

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
