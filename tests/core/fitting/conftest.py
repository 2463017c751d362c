"""The analysis-by-synthesis tests' colour model (the installed one, or the stand-in), and a
fit state away from a synthetic face's truth."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def colour(model):
    from core.fitting.synthesis import colour_model_or_standin
    return colour_model_or_standin(model)


@pytest.fixture
def away_from_truth():
    """make(problem, face, n_expressions) -> (state, level, fixed): a ``core.fitting.synthesis``
    state away from the synthetic face's truth (pose turned, scaled and shifted, random identity
    and albedo coefficients, expression weights 0.3: inside (0, 1), where the box is a clip),
    its light fitted, the expressions' prior mean 0.2; seeded."""
    from core.fitting import synthesis as S
    from core.model.camera import Pose, rodrigues
    from core.texture.shading import srgb_to_linear

    def make(problem, face, n_expressions):
        rng = np.random.default_rng(1)
        pose = Pose(face.pose.rotation @ rodrigues([0.03, -0.02, 0.01]), face.pose.scale * 1.03,
                    face.pose.translation + 2.0)
        st = S._State(rng.normal(0, 0.5, problem.K), np.full(n_expressions, 0.3),
                      rng.normal(0, 0.5, problem.Kb), pose, np.zeros((9, 3)))
        level = S._Level(srgb_to_linear(face.image / 255.0).astype(np.float32), np.zeros(2), 2.0)
        fixed = problem.refresh(st, 0.7)
        st.L = problem.light(st, fixed, level)
        problem.e0 = np.full(n_expressions, 0.2)
        return st, level, fixed
    return make


@pytest.fixture
def small_synthesis():
    """make(model, colour, seed) -> (face, q, ids, start, small): a synthetic face (seeded),
    its 51 inner points and the model's vertices for them, the landmark fit from them (eta
    0.36, the observable expressions) and a small analysis-by-synthesis setting (300 samples,
    two levels of two iterations) for ``SynthesisConfig(**small, ...)``."""
    from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
    from core.fitting.synthetic import synthetic_face
    from core.landmarks import points as lm

    def make(model, colour, seed):
        face = synthetic_face(model, colour, np.random.default_rng(seed))
        inner = list(lm.POINTS)
        q, ids = face.points68[inner], model.landmarks68[inner]
        start = fit_landmarks(q, ids, model, LandmarkFitConfig(
            eta=0.36, expressions=OBSERVABLE_EXPRESSIONS))
        small = dict(samples=300, blur_cm=(0.2, 0.0), iterations=(2, 2), point_weights=(1.0, 0.5))
        return face, q, ids, start, small
    return make
