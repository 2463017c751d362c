"""The core's own exceptions: messages written for people (STYLE.md, habit 8).

Every error the core raises on purpose is a :class:`LikenessError`; its message says what
happened and what to do.  Anything else escaping the core is a bug.
"""

__all__ = [
    "LikenessError", "InvalidInput", "UnreadableImage", "UnreadableVideo", "NoFaceFound",
    "MissingModelFile", "InvalidModelFile", "UnsupportedVersion", "Cancelled",
]


class LikenessError(Exception):
    """Base of every error the core raises on purpose."""


class InvalidInput(LikenessError, ValueError):
    """An argument breaks a documented rule (shape, range, file format)."""


class UnreadableImage(LikenessError):
    """An image file is missing, corrupt, too large or of an unsupported type."""


class UnreadableVideo(LikenessError):
    """A video file is missing, empty, or in a codec OpenCV cannot decode."""


class NoFaceFound(LikenessError):
    """No face was detected in the image or in any frame of the video."""


class MissingModelFile(LikenessError):
    """The morphable model or a weights file could not be found."""


class InvalidModelFile(LikenessError):
    """A model or weights file exists but is truncated, foreign or inconsistent."""


class UnsupportedVersion(InvalidModelFile):
    """A weights file was written by a format version this code cannot read."""


class Cancelled(LikenessError):
    """The user cancelled a long-running operation."""
