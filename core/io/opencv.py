"""Whether OpenCV is there: the core decodes images and video with it and proposes faces
with its Haar cascade; a stock Blender ships numpy but not cv2, where the numpy paths run."""

__all__ = ["have_opencv"]


def have_opencv():
    """Whether cv2 imports now (not cached: a test, or a user, may take it away)."""
    try:
        import cv2  # noqa: F401
    except ImportError:
        return False
    return True
