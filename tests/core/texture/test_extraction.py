"""Texture extraction on its own (core.texture.extraction): synthetic photos of the model's
mean head rendered with a known pose, whose colours the texture must hold where the photo
sees the face, and fill without holes where it does not; the fill; the config's refusals."""

import numpy as np
import pytest

from core.errors import InvalidInput
from core.model.camera import Pose, rotation_from_euler
from core.texture.extraction import (OCCLUDERS, TextureConfig, extract_texture, pull_push,
                                     texel_map)
from core.texture.illumination import IlluminationConfig
from core.texture.rendering import rasterize, vertex_normals

SKIN = np.array([205, 150, 125])
BACKGROUND = (40, 90, 200)
SMALL = TextureConfig(size=128, eye_size=32, zbuffer_pixels=200)


def _head_mask(model, pose, shape):
    """(H,W) bool: the pixels the mean head's occluding parts cover in ``pose``."""
    tri_mat = model.face_material[model.triangle_face]
    occ = np.isin(tri_mat, [model.material_names.index(n) for n in OCCLUDERS])
    return rasterize(pose.transform(model.mean), model.triangles[occ], shape[1], shape[0]).mask


def _photo(model, pose, colour_at, shape=(440, 400)):
    """(H,W,3) uint8: a blue background, the head's pixels coloured by ``colour_at(x, y)``
    ((n,) px -> (n,3))."""
    image = np.zeros(shape + (3,), np.uint8)
    image[:] = BACKGROUND
    mask = _head_mask(model, pose, shape)
    y, x = np.nonzero(mask)
    image[y, x] = colour_at(x, y)
    return image


def test_a_flat_coloured_head_gives_its_colour_everywhere_on_the_face(model):
    pose = Pose(rotation_from_euler(5, 20, 0), 12.0, np.array([200.0, 220.0]))
    photo = _photo(model, pose, lambda x, y: SKIN)
    result = extract_texture(photo, model.mean, pose, model, SMALL)
    np.testing.assert_array_equal(result.skin, SKIN)
    assert result.lighting is not None and result.lighting.directional_share < 0.01
    assert result.coverage["M_Face"] > 0.7
    for name in ("M_Face", "M_BackHead"):
        texture = result.textures[name]
        assert texture.shape == (128, 128, 3) and texture.dtype == np.uint8
        mask = texel_map(model, name, 128)[0]
        off = np.abs(texture[mask].astype(int) - SKIN).max(axis=1)
        # Seen, mirrored or filled, no texel keeps the background (blue) or a hole (black):
        # only a few silhouette texels take a trace of the background in.
        assert off.max() <= 10, (name, off.max())
        assert (off <= 2).mean() > 0.995, name


def test_each_half_of_the_face_takes_its_own_side_of_the_photo(model):
    # Image left (the subject's right, x < 0 in model axes) orange, image right green; the
    # light correction and the skin check (which would take the halves for light and for
    # background) off.
    pose = Pose(rotation_from_euler(0, 0, 0), 12.0, np.array([200.0, 220.0]))
    left, right = np.array([220, 140, 60]), np.array([90, 170, 80])
    photo = _photo(model, pose, lambda x, y: np.where((x < 200)[:, None], left, right))
    config = TextureConfig(size=128, eye_size=32, zbuffer_pixels=200, skin_check=None,
                           illumination=IlluminationConfig(correct=False))
    texture = extract_texture(photo, model.mean, pose, model, config).textures["M_Face"]
    mask, triangle, bary = texel_map(model, "M_Face", 128)
    corners = model.triangles[triangle]
    points = np.einsum("nk,nkd->nd", bary, model.mean[corners])
    normals = np.einsum("nk,nkd->nd", bary,
                        vertex_normals(model.mean, model.triangles)[corners])
    # The face's front (within 5 cm of the nose tip's depth: no ear folds), seen squarely.
    facing = (normals[:, 2] > 0.8 * np.linalg.norm(normals, axis=1)) \
        & (points[:, 2] > model.mean[:, 2].max() - 5.0)
    colours = texture[mask].astype(int)
    for side, colour in ((points[:, 0] < -1.0, left), (points[:, 0] > 1.0, right)):
        chosen = colours[facing & side]
        assert len(chosen) > 500
        assert np.abs(chosen - colour).max() <= 2


def test_pull_push_keeps_what_is_known_and_fills_between():
    colour = np.zeros((16, 16, 3))
    colour[:, :8], colour[:, 8:] = 100.0, 200.0
    weight = np.ones((16, 16))
    weight[6:10, 4:12] = 0.0                   # a hole across the edge
    filled = pull_push(colour, weight)
    known = weight == 1
    np.testing.assert_allclose(filled[known], colour[known])
    hole = filled[6:10, 4:12]
    assert hole.min() >= 100 - 1e-9 and hole.max() <= 200 + 1e-9
    assert hole[:, 0].mean() < hole[:, -1].mean()    # nearer each side, more like it


@pytest.mark.parametrize("settings, words", [
    ({"size": 0}, "size must be a whole number"),
    ({"eye_size": 64.0}, "eye_size must be a whole number"),
    ({"min_cos": 0.6, "full_cos": 0.5}, "min_cos < full_cos"),
    ({"depth_tolerance": -1.0}, "depth_tolerance must be >= 0"),
    ({"zbuffer_head_cm": 0.0}, "zbuffer_head_cm must be > 0"),
    ({"skin_check": 0.0}, "skin_check must be > 0"),
    ({"well_seen": 1.5}, "well_seen must be in"),
    ({"fallback_skin": (300, 0, 0)}, "fallback_skin must be three sRGB values"),
    ({"prior_weight": 0.0}, "prior_weight must be in"),
    ({"illumination": {"correct": False}}, "illumination must be an IlluminationConfig"),
])
def test_a_setting_out_of_range_is_refused_by_name(settings, words):
    with pytest.raises(InvalidInput, match=words):
        TextureConfig(**settings)


@pytest.mark.parametrize("settings, words", [
    ({"correct": 1}, "correct must be true or false"),
    ({"min_shading": 0.0}, "min_shading must be in"),
    ({"min_points": 0}, "min_points must be a whole number"),
    ({"iterations": 2.5}, "iterations must be a whole number"),
    ({"outlier_scale": 0.0}, "outlier_scale must be > 0"),
    ({"ridge": -0.1}, "ridge must be >= 0"),
])
def test_an_illumination_setting_out_of_range_is_refused_by_name(settings, words):
    with pytest.raises(InvalidInput, match=words):
        IlluminationConfig(**settings)
