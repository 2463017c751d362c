"""A Blender where OpenCV cannot load: a video is refused with a message that says so and what
to do (not an image error), for both operators, leaving nothing behind; the panel says the
numpy detector is in use.  (tests/addon/test_images.py: photos still work there.)"""

import sys
from types import SimpleNamespace

import bpy
import pytest

from addon_helpers import ROOT, data_counts
from test_panel import FakeLayout

CLIP = ROOT.parent / "shared" / "data" / "videos" / "franck.mp4"


@pytest.fixture
def no_opencv(clean, monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # `import cv2` now raises ImportError
    return clean


@pytest.mark.parametrize("operator", ["find_landmarks", "reconstruct"])
@pytest.mark.parametrize("frame", [-1, 100])
def test_a_video_without_opencv_says_what_to_do(no_opencv, operator, frame):
    settings = bpy.context.scene.likeness
    settings.image_path, settings.preset = str(CLIP), "fast"
    settings.video_frame = frame
    before = data_counts()
    with pytest.raises(RuntimeError) as error:
        getattr(bpy.ops.likeness, operator)()
    message = str(error.value)
    assert "franck.mp4 is a video, and videos need OpenCV" in message
    assert "linux_x64" in message and "Install from Disk" in message
    assert "not a supported image type" not in message and "traceback" not in message.lower()
    assert data_counts() == before


def test_a_missing_video_without_opencv_is_missing(no_opencv, tmp_path):
    settings = bpy.context.scene.likeness
    settings.image_path = str(tmp_path / "gone.mp4")
    with pytest.raises(RuntimeError, match="gone.mp4 does not exist"):
        bpy.ops.likeness.find_landmarks()


def _labels():
    drawn = []
    bpy.types.VIEW3D_PT_likeness.draw(SimpleNamespace(layout=FakeLayout(drawn)),
                                      SimpleNamespace(scene=bpy.context.scene,
                                                      active_object=None))
    return [text for kind, text in drawn if kind == "label"]


def test_the_panel_names_the_detector_in_use(clean, monkeypatch):
    assert "Detector: OpenCV proposals + SVM" in _labels()
    monkeypatch.setitem(sys.modules, "cv2", None)
    labels = _labels()
    assert "Detector: numpy only (no OpenCV: weaker, no video)" in labels
    assert not any("OpenCV proposals" in t for t in labels)
