"""The analysis-by-synthesis tests' colour model (the installed one, or the stand-in)."""

import pytest


@pytest.fixture(scope="module")
def colour(model):
    from core.fitting.synthesis import colour_model_or_standin
    return colour_model_or_standin(model)
