"""Texture extraction on its own (core.texture.extraction): synthetic photos of the model's
mean head rendered with a known pose, whose colours the texture must hold where the photo
sees the face, and fill without holes where it does not; the fill; the config's refusals;
a flat grey photo; the james scan rendered on backgrounds a colour test cannot judge (black,
beige, skin-coloured), whose ears and neck must not take the background; unseen temples that
take the hair seen near them; a neck that takes no colour of the dark collar below it."""

import sys

import numpy as np
import pytest

from conftest import ROOT

from core.errors import InvalidInput
from core.model.camera import Pose, rotation_from_euler
from core.texture.extraction import (OCCLUDERS, TextureConfig, extract_texture, pull_push,
                                     texel_map)
from core.texture.illumination import IlluminationConfig
from core.texture.segmentation import SegmentationConfig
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


def _front_texels(model, size=128):
    """The M_Face tile's covered texels (mask over the tile), their points on the mean face
    (n,3) cm, and which of them lie on the face's front (within 5 cm of the nose tip's
    depth: no ear folds) facing the camera squarely in a frontal pose (n,) bool."""
    mask, triangle, bary = texel_map(model, "M_Face", size)
    corners = model.triangles[triangle]
    points = np.einsum("nk,nkd->nd", bary, model.mean[corners])
    normals = np.einsum("nk,nkd->nd", bary,
                        vertex_normals(model.mean, model.triangles)[corners])
    facing = (normals[:, 2] > 0.8 * np.linalg.norm(normals, axis=1)) \
        & (points[:, 2] > model.mean[:, 2].max() - 5.0)
    return mask, points, facing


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
    mask, points, facing = _front_texels(model)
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
    ({"seam_fade_cm": -1.0}, "seam_fade_cm must be >= 0"),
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
    ({"dark_shading": 0.4}, "dark_shading must be in"),
])
def test_an_illumination_setting_out_of_range_is_refused_by_name(settings, words):
    with pytest.raises(InvalidInput, match=words):
        IlluminationConfig(**settings)


def test_a_flat_grey_photo_gives_a_texture_without_holes(model):
    # Nothing to segment (the segmentation refuses a blank photo): every texel is grey,
    # seen, mirrored or filled.
    pose = Pose(rotation_from_euler(0, 25, 0), 12.0, np.array([200.0, 220.0]))
    photo = np.full((440, 400, 3), 128, np.uint8)
    result = extract_texture(photo, model.mean, pose, model, SMALL)
    assert result.segmentation is None
    for name in ("M_Face", "M_BackHead"):
        mask = texel_map(model, name, 128)[0]
        off = np.abs(result.textures[name][mask].astype(int) - 128).max(axis=1)
        assert off.max() <= 2, (name, off.max())


def _james(background):
    """The james scan rendered (bench/shape.py) on ``background``, its seven landmarks."""
    from conftest import DATA
    if not (DATA / "scans" / "james").exists():
        pytest.skip("the james scan (../shared/data/scans/james) is not there")
    sys.path.insert(0, str(ROOT / "bench"))
    from shape import load_scan, render_scan
    return render_scan(load_scan(), 0.0, 480, background=background)


def test_the_ears_and_neck_take_no_background_colour(model):
    # The james render on black, beige and skin-coloured backgrounds, fitted to its seven
    # landmarks (the same head whatever the background): the fitted head reaches past the
    # scan at the ears and down the neck, where the photo shows background.  Those texels
    # must not change with the background, and not one may be the black backdrop.
    from core.fitting import LandmarkFitConfig, fit_landmarks
    from core.landmarks import points as lm
    from core.texture.extraction import _texel_places
    from core.texture.skin import _ear_area
    config = TextureConfig(size=256, eye_size=32)
    textures = {}
    for name, background in {"black": (12, 12, 12), "beige": (215, 190, 160),
                             "skin": (205, 150, 125)}.items():
        image, marks = _james(background)
        points = dict(zip(lm.NAMES, marks.tolist()))
        fit = fit_landmarks(lm.points_array(points, lm.FIT_NAMES),
                            [model.landmark_vertices[n] for n in lm.FIT_NAMES], model,
                            LandmarkFitConfig())
        result = extract_texture(image, model.shape(fit.identity, fit.expression), fit.pose,
                                 model, config)
        assert result.segmentation is not None
        textures[name] = result.textures
    face_points = _texel_places(model, "M_Face", 256)[0]
    back_points = _texel_places(model, "M_BackHead", 256)[0]
    mouth_y = model.mean[model.landmarks68[[48, 54]], 1].mean()
    chin_y = model.mean[model.landmarks68[8], 1]
    areas = {"M_Face": _ear_area(face_points, model) | (face_points[:, 1] < chin_y),
             "M_BackHead": back_points[:, 1] < mouth_y}
    luma = np.array([0.2126, 0.7152, 0.0722])
    for tile, area in areas.items():
        mask = texel_map(model, tile, 256)[0]
        colours = {k: t[tile][mask][area].astype(float) for k, t in textures.items()}
        # Dark on the black backdrop where the skin-coloured one gives no dark texel (his
        # hair is dark on both): the backdrop taken in.
        backdrop = (colours["black"] @ luma < 40) & (colours["skin"] @ luma > 60)
        assert backdrop.mean() < 0.002, (tile, backdrop.mean())
        for a, b in (("black", "beige"), ("black", "skin"), ("beige", "skin")):
            d = np.abs(colours[a] - colours[b]).max(axis=1)
            assert d.mean() < 2.0 and (d > 16).mean() < 0.01, (tile, a, b, d.mean(),
                                                              (d > 16).mean())


def test_a_well_seen_texel_keeps_its_own_colour_and_the_seam_is_narrow():
    """Where a texel and its mirror point are both seen, the texel's own colour comes first
    (a lit cheek is not replaced by its shadowed mirror side because that side faces the
    camera a little more); the mirror takes over only where the texel is seen poorly, and
    with seam_power > 1 the change happens within a narrow band of weights."""
    from core.texture.extraction import own_share
    mirror = np.ones(5)
    w = np.array([0.95, 0.8, 0.5, 0.2, 0.05])
    sharp, plain = own_share(w, mirror, 4.0), own_share(w, mirror, 1.0)
    assert np.all(np.diff(sharp) < 0)
    assert sharp[0] > 0.999 and sharp[1] > 0.99 and sharp[3] < 0.01
    assert abs(sharp[2] - 0.5) < 1e-9                 # the seam: w equals what is left of it
    assert np.allclose(plain, w / (w + (1 - w) * mirror))
    assert np.all(sharp[:2] > plain[:2]) and np.all(sharp[3:] < plain[3:])


def test_hair_above_the_ear_stays_hair(model):
    # A head turned 50 degrees with hair beside the face from just above the eyes' height
    # up: the side of the head above the pinna, which the photo shows well, takes the hair,
    # not the skin tone the ears fall back to (the ears are the pinna, not the temple).
    from core.texture.extraction import _texel_places
    pose = Pose(rotation_from_euler(0, 50, 0), 12.0, np.array([200.0, 220.0]))
    hair = np.array([70, 45, 30])
    lv = model.landmarks68
    eyes_y = pose.project(model.mean[lv[[36, 45]]])[:, 1].mean()
    nose_x = pose.project(model.mean[lv[[30]]])[0, 0]
    jaw_x = pose.project(model.mean[lv[[0, 16]]])[:, 0]
    side = jaw_x[np.argmax(np.abs(jaw_x - nose_x))]        # the jaw's top on the seen side
    sign = np.sign(side - nose_x)

    def colour_at(x, y):
        beside = (y < eyes_y - 6) & ((x - side) * sign > -12)
        return np.where(beside[:, None], hair, SKIN)
    photo = _photo(model, pose, colour_at)
    texture = extract_texture(photo, model.mean, pose, model, SMALL).textures["M_Face"]
    mask, triangle, bary = texel_map(model, "M_Face", 128)
    points = _texel_places(model, "M_Face", 128)[0]
    normals = np.einsum("nk,nkd->nd", bary,
                        vertex_normals(model.mean, model.triangles)[model.triangles[triangle]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    seen = pose.project(points)
    top = model.mean[lv[16]]
    brow_y = model.mean[lv[17:27], 1].max()
    temple = ((np.abs(points[:, 0]) > top[0] + 0.25) & (points[:, 1] < brow_y - 0.75)
              & (points[:, 1] > top[1] + 1.0) & (points[:, 2] < top[2] - 1.2)
              & (normals @ pose.rotation[2] > 0.5) & (seen[:, 1] < eyes_y - 12)
              & ((seen[:, 0] - side) * sign > -6))
    assert temple.sum() > 20, temple.sum()
    colours = texture[mask][temple].astype(int)
    assert (np.abs(colours - hair).max(axis=1) <= 12).mean() > 0.9


def _seam_colours(model, result):
    """(k,3) int colours of the face tile and of the back of the head's tile at the seam
    vertices between them (each tile's texel at the vertex's UV there), and the vertices."""
    tri_mat = model.face_material[model.triangle_face]
    out = []
    on = {name: tri_mat == model.material_names.index(name)
          for name in ("M_Face", "M_BackHead")}
    seam = np.intersect1d(*(np.unique(model.triangles[m]) for m in on.values()))
    for name, m in on.items():
        vertex, uv = model.triangles[m].ravel(), model.triangle_uvs[m].ravel()
        first = np.unique(vertex, return_index=True)
        at = model.uv[uv[first[1][np.searchsorted(first[0], seam)]]]
        texture = result.textures[name]
        S = texture.shape[0]
        j = np.clip((at[:, 0] % 1.0 * S).astype(int), 0, S - 1)
        i = np.clip(((1.0 - at[:, 1]) * S).astype(int), 0, S - 1)
        out.append(texture[i, j].astype(int))
    return out[0], out[1], seam


def test_the_back_of_the_head_continues_the_face_tile_across_their_seam(model):
    # A photo whose head is dark above and light below, turned 30 degrees: the face tile
    # holds the photo's colours at its edge where the photo sees them and its fill where it
    # does not, the back of the head its own fill; with the face tile's colour carried across
    # the seam and faded into the back's fill (seam_fade_cm), the two tiles meet without a
    # step, and far from the seam the back's fill is what it was.
    pose = Pose(rotation_from_euler(0, 30, 0), 12.0, np.array([200.0, 220.0]))
    top = pose.project(model.mean[model.landmarks68[[19, 24]]])[:, 1].mean()

    def colour_at(x, y):
        light = np.clip((y - top + 40) / 120.0, 0, 1)[:, None]
        return (np.array([60, 40, 30]) + light * (SKIN - [60, 40, 30])).astype(np.uint8)
    photo = _photo(model, pose, colour_at)
    apart = extract_texture(photo, model.mean, pose, model,
                            TextureConfig(size=128, eye_size=32, zbuffer_pixels=200,
                                          seam_fade_cm=0.0))
    joined = extract_texture(photo, model.mean, pose, model, SMALL)
    face, back, seam = _seam_colours(model, apart)
    step_apart = np.abs(face - back).max(axis=1)
    face, back, _ = _seam_colours(model, joined)
    step_joined = np.abs(face - back).max(axis=1)
    assert np.percentile(step_apart, 90) > 15, np.percentile(step_apart, 90)
    assert np.percentile(step_joined, 90) < 0.35 * np.percentile(step_apart, 90), (
        np.percentile(step_joined, 90), np.percentile(step_apart, 90))
    from core.texture.extraction import _texel_places
    mask = texel_map(model, "M_BackHead", 128)[0]
    points = _texel_places(model, "M_BackHead", 128)[0]
    far = np.min(np.linalg.norm(points[:, None] - model.mean[seam][None], axis=2), axis=1) > 6
    change = np.abs(joined.textures["M_BackHead"][mask][far].astype(int)
                    - apart.textures["M_BackHead"][mask][far]).max(axis=1)
    assert far.sum() > 100 and np.percentile(change, 95) <= 3, np.percentile(change, 95)


def test_a_texels_projection_is_its_corners_projections_mixed(model):
    # The camera is affine, so the texture projects texels by mixing their triangle's
    # corners' screen positions and camera-space normals (extraction._Head): the same as
    # projecting each texel's 3D point and rotating its normal, for the mirror points too.
    from core.texture.extraction import FLIP, _Head, _surface
    pose = Pose(rotation_from_euler(8, -25, 4), 14.0, np.array([210.0, 230.0]))
    normals = vertex_normals(model.mean, model.triangles)
    head = _Head.of(model.mean, normals, pose)
    surface = _surface(model, "M_Face", 128)
    mask, triangle, bary = texel_map(model, "M_Face", 128)
    corners = model.triangles[triangle]
    index = np.arange(0, len(triangle), 7)
    for flip, mirrored in ((np.ones(3), False), (FLIP, True)):
        points = np.einsum("nk,nkd->nd", bary, model.mean[corners] * flip)
        turned = np.einsum("nk,nkd->nd", bary, normals[corners] * flip) @ pose.rotation.T
        turned /= np.linalg.norm(turned, axis=1, keepdims=True)
        screen, cam = head.at(surface, mirrored=mirrored)
        assert screen.dtype == np.float32 and screen.shape == (3, len(triangle))
        np.testing.assert_allclose(screen.T, pose.transform(points), atol=2e-3)
        np.testing.assert_allclose(cam.T, turned, atol=1e-5)
        some_screen, some_cam = head.at(surface, index, mirrored=mirrored)
        np.testing.assert_array_equal(some_screen, screen[:, index])
        np.testing.assert_array_equal(some_cam, cam[:, index])


def test_the_unseen_temples_take_the_hair_colour_where_hair_is_seen_near_them(model):
    # A frontal head whose hair covers the top of the forehead and the temples: the side of
    # the head behind the temples, which the photo does not see (it faces sideways), goes on
    # in the hair colour (TextureConfig.scalp_hair), not in the skin tone; a bald head's
    # stays skin.
    from dataclasses import replace
    from core.texture.skin import _face_scalp_share
    pose = Pose(rotation_from_euler(0, 0, 0), 12.0, np.array([200.0, 220.0]))
    hair = np.array([70, 45, 30])
    lv = model.landmarks68
    brows = pose.project(model.mean[lv[17:27]])
    eyes_y = pose.project(model.mean[lv[[36, 45]]])[:, 1].mean()
    middle, half = brows[:, 0].mean(), np.abs(brows[:, 0] - brows[:, 0].mean()).max()

    def haired_at(x, y):
        top = (y < brows[:, 1].min() - 8) | ((y < eyes_y - 4) & (np.abs(x - middle) > half))
        return np.where(top[:, None], hair, SKIN)
    mask, triangle, bary = texel_map(model, "M_Face", 128)
    points = np.einsum("nk,nkd->nd", bary, model.mean[model.triangles[triangle]])
    normals = np.einsum("nk,nkd->nd", bary,
                        vertex_normals(model.mean, model.triangles)[model.triangles[triangle]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    unseen = (_face_scalp_share(points, model) > 0.9) & (normals @ pose.rotation[2] < 0.1)
    assert unseen.sum() > 50, unseen.sum()

    def distance(photo, config):
        texture = extract_texture(photo, model.mean, pose, model, config).textures["M_Face"]
        return np.abs(texture[mask][unseen].astype(int) - hair).max(axis=1)
    haired = _photo(model, pose, haired_at)
    on, off = distance(haired, SMALL), distance(haired, replace(SMALL, scalp_hair=False))
    assert np.median(on) <= 15 and np.median(off) > 60, (np.median(on), np.median(off))
    bald = distance(_photo(model, pose, lambda x, y: SKIN + 0 * x[:, None]), SMALL)
    assert np.median(bald) > 60, np.median(bald)


def test_the_neck_takes_no_colour_of_a_dark_collar_below_it(model):
    # A frontal head whose neck ends in a dark collar band joined to a shirt that reaches the
    # photo's bottom edge: the neck's texels over the collar take the neck's skin, not the
    # collar (SegmentationConfig.clothing_reach: the collar, dark and without a hue to
    # judge, would be hair-labelled and taken without the rule).
    from dataclasses import replace
    pose = Pose(rotation_from_euler(0, 0, 0), 12.0, np.array([200.0, 170.0]))
    collar, shirt = np.array([30, 30, 34]), np.array([40, 60, 150])
    chin_y = pose.project(model.mean[model.landmarks68[[8]]])[0, 1]
    top, bottom = chin_y + 60, chin_y + 75                   # the collar's rows, px

    def colour_at(x, y):
        return np.where(((y >= top) & (y < bottom))[:, None], collar,
                        np.where((y >= bottom)[:, None], shirt, SKIN))
    photo = _photo(model, pose, colour_at)
    photo[int(np.ceil(bottom)):] = shirt                     # down to the bottom edge
    mask, triangle, bary = texel_map(model, "M_Face", 128)
    points = np.einsum("nk,nkd->nd", bary, model.mean[model.triangles[triangle]])
    normals = np.einsum("nk,nkd->nd", bary,
                        vertex_normals(model.mean, model.triangles)[model.triangles[triangle]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    screen = pose.project(points)
    over = ((screen[:, 1] > top + 3) & (screen[:, 1] < bottom - 3)
            & (np.abs(screen[:, 0] - 200) < 25) & (normals @ pose.rotation[2] > 0.6))
    assert over.sum() > 10, over.sum()
    dark = {}
    for reach in (True, False):
        config = replace(SMALL, segmentation=replace(SMALL.segmentation, clothing_reach=reach))
        texture = extract_texture(photo, model.mean, pose, model, config).textures["M_Face"]
        colours = texture[mask][over].astype(int)
        dark[reach] = (np.abs(colours - collar).max(axis=1) < 40).mean()
    assert dark[True] < 0.1 and dark[False] > 0.5, dark


def test_deep_shadow_takes_its_mirror_point_with_dark_shading(model):
    # A hard light from the subject's right (image left): the left half of the photo skin,
    # the right half in deep shadow (a tenth of the level, 1/160 in linear light), more than
    # the correction's floor can lift.  With dark_shading the shadowed half's texels count
    # as not seen and take their mirror points' colour (the lit half's); without, they stay
    # dark.  The segmentation is off: it would judge the dark half by its own rules.
    pose = Pose(rotation_from_euler(0, 0, 0), 12.0, np.array([200.0, 220.0]))
    dark = np.round(SKIN * 0.1)
    photo = _photo(model, pose, lambda x, y: np.where((x < 200)[:, None], SKIN, dark))
    mask, points, facing = _front_texels(model)
    shadowed = facing & (points[:, 0] > 2.0)
    lit = facing & (points[:, 0] < -2.0)
    level = {}
    for dark_shading in (0.0, 0.25):
        config = TextureConfig(size=128, eye_size=32, zbuffer_pixels=200, skin_check=None,
                               segmentation=SegmentationConfig(enabled=False),
                               illumination=IlluminationConfig(dark_shading=dark_shading))
        colours = extract_texture(photo, model.mean, pose, model,
                                  config).textures["M_Face"][mask].astype(float)
        level[dark_shading] = (np.median(colours[shadowed], axis=0),
                               np.median(colours[lit], axis=0))
    (off_dark, off_lit), (on_dark, on_lit) = level[0.0], level[0.25]
    assert len(np.flatnonzero(shadowed)) > 500
    assert off_dark.mean() < 0.6 * off_lit.mean()          # off: the shadow stays dark
    # On: the lit half's colour, to within 15% of the gap the shadow left, per channel (the
    # texels near the ramp still mix in a little of their own).
    assert np.all(np.abs(on_dark - on_lit) <= 0.15 * np.abs(off_dark - off_lit)), \
        (off_dark, off_lit, on_dark, on_lit)
    assert np.abs(on_lit - off_lit).max() <= 1              # the lit half as before
