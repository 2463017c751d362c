"""The colour image term's scale and weight from the photo (core.fitting.synthesis_scale,
SynthesisConfig.image_from_start)."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from core.fitting import synthesis as S
from core.fitting.synthesis_scale import design_effect, residual_scale
from core.fitting.synthetic import synthetic_face
from core.landmarks import points as lm
from core.texture.shading import srgb_to_linear


def _positions(rng, n=2000):
    return rng.uniform(0, 10, (n, 3)) * [1.0, 1.0, 0.2]


def test_independent_residuals_count_as_themselves_and_their_spread_is_found():
    rng = np.random.default_rng(0)
    X = _positions(rng)
    r = rng.normal(0, 0.01, (len(X), 3))
    sigma, n_eff = residual_scale(r, X, 2.0, 5.0)
    assert sigma == pytest.approx(0.01, rel=0.06)
    assert 0.8 * len(X) < n_eff <= len(X)


def test_residuals_shared_by_a_block_count_as_fewer():
    """A residual common to each 2 cm cube (an albedo the model does not have) and small
    noise: the design effect is about the samples per block, so N about the blocks."""
    rng = np.random.default_rng(1)
    X = _positions(rng)
    key = np.floor(X / 2.0).astype(int)
    _, block = np.unique(key, axis=0, return_inverse=True)
    block = block.reshape(-1)
    common = rng.normal(0, 0.03, (block.max() + 1, 3))
    r = common[block] + rng.normal(0, 0.003, (len(X), 3))
    sigma, n_eff = residual_scale(r, X, 2.0, 5.0)
    blocks = block.max() + 1
    assert 0.6 * blocks < n_eff < 1.6 * blocks
    assert design_effect(X, rng.normal(0, 1, (len(X), 3)), 2.0) < 1.3


def test_config_fields_are_validated():
    with pytest.raises(InvalidInput, match="image_from_start"):
        S.SynthesisConfig(image_from_start=1)
    with pytest.raises(InvalidInput, match="independent_block_cm"):
        S.SynthesisConfig(independent_block_cm=0.0)
    with pytest.raises(InvalidInput, match="image_scale_weight"):
        S.SynthesisConfig(image_scale_weight=-1.0)
    with pytest.raises(InvalidInput, match="image_scale_update"):
        S.SynthesisConfig(image_scale_update="always")


@pytest.mark.parametrize("photo, update", [("face", "start"), ("noise", "start"),
                                           ("face", "level"), ("noise", "iteration")])
def test_the_model_face_gets_a_strong_term_and_noise_a_weak_one(model, colour, photo, update):
    """On a model face the residual's spread at the start is near the render's noise (far
    under the fixed 0.03) and the weight many residuals; on a photo of pure noise the spread
    is large; either way the total cost (measured with the photo's scale) never rises."""
    face = synthetic_face(model, colour, np.random.default_rng(31))
    inner = list(lm.POINTS)
    q, ids = face.points68[inner], model.landmarks68[inner]
    image = face.image if photo == "face" else np.random.default_rng(0).integers(
        0, 256, face.image.shape).astype(np.uint8)
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    config = S.SynthesisConfig(samples=300, blur_cm=(0.2, 0.0), iterations=(2, 2),
                               appearance_iterations=2, image_from_start=True,
                               image_scale_update=update)
    fit = S.fit_synthesis(image, start, q, ids, model, config, colour=colour)
    assert fit.cost <= fit.cost_start
    # The reported cost is the total cost of the returned state with the scale it reports.
    names = list(model.expression_names)
    chosen = [names.index(n) for n in OBSERVABLE_EXPRESSIONS]
    problem = S._Problem(model, colour, q, ids, None, config, chosen, image.shape[1],
                         image.shape[0], start.pose.scale)
    problem.e0 = start.expression[chosen]
    problem.image_sigma, problem.image_weight = fit.image_sigma, fit.image_weight
    level = S._Level(srgb_to_linear(image / 255.0).astype(np.float32), np.zeros(2),
                     config.blur_cm[-1] * start.pose.scale)
    end = S._State(fit.identity, fit.expression[chosen], fit.colour, fit.pose, fit.lighting)
    assert problem.cost(end, problem.refresh(end, config.point_weights[-1]), level) == \
        pytest.approx(fit.cost, rel=1e-6)
    if photo == "face":
        assert fit.image_sigma < 0.015 and fit.image_weight > 60
    else:
        assert fit.image_sigma > 0.1
    plain = S.fit_synthesis(image, start, q, ids, model,
                            S.SynthesisConfig(samples=300, blur_cm=(0.2, 0.0),
                                              iterations=(2, 2), appearance_iterations=2),
                            colour=colour)
    assert plain.image_sigma == 0.03 and plain.image_weight == 1000.0


def test_the_photos_scale_brings_a_model_face_closer_than_the_fixed_one(model, colour):
    """On a model face (seeded), the fit with the photo's scale per level and a slight blur
    of the finest level ends much nearer the true shape than the fixed scale's."""
    from core.fitting.synthetic import similarity_error_mm
    face = synthetic_face(model, colour, np.random.default_rng(23))
    inner = list(lm.POINTS)
    q, ids = face.points68[inner], model.landmarks68[inner]
    start = fit_landmarks(q, ids, model, LandmarkFitConfig(eta=0.36,
                                                           expressions=OBSERVABLE_EXPRESSIONS))
    region = model.region_vertices("face")
    errors = []
    for extra in ({}, dict(image_from_start=True, blur_cm=(0.1, 0.05),
                           image_scale_update="level")):
        settings = dict(samples=500, blur_cm=(0.1, 0.0), iterations=(4, 4),
                        appearance_iterations=2)
        settings.update(extra)
        fit = S.fit_synthesis(face.image, start, q, ids, model, S.SynthesisConfig(**settings),
                              colour=colour)
        errors.append(np.median(similarity_error_mm(model.shape(fit.identity, fit.expression),
                                                    face.vertices, region)))
    fixed, photo = errors
    assert photo < 1.0 and photo < 0.6 * fixed
