"""Likeness core: pure numpy, never imports bpy (STYLE.md).  Public API in __all__."""

from .errors import (Cancelled, InvalidInput, InvalidModelFile, LikenessError,
                     MissingModelFile, NoFaceFound, UnreadableImage, UnreadableVideo,
                     UnsupportedVersion)
from .morphable_model import MorphableModel, load_model
from .camera import Pose
from .result import Reconstruction

__all__ = [
    "LikenessError", "InvalidInput", "UnreadableImage", "UnreadableVideo", "NoFaceFound",
    "MissingModelFile", "InvalidModelFile", "UnsupportedVersion", "Cancelled",
    "MorphableModel", "load_model", "Pose", "Reconstruction",
]
