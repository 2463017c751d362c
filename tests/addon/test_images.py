"""Without OpenCV (a stock Blender), the photo is decoded by Blender and the add-on still works."""

import sys

import bpy
import numpy as np
import pytest

from addon_helpers import PACKAGE, SMOKE, check_head, data_counts

PHOTO = SMOKE / "eos_lfpw" / "image_0010.png"
POINTS = SMOKE / "eos_lfpw" / "image_0010.pts"


@pytest.fixture
def images(clean):
    import importlib
    return importlib.import_module(f"{PACKAGE}.addon.images")


@pytest.fixture
def no_opencv(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # `import cv2` now raises ImportError


def test_with_opencv_the_core_decodes_the_path(images):
    assert images.photo_for_core(str(PHOTO)) == str(PHOTO)


def test_blender_decodes_like_opencv(images, monkeypatch):
    from core.io.images import read_image
    expected = read_image(PHOTO)
    monkeypatch.setitem(sys.modules, "cv2", None)
    before = data_counts()
    pixels = images.photo_for_core(str(PHOTO))
    assert data_counts() == before  # the temporary image is gone
    assert pixels.dtype == np.uint8 and pixels.shape == expected.shape
    assert np.abs(pixels.astype(int) - expected).max() <= 1


@pytest.mark.parametrize("name, content, message", [
    ("nobody.png", None, "does not exist"),
    ("corrupt.png", b"\x89PNG\r\n\x1a\n not an image" * 10, "could not be decoded"),
    ("notes.txt", b"hello", "not a supported image type"),
])
def test_bad_photos_are_core_errors(images, no_opencv, tmp_path, name, content, message):
    import importlib
    UnreadableImage = importlib.import_module(f"{PACKAGE}.core.errors").UnreadableImage
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    before = data_counts()
    with pytest.raises(UnreadableImage, match=message):
        images.photo_for_core(str(path))
    assert data_counts() == before


def test_the_operator_works_without_opencv(images, no_opencv, model):
    settings = bpy.context.scene.likeness
    settings.image_path, settings.landmarks_path = str(PHOTO), str(POINTS)
    settings.preset = "fast"
    assert bpy.ops.likeness.reconstruct() == {"FINISHED"}
    obj = bpy.data.objects["Likeness Head"]
    check_head(obj, model)
    assert obj["likeness_source"] == str(PHOTO)
