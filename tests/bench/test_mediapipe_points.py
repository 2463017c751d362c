"""bench/mediapipe_points.py's choice of the annotated face among Face Mesh's faces, and its
crop, on hand-made meshes (mediapipe itself lives in another venv and is not needed here)."""

import sys

import numpy as np

from conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import mediapipe_points as mpp  # noqa: E402


def mesh(centre, width):
    """A stand-in (468, 2) mesh: points spread over a box ``width`` wide around ``centre``,
    with the seven named vertices placed like a face's (eyes above, mouth below)."""
    rng = np.random.default_rng(0)
    m = np.asarray(centre, float) + rng.uniform(-0.5, 0.5, (468, 2)) * width
    seven = np.array([[-0.3, -0.1], [-0.1, -0.1], [0.1, -0.1], [0.3, -0.1],
                      [-0.15, 0.2], [0.15, 0.2], [0.0, 0.05]]) * width
    m[list(mpp.MESH_SEVEN)] = np.asarray(centre, float) + seven
    m[0], m[-1] = np.asarray(centre) - width / 2, np.asarray(centre) + width / 2   # the box
    return m


def test_the_nearest_face_that_holds_the_centre():
    a, b = mesh((100, 100), 60), mesh((300, 100), 60)
    centres = [(302, 98), (99, 103)]
    assert mpp.nearest_face([a, b], np.array(centres[0]), centres) is b
    assert mpp.nearest_face([a, b], np.array(centres[1]), centres) is a


def test_a_missed_neighbour_does_not_take_the_found_face():
    # Two annotated faces side by side; Face Mesh found only the right one, whose box also
    # holds the left one's centre: the mesh belongs to the face it is nearer to.
    found = mesh((140, 100), 80)
    centres = [(140, 100), (105, 100)]
    assert mpp.nearest_face([found], np.array(centres[0]), centres) is found
    assert mpp.nearest_face([found], np.array(centres[1]), centres) is None


def test_a_face_whose_box_misses_the_centre_is_not_it():
    far = mesh((100, 100), 40)
    assert mpp.nearest_face([far], np.array([200.0, 100.0]), [(200, 100)]) is None
    assert mpp.nearest_face([], np.array([200.0, 100.0]), [(200, 100)]) is None


def test_square_crop_pads_outside_the_image():
    image = np.arange(20 * 30 * 3, dtype=np.uint8).reshape(20, 30, 3)
    crop, origin = mpp.square_crop(image, np.array([2.0, 3.0]), 10)
    assert crop.shape == (10, 10, 3) and origin.tolist() == [-3.0, -2.0]
    assert not crop[:2].any() and not crop[:, :3].any()            # outside: black
    np.testing.assert_array_equal(crop[2:, 3:], image[:8, :7])     # inside: the image
