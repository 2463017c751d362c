"""Likeness core: pure numpy, never imports bpy (STYLE.md).  Public API in __all__."""

from .errors import (Cancelled, InvalidInput, InvalidModelFile, LikenessError,
                     MissingModelFile, NoFaceFound, UnreadableImage, UnreadableVideo,
                     UnsupportedVersion)
from .model.morphable_model import MorphableModel, load_model
from .model.camera import Pose
from .result import Reconstruction
from .detection import (BestFrame, Detection, DetectionConfig, VideoConfig, best_face, best_frame,
                        crop_face, detect_faces, load_detector)
from .landmarks.points import CORNERS
from .landmarks.regression import RegressionConfig, RegressionResult, regress_corners
from .landmarks.refinement import RefinementConfig, RefinementResult, refine_corners
from .landmarks.plausibility import PlausibilityConfig, PlausibilityResult, choose_configuration
from .landmarks.nose import NoseConfig, NoseResult, nose_candidates
from .landmarks.locating import CornerConfig, CornerResult, load_corner_models, locate_corners

__all__ = [
    "LikenessError", "InvalidInput", "UnreadableImage", "UnreadableVideo", "NoFaceFound",
    "MissingModelFile", "InvalidModelFile", "UnsupportedVersion", "Cancelled",
    "MorphableModel", "load_model", "Pose", "Reconstruction",
    "Detection", "DetectionConfig", "detect_faces", "best_face", "crop_face", "load_detector",
    "VideoConfig", "BestFrame", "best_frame",
    "CORNERS", "RegressionConfig", "RegressionResult", "regress_corners",
    "RefinementConfig", "RefinementResult", "refine_corners",
    "PlausibilityConfig", "PlausibilityResult", "choose_configuration",
    "NoseConfig", "NoseResult", "nose_candidates",
    "CornerConfig", "CornerResult", "load_corner_models", "locate_corners",
]
