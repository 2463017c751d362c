"""The whole reconstruction, composed from the stages (STYLE.md, habit 3).

``reconstruct`` only composes: read and check the input, fit shape and pose to the feature
points (Section 4), take the texture from the photo (Section 5), and package one
``Reconstruction``.  Progress is reported as ``progress(fraction, message)``; ``cancel()``
is polled between stages and raises ``Cancelled`` when it returns true.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import landmarks as lm
from .errors import Cancelled, InvalidInput
from .fitting import LandmarkFitConfig, fit_landmarks
from .imageio import check_image, read_image
from .morphable_model import load_model
from .result import Reconstruction
from .texture import TextureConfig, extract_texture

__all__ = ["ReconstructionConfig", "reconstruct", "load_landmarks"]


@dataclass(frozen=True)
class ReconstructionConfig:
    """All settings of a run, one frozen dataclass per stage (presets serialise this).

    fit_points: the named points the shape is fitted to (the paper's five by default);
    model_path: the ICT Face Model Light .npz (None: LIKENESS_MODEL, then the default)."""

    fit: LandmarkFitConfig = field(default_factory=LandmarkFitConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    fit_points: tuple = lm.FIT_NAMES
    model_path: str = None


def load_landmarks(landmarks, image_size):
    """Named points from a dict, a POINTS.json path or an iBUG-68 .pts path; validated."""
    if landmarks is None:
        raise InvalidInput("No landmarks were given, and automatic landmark detection is not "
                           "available in this version yet: pass a POINTS.json (or a 68-point "
                           ".pts) file with the eye corners, mouth corners and nose tip.")
    if isinstance(landmarks, (str, Path)):
        return lm.load_points(landmarks, image_size)
    return lm.validate_points(dict(landmarks), image_size)


def _stage(timings, name, progress, fraction, cancel):
    if cancel is not None and cancel():
        raise Cancelled("Reconstruction cancelled.")
    if progress is not None:
        progress(fraction, name)
    timings[name] = time.perf_counter()


def reconstruct(image, landmarks=None, config=None, progress=None, cancel=None, model=None):
    """A textured head from one photo and its feature points.

    image: a path, or an (H,W,3) uint8 RGB array; landmarks: dict name -> [x, y] (original
    image pixels, x right, y down), or a POINTS.json / .pts path; config:
    ``ReconstructionConfig``; model: an already loaded ``MorphableModel`` (else loaded).
    """
    config = config or ReconstructionConfig()
    t0 = time.perf_counter()
    marks = {}
    _stage(marks, "load", progress, 0.0, cancel)
    source = str(image) if isinstance(image, (str, Path)) else ""
    pixels = read_image(image) if isinstance(image, (str, Path)) else check_image(image)
    h, w = pixels.shape[:2]
    points = load_landmarks(landmarks, (w, h))
    model = model or load_model(config.model_path)
    names = [n for n in config.fit_points if n in points]
    if len(names) < 4:
        raise InvalidInput(f"At least four of {', '.join(config.fit_points)} are needed to "
                           f"fit the head; got {', '.join(names) or 'none'}.")

    _stage(marks, "fit", progress, 0.15, cancel)
    fit = fit_landmarks(lm.points_array(points, names),
                        [model.landmark_vertices[n] for n in names], model, config.fit)
    vertices = model.shape(fit.identity)

    _stage(marks, "texture", progress, 0.35, cancel)
    tex = extract_texture(pixels, vertices, fit.pose, model, config.texture)

    _stage(marks, "package", progress, 0.9, cancel)
    result_marks = dict(marks)
    end = time.perf_counter()
    stages = list(result_marks)
    timings = {s: (result_marks[stages[i + 1]] if i + 1 < len(stages) else end) - result_marks[s]
               for i, s in enumerate(stages)}
    timings["total"] = end - t0
    result = Reconstruction(
        vertices=(vertices / 100.0).astype(np.float32),
        face_corners=model.face_corners, face_sizes=model.face_sizes,
        face_material=model.face_material, material_names=tuple(model.material_names),
        uv=model.uv, face_corner_uv=model.face_corner_uv,
        textures=tex.textures, material_colors=tex.material_colors,
        expression_names=tuple(model.expression_names),
        expression_deltas=model.expression / 100.0,
        landmarks={n: points[n] for n in names},
        landmark_vertices=dict(model.landmark_vertices),
        pose=fit.pose, identity=fit.identity.astype(np.float32),
        expression=np.zeros(len(model.expression_names), np.float32),
        image_size=(w, h), residual_px=fit.residual_px, mahalanobis=fit.mahalanobis,
        timings=timings, source=source)
    if progress is not None:
        progress(1.0, "done")
    return result
