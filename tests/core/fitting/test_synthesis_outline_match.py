"""The analysis-by-synthesis outline on the model's fixed outline vertices
(``SynthesisConfig.outline_match="fixed"``), as the default point fit has it."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import synthesis as S
from core.fitting.outline import fixed_vertices


def test_fixed_outline_stays_on_the_fixed_vertices(model, colour, small_synthesis):
    with pytest.raises(InvalidInput, match="outline_match"):
        S.SynthesisConfig(outline_match="edge")
    assert S.SynthesisConfig().outline_match == "contour"
    face, q, ids, start, small = small_synthesis(model, colour, 11)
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
