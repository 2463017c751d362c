"""The reference crop (core.detection.crop): points map original -> crop -> original, and a
crop's pixels are where its mapping says, for upright and turned squares, enlarged and
shrunk."""

import numpy as np
import pytest

from core.detection.crop import FaceCrop, crop_square, face_square, rotation

ANGLES = [0.0, 17.0, -35.0, 90.0, 180.0]


def _dot_image(point, shape=(480, 640)):
    """(H,W,3) uint8: a Gaussian dot (sigma 4 px) centred at ``point`` (x, y) px on black."""
    y, x = np.mgrid[:shape[0], :shape[1]]
    d2 = (x - point[0]) ** 2 + (y - point[1]) ** 2
    return np.repeat((250 * np.exp(-d2 / (2 * 4.0 ** 2)))[..., None], 3, 2).astype(np.uint8)


def _centroid(image):
    """Intensity-weighted centroid (x, y) of an image's first channel, in its pixels."""
    w = image[..., 0].astype(np.float64)
    y, x = np.mgrid[:w.shape[0], :w.shape[1]]
    return np.array([(w * x).sum(), (w * y).sum()]) / w.sum()


@pytest.mark.parametrize("angle", ANGLES)
def test_points_go_to_the_crop_and_back(angle):
    rng = np.random.default_rng(0)
    crop = FaceCrop(np.zeros((200, 200, 3), np.uint8), (123.4, 56.7), 311.0, angle)
    points = rng.uniform(-100, 700, (50, 2))
    there = crop.from_original(points)
    np.testing.assert_allclose(crop.to_original(there), points, atol=1e-9)
    np.testing.assert_allclose(crop.from_original(crop.to_original(there)), there, atol=1e-9)
    # Distances scale by the zoom whatever the angle.
    np.testing.assert_allclose(np.linalg.norm(there[1:] - there[0], axis=1),
                               np.linalg.norm(points[1:] - points[0], axis=1) * 200 / 311.0)
    np.testing.assert_allclose(crop.from_original([crop.centre]), [[100.0, 100.0]], atol=1e-9)


def test_a_positive_angle_turns_the_crops_x_axis_towards_the_images_y():
    crop = FaceCrop(np.zeros((100, 100, 3), np.uint8), (0.0, 0.0), 100.0, 30.0)
    a = np.radians(30.0)
    along = crop.centre + 20 * np.array([np.cos(a), np.sin(a)])   # image y down
    np.testing.assert_allclose(crop.from_original([along]), [[70.0, 50.0]], atol=1e-9)
    np.testing.assert_allclose(rotation(30.0) @ [1.0, 0.0], [np.cos(a), np.sin(a)])


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("side", [120.0, 200.0, 330.0])     # enlarged, 1:1, shrunk (block-averaged)
def test_a_crops_pixels_lie_where_its_mapping_puts_them(angle, side):
    dot = np.array([301.3, 222.6])
    centre = dot + [-17.0, 11.0]
    crop = crop_square(_dot_image(dot), centre, side, size=100 if side > 200 else 200,
                       angle=angle)
    assert crop.image.shape == (crop.size, crop.size, 3) and crop.image.dtype == np.uint8
    assert crop.angle == angle and crop.side == side
    np.testing.assert_allclose(crop.centre, centre)
    found = _centroid(crop.image)
    np.testing.assert_allclose(found, crop.from_original([dot])[0], atol=0.15)
    np.testing.assert_allclose(crop.to_original([found])[0], dot, atol=0.15 / crop.zoom)


def test_a_square_past_the_border_repeats_the_border_pixels():
    image = np.zeros((50, 60, 3), np.uint8)
    image[:, :30] = 200                        # left half bright, right half dark
    crop = crop_square(image, (0.0, 25.0), 40.0, size=40)
    assert (crop.image[:, :15] == 200).all()   # left of the image: its left column again
    assert (crop.image[:, 25:] == 200).all()


def test_the_face_square_of_turned_corners_turns_with_them():
    corners = np.array([[80.0, 100], [95, 101], [115, 101], [130, 100], [92, 140], [118, 140]])
    centre, side = face_square(corners)
    angle = 25.0
    turned = (corners - centre) @ rotation(angle).T + centre
    centre_t, side_t = face_square(turned, angle)
    np.testing.assert_allclose(side_t, side)
    np.testing.assert_allclose(centre_t, centre, atol=1e-9)
    # In the crop turned by that angle the turned corners stand as the upright ones do.
    upright = crop_square(np.zeros((300, 300, 3), np.uint8), centre, side)
    turned_crop = crop_square(np.zeros((300, 300, 3), np.uint8), centre_t, side_t, angle=angle)
    np.testing.assert_allclose(turned_crop.from_original(turned), upright.from_original(corners),
                               atol=1e-9)
