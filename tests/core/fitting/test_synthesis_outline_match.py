"""The analysis-by-synthesis outline on the model's fixed outline vertices
(``SynthesisConfig.outline_match="fixed"``), as the default point fit has it."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from core.fitting import synthesis as S
from core.fitting.outline import fixed_vertices
from core.fitting.synthetic import synthetic_face
from core.landmarks import points as lm


def test_fixed_outline_stays_on_the_fixed_vertices(model, colour):
    with pytest.raises(InvalidInput, match="outline_match"):
        S.SynthesisConfig(outline_match="edge")
    assert S.SynthesisConfig().outline_match == "contour"
    face = synthetic_face(model, colour, np.random.default_rng(11))
    inner = list(lm.POINTS)
    q, ids = face.points68[inner], model.landmarks68[inner]
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    small = dict(samples=300, blur_cm=(0.2, 0.0), iterations=(2, 2), point_weights=(1.0, 0.5))
    fixed = S.fit_synthesis(face.image, start, q, ids, model,
                            S.SynthesisConfig(**small, outline_match="fixed", outline_eta=2.88),
                            outline=face.points68[:17], colour=colour)
    dynamic = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**small),
                              outline=face.points68[:17], colour=colour)
    assert np.array_equal(fixed.outline, fixed_vertices(model))
    # The generator's outline lies on the occluding contour: the dynamic rule leaves the
    # fixed vertices for some of its points.
    assert not np.array_equal(dynamic.outline, fixed_vertices(model))
    assert fixed.cost <= fixed.cost_start
