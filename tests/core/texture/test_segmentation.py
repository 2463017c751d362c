"""The photo's segmentation (core.texture.segmentation) on synthetic photos: a textured
skin-coloured 'head' with dark 'hair' on top, on backgrounds the colour test could not tell
apart (black, beige, skin), by the graph cut and by the numpy fallback; a blank photo is
refused; the config's refusals; the mapping between the working grid and the photo."""

import numpy as np
import pytest

import core.texture.segmentation as segmentation
from core.errors import InvalidInput
from core.texture.segmentation import (BACKGROUND, CLOTHING, HAIR, OCCLUDER, SKIN, BlankPhoto,
                                       SegmentationConfig, segment_photo)

SKIN_RGB = (205, 150, 125)
HAIR_RGB = (60, 40, 25)
SHAPE = (360, 320)


def _scene(background, rng):
    """(H,W,3) uint8 photo, the person's mask (H,W), the head's silhouette as a slightly
    too large fitted head would give it (H,W), the face's inner points (k,2) and the hair
    mask.  The person: an ellipse of skin with a cap of hair, a shirt below."""
    h, w = SHAPE
    y, x = np.mgrid[0:h, 0:w]
    head = ((x - 160) / 70.0) ** 2 + ((y - 170) / 95.0) ** 2 <= 1
    hair = head & (y < 110)
    shirt = (y > 300) & (np.abs(x - 160) < 140)
    image = np.empty((h, w, 3), np.float64)
    image[:] = background
    image[head] = SKIN_RGB
    image[hair] = HAIR_RGB
    image[shirt] = (40, 60, 150)
    image += rng.normal(0, 4, image.shape)
    fitted = ((x - 160) / 78.0) ** 2 + ((y - 172) / 102.0) ** 2 <= 1     # reaches past
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    face = np.stack([160 + 40 * np.cos(t), 185 + 50 * np.sin(t)], 1)
    return np.clip(image, 0, 255).astype(np.uint8), head, fitted, face, hair


@pytest.mark.parametrize("method", ["grabcut", "numpy"])
@pytest.mark.parametrize("background", [(12, 12, 12), (215, 190, 160), (128, 128, 128)])
def test_the_person_is_told_from_the_background(method, background, rng):
    image, head, fitted, face, hair = _scene(background, rng)
    seg = segment_photo(image, fitted, face, SegmentationConfig(method=method))
    labels = seg.full_labels()
    assert labels.shape == SHAPE and seg.method == method
    person = np.isin(labels, (SKIN, HAIR))
    iou = (person & head).sum() / (person | head).sum()
    # The ring the fitted head adds beyond the person is background again.
    ring = fitted & ~head
    assert iou > 0.9, iou
    assert (person[ring]).mean() < 0.25, person[ring].mean()
    inner = segmentation._inside_polygon(segmentation._convex_hull(face),
                                         *np.mgrid[0:SHAPE[0], 0:SHAPE[1]][::-1])
    assert (labels[inner] == SKIN).all()


def test_skin_hair_and_clothing_classes(rng):
    image, head, fitted, face, hair = _scene((12, 12, 12), rng)
    seg = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut"))
    labels = seg.full_labels()
    assert (labels[hair] == HAIR).mean() > 0.8
    assert (labels[head & ~hair] == SKIN).mean() > 0.9
    assert (labels[308:318, 100:220] == CLOTHING).mean() > 0.9   # within the crop
    assert np.abs(seg.hair - HAIR_RGB).max() < 12
    assert np.abs(seg.skin - SKIN_RGB).max() < 8


def test_a_bald_head_has_no_hair_colour(rng):
    image, head, fitted, face, hair = _scene((12, 12, 12), rng)
    image[hair] = SKIN_RGB
    seg = segment_photo(image, fitted, face)
    assert seg.hair is None


def test_grey_hair_past_the_fitted_skull_is_hair_and_gives_the_hair_colour(rng):
    # A grey photo: light grey hair, as bright as the lit face and so no different from it
    # by colour, stands out above a fitted head that covers the forehead only.  Above the
    # brows, what of the person reaches past the fitted skull is hair, and the hair colour
    # is measured there (the skull itself is forehead, skin).
    h, w = SHAPE
    y, x = np.mgrid[0:h, 0:w]
    face_grey, hair_grey = 150, 158
    head = ((x - 160) / 70.0) ** 2 + ((y - 190) / 95.0) ** 2 <= 1
    hair = (((x - 160) / 80.0) ** 2 + ((y - 150) / 66.0) ** 2 <= 1) & (y < 150)
    fitted = ((x - 160) / 72.0) ** 2 + ((y - 192) / 97.0) ** 2 <= 1
    image = np.full((h, w, 3), 30.0)
    image[hair] = hair_grey
    image[head] = face_grey
    image += rng.normal(0, 6, (h, w, 1))                     # grey: the same in R, G, B
    image = np.clip(image, 0, 255).astype(np.uint8)
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    face = np.stack([160 + 40 * np.cos(t), 205 + 50 * np.sin(t)], 1)
    seg = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut"))
    labels = seg.full_labels()
    past = hair & ~fitted
    assert past.sum() > 1000
    assert (labels[past] == HAIR).mean() > 0.8
    assert seg.hair is not None and np.abs(seg.hair - hair_grey).max() < 10
    assert (labels[head & (y > 150)] == SKIN).mean() > 0.95


def test_without_opencv_the_numpy_fallback_runs(monkeypatch, rng):
    image, head, fitted, face, _ = _scene((12, 12, 12), rng)
    monkeypatch.setattr(segmentation, "have_opencv", lambda: False)
    seg = segment_photo(image, fitted, face)
    assert seg.method == "numpy"
    person = np.isin(seg.full_labels(), (SKIN, HAIR))
    assert (person & head).sum() / (person | head).sum() > 0.9


def test_a_silhouette_at_a_fraction_of_the_photo_and_the_keep_map(rng):
    image, head, fitted, face, _ = _scene((215, 190, 160), rng)
    half = fitted[::2, ::2]
    seg = segment_photo(image, half, face)
    keep = seg.keep_at(np.array([160.0, 160.0, 5.0, 1000.0]), np.array([180.0, 5.0, 5.0, 5.0]))
    assert keep[0] == pytest.approx(1.0) and keep[1] == 0 and keep[2] == 0 and keep[3] == 0
    labels = seg.labels_at(np.array([160.0, 5.0]), np.array([180.0, 5.0]))
    assert list(labels) == [SKIN, BACKGROUND]


def test_the_keep_image_is_the_keep_map_at_every_pixel(rng):
    # The texture reads the keep map as an 8-bit plane of the photo (Segmentation.keep_image):
    # keep_at at every pixel, times 255, rounded; 0 outside the crop.
    image, head, fitted, face, _ = _scene((215, 190, 160), rng)
    seg = segment_photo(image, fitted[::2, ::2], face)
    plane = seg.keep_image()
    assert plane.shape == SHAPE and plane.dtype == np.uint8
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    keep = seg.keep_at(x.ravel().astype(np.float32), y.ravel().astype(np.float32))
    assert np.abs(plane.ravel().astype(float) - keep * 255).max() <= 0.5 + 1e-3
    assert plane.max() == 255 and plane.min() == 0


def test_a_blank_photo_is_refused_plainly():
    image = np.full(SHAPE + (3,), 128, np.uint8)
    h, w = SHAPE
    y, x = np.mgrid[0:h, 0:w]
    fitted = ((x - 160) / 78.0) ** 2 + ((y - 172) / 102.0) ** 2 <= 1
    face = np.array([[140.0, 160], [180, 160], [160, 220]])
    with pytest.raises(BlankPhoto, match="flat colour"):
        segment_photo(image, fitted, face)


def test_bad_inputs_are_refused():
    image = np.zeros(SHAPE + (3,), np.uint8)
    face = np.array([[140.0, 160], [180, 160], [160, 220]])
    with pytest.raises(InvalidInput, match="silhouette"):
        segment_photo(image, np.zeros(SHAPE, bool), face)
    with pytest.raises(InvalidInput, match="three face points"):
        segment_photo(image, np.ones(SHAPE, bool), face[:2])
    with pytest.raises(InvalidInput, match="uint8"):
        segment_photo(image.astype(np.float32), np.ones(SHAPE, bool), face)


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "magic"}, "method"), ({"iterations": 0}, "iterations"),
    ({"megapixels": 0}, "megapixels"), ({"margin": -1}, "margin"),
    ({"min_hair": -0.1}, "min_hair"), ({"frame_width": 0}, "frame_width"),
    ({"frame_length": -1}, "frame_length")])
def test_config_refusals(kwargs, match):
    with pytest.raises(InvalidInput, match=match):
        SegmentationConfig(**kwargs)


def _james_segmentation(model, background, seed=None):
    """The james scan rendered at yaw 0 (bench/shape.py) on ``background``, fitted to its
    seven landmarks, and segmented as the texture segments it: (photo, Segmentation).  With
    ``seed``, OpenCV's random state is set to it (and advanced) first."""
    import sys
    from conftest import DATA, ROOT
    if not (DATA / "scans" / "james").exists():
        pytest.skip("the james scan (../shared/data/scans/james) is not there")
    sys.path.insert(0, str(ROOT / "bench"))
    from shape import load_scan, render_scan
    from core.fitting import LandmarkFitConfig, fit_landmarks
    from core.landmarks import points as lm
    from core.texture.extraction import TextureConfig, extract_texture
    image, marks = render_scan(load_scan(), 0.0, 480, background=background)
    points = dict(zip(lm.NAMES, marks.tolist()))
    fit = fit_landmarks(lm.points_array(points, lm.FIT_NAMES),
                        [model.landmark_vertices[n] for n in lm.FIT_NAMES], model,
                        LandmarkFitConfig())
    if seed is not None:
        import cv2
        cv2.setRNGSeed(seed)
        cv2.randu(np.zeros((seed + 1, 3)), 0, 1)
    result = extract_texture(image, model.shape(fit.identity, fit.expression), fit.pose,
                             model, TextureConfig(size=32, eye_size=8))
    return image, result.segmentation


def test_the_graph_cut_does_not_depend_on_what_ran_before(model):
    # OpenCV's own start of grabCut draws from its global random state; ours does not.
    pytest.importorskip("cv2")
    labels = [_james_segmentation(model, (12, 12, 12), seed)[1].labels for seed in (1, 2, 5)]
    for other in labels[1:]:
        assert (other != labels[0]).sum() == 0


def test_dark_hair_on_a_black_backdrop_is_the_person(model):
    # His dark hair reaches past the fitted head beside the temples: on black it must be
    # the person as much as on grey (colour models from the certain regions only).
    pytest.importorskip("cv2")
    person = {}
    for name, background in {"grey": (128, 128, 128), "black": (12, 12, 12)}.items():
        image, seg = _james_segmentation(model, background)
        person[name] = np.isin(seg.labels, (SKIN, HAIR))
    a, b = person["grey"], person["black"]
    assert (a & b).sum() / (a | b).sum() > 0.97, (a & b).sum() / (a | b).sum()


def test_a_white_collar_below_the_chin_is_not_the_person(model):
    # His white shirt collar (bright and without skin's hue) is clothing or background,
    # not the person, on a black backdrop (where the graph cut takes it for the person).
    image, seg = _james_segmentation(model, (12, 12, 12))
    photo = image.astype(float)
    white = (photo.min(axis=2) > 150) & (photo.max(axis=2) - photo.min(axis=2) < 40)
    ys, xs = np.nonzero(white)
    labels = seg.labels_at(xs.astype(np.float32), ys.astype(np.float32))
    assert white.sum() > 500
    assert np.isin(labels, (CLOTHING, BACKGROUND)).mean() > 0.9



def _eyes_scene(rng, glasses):
    """``_scene`` on grey with dark eyes and brows drawn, and with ``glasses`` a dark thin
    frame (two rims and the bridge across the nose); the 22 brow and eye points (iBUG 17-26,
    36-47) and the frame's mask."""
    image, head, fitted, face, _ = _scene((128, 128, 128), rng)
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    t = np.linspace(np.pi, -np.pi, 6, endpoint=False)            # from the outer corner
    eyes, brows = [], []
    frame = np.zeros(SHAPE, bool)
    for cx, side in ((135.0, -1.0), (185.0, 1.0)):
        eyes.append(np.stack([cx - side * 10 * np.cos(t), 160 + 4 * np.sin(t)], 1))
        brows.append(np.stack([np.linspace(cx - 14, cx + 14, 5), np.full(5, 140.0)], 1))
        image[((x - cx) / 10.0) ** 2 + ((y - 160) / 4.0) ** 2 <= 1] = (40, 30, 30)
        image[(np.abs(x - cx) <= 14) & (np.abs(y - 140) <= 2)] = (70, 45, 30)
        box = (np.abs(x - cx) <= 20) & (y >= 146) & (y <= 178)
        frame |= box & ~((np.abs(x - cx) <= 17) & (y >= 149) & (y <= 175))
    frame |= (np.abs(x - 160) <= 5) & (np.abs(y - 156) <= 1)
    if glasses:
        image[frame] = (25, 25, 28)
    points = np.concatenate([brows[0], brows[1], eyes[0], eyes[1]])
    return image, fitted, face, points, frame


def test_a_dark_thin_frame_over_the_eyes_is_an_occluder_and_not_taken(rng):
    image, fitted, face, points, frame = _eyes_scene(rng, glasses=True)
    seg = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut"), eyes=points)
    labels = seg.full_labels()
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    # The bridge and the rims' lower bars (away from the eyes and brows themselves).
    bridge = frame & (np.abs(x - 160) <= 3)
    lower = frame & (y >= 176) & ((np.abs(x - 135) <= 12) | (np.abs(x - 185) <= 12))
    for part in (bridge, lower):
        assert (labels[part] == OCCLUDER).mean() > 0.9, (labels[part] == OCCLUDER).mean()
        assert seg.keep_at(x[part].astype(np.float32), y[part].astype(np.float32)).max() < 0.05
    # Only the frame and its edge: the cheeks below it and the forehead are skin.
    assert (labels == OCCLUDER).sum() < 2.0 * frame.sum()
    assert (labels[(np.abs(x - 160) <= 30) & (np.abs(y - 205) <= 5)] == SKIN).all()
    # Without the eyes' points no frames are sought.
    plain = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut"))
    assert not (plain.labels == OCCLUDER).any()


def test_a_face_without_glasses_has_no_occluder(rng):
    # The same eyes and brows, and a thin dark line under one eye (a fold, a lash shadow)
    # that crosses no bridge: no frame.
    image, fitted, face, points, frame = _eyes_scene(rng, glasses=False)
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    image[(np.abs(x - 135) <= 14) & (np.abs(y - 170) <= 1)] = (110, 80, 70)
    seg = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut"), eyes=points)
    assert not (seg.labels == OCCLUDER).any()
    off = segment_photo(image, fitted, face, SegmentationConfig(method="grabcut", frames=False),
                        eyes=points)
    assert np.array_equal(off.labels, seg.labels)


def test_the_eyes_points_are_checked(rng):
    image, fitted, face, points, _ = _eyes_scene(rng, glasses=True)
    with pytest.raises(InvalidInput, match="22 brow and eye points"):
        segment_photo(image, fitted, face, eyes=points[:12])


@pytest.mark.parametrize("method", ["grabcut", "numpy"])
def test_a_dark_collar_below_the_neck_is_clothing_and_not_taken(method, rng):
    # A neck of skin under the chin, a dark collar band round its foot, a shirt below it
    # down to the photo's bottom edge; the fitted head's neck reaches over the collar. The
    # collar is as dark as no skin and has no hue to judge: only its reach to the bottom
    # edge through what is like neither the face nor the throat tells it apart
    # (SegmentationConfig.clothing_reach); the neck stays skin.
    if method == "grabcut":
        pytest.importorskip("cv2")
    image, head, fitted, face, hair = _scene((128, 128, 128), rng)
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    neck = (y > 240) & (y < 300) & (np.abs(x - 160) < 40)
    collar = (y >= 300) & (y < 316) & (np.abs(x - 160) < 60)
    shirt = (y >= 316) & (np.abs(x - 160) < 140)
    image[neck] = np.clip(np.array(SKIN_RGB) + rng.normal(0, 4, (neck.sum(), 3)), 0, 255)
    image[collar] = np.clip(35 + rng.normal(0, 3, (collar.sum(), 3)), 0, 255)
    image[shirt] = np.clip(np.array((40, 60, 150)) + rng.normal(0, 4, (shirt.sum(), 3)), 0, 255)
    fitted = fitted | ((y > 240) & (y < 330) & (np.abs(x - 160) < 46))
    labels = {}
    for reach in (True, False):
        seg = segment_photo(image, fitted, face,
                            SegmentationConfig(method=method, clothing_reach=reach))
        labels[reach] = seg.full_labels()
        if reach:
            keep = seg.keep_at(x[collar].astype(np.float32), y[collar].astype(np.float32))
            assert np.median(keep) == 0.0, np.median(keep)
    inner = collar & (np.abs(x - 160) < 40) & (y > 303) & (y < 313)
    assert np.isin(labels[True][inner], (CLOTHING, BACKGROUND)).mean() > 0.9
    assert np.isin(labels[False][inner], (SKIN, HAIR)).mean() > 0.5    # the rule is needed
    throat = neck & (y > 250) & (y < 290) & (np.abs(x - 160) < 30)
    assert (labels[True][throat] == SKIN).mean() > 0.9
