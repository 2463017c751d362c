"""Every stage's config is validated where it is made (STYLE.md, habit 9): defaults are
valid, and a value against the rule is refused with the field's name."""

import pytest

from core.errors import InvalidInput
from core.fitting import LandmarkFitConfig
from core.landmarks.descent import DescentConfig
from core.landmarks.plausibility import PlausibilityConfig
from core.landmarks.refinement import RefinementConfig
from core.landmarks.regression import RegressionConfig

BAD = [
    (RegressionConfig, {"vote": "mode"}, "vote"),
    (RegressionConfig, {"bin_size": 0.0}, "bin_size"),
    (RefinementConfig, {"search": 1}, "search"),
    (RefinementConfig, {"min_blob": 0}, "min_blob"),
    (PlausibilityConfig, {"samples": 0}, "samples"),
    (PlausibilityConfig, {"samples": 10, "average": 20}, "average"),
    (PlausibilityConfig, {"alpha": -1.0}, "alpha"),
    (DescentConfig, {"steps": -1}, "steps"),
    (LandmarkFitConfig, {"eta": 0.0}, "eta"),
    (LandmarkFitConfig, {"passes": 0}, "passes"),
    (LandmarkFitConfig, {"n_identity": -2}, "n_identity"),
]


@pytest.mark.parametrize("cls, kwargs, field", BAD,
                         ids=[f"{c.__name__}.{f}" for c, _, f in BAD])
def test_a_value_against_the_rule_is_refused(cls, kwargs, field):
    cls()                                  # the defaults are valid
    with pytest.raises(InvalidInput, match=field):
        cls(**kwargs)
