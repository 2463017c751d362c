"""Stages 1-2 of the paper: faces with a calibrated confidence, the 200x200 crop, a video's
best frame."""

from .crop import FaceCrop, crop_square
from .detection import Detection, DetectionConfig, best_face, crop_face, detect_faces, load_detector
from .video import BestFrame, VideoConfig, best_frame

__all__ = ["Detection", "DetectionConfig", "detect_faces", "best_face", "crop_face",
           "load_detector", "FaceCrop", "crop_square", "VideoConfig", "BestFrame", "best_frame"]
