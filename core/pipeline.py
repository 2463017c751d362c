"""The whole reconstruction, composed from the stages (STYLE.md, habit 3).

``reconstruct`` only composes: read the input (a photo, or a video whose most confident,
most frontal face is chosen, Section 2.1); when no feature points are given, find them: the
most confident face (Section 2.1), its 200x200 crop, the eye and mouth corners and a nose
tip in it (Sections 2.2-2.4), with the face's other inner points; fit shape and pose to the
points (Section 4: the given named points, or all the automatic ones); take the texture
from the photo (Section 5); and package one ``Reconstruction``.  Progress is reported as
``progress(fraction, message)``; ``cancel()`` is polled between stages and raises
``Cancelled`` when it returns true.
"""

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .landmarks import points as lm
from .landmarks.locating import CornerConfig, locate_in_image
from .landmarks.descent import POINTS
from .detection.detection import DetectionConfig, best_face, crop_face
from .errors import Cancelled, InvalidInput, NoFaceFound
from .fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from .io.images import check_image, read_image
from .model.morphable_model import load_model
from .result import Reconstruction
from .texture.extraction import TextureConfig, extract_texture
from .detection.video import VIDEO_SUFFIXES, VideoConfig, best_frame

__all__ = ["ReconstructionConfig", "reconstruct", "find_points", "load_landmarks"]


@dataclass(frozen=True)
class ReconstructionConfig:
    """All settings of a run, one frozen dataclass per stage (presets serialise this).

    fit_points: the named points the shape is fitted to when named points are given (the
    paper's five by default);
    inner_points_eta: when the points are found automatically, or given as a 68-point iBUG
    .pts file, the shape is fitted to all the inner points (the seven named ones and the
    other 44 inner points of the iBUG annotation, ``core.landmarks.descent.POINTS``) with this
    sigma_N^2 (cm^2, Eq. 21; 0.36: 6 mm, the automatic points' scatter plus the difference
    between the model's landmark vertices and where annotators put the points); None: the
    named ``fit_points`` only;
    model_path: the ICT Face Model Light .npz (None: LIKENESS_MODEL, then the default);
    min_face_score: the least detection probability a face needs to be reconstructed
    automatically (the detector reports faces from 0.1 on; at 0.3 about 1% of the true
    faces of faces68's validation people are refused, and einstein.jpg's false face on the
    wall, 0.23, is too);
    fit_expression: with the inner points, also fit the expression (the ARKit shapes
    the points can tell, ``core.fitting.OBSERVABLE_EXPRESSIONS``): the head is the person's
    neutral face (the shape keys' Basis) and the weights make it smile or open its jaw as
    in the photo; the texture is taken through the posed head.  Five given points cannot
    tell an expression from a face, so given named points fit the identity alone;
    face: which face of a photo, by confidence (0 the most confident, as the paper; 1 the
    next, ...: another person of a group photo; ``python -m core detect`` lists them).  A
    video's face is the most confident of its frames."""

    detection: DetectionConfig = field(default_factory=DetectionConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    corners: CornerConfig = field(default_factory=CornerConfig)
    fit: LandmarkFitConfig = field(default_factory=LandmarkFitConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    fit_points: tuple = lm.FIT_NAMES
    inner_points_eta: float = 0.36
    model_path: str = None
    min_face_score: float = 0.3
    fit_expression: bool = True
    face: int = 0


def _inner_array(landmarks):
    """Landmarks given as an array: the inner points (51, 2) px in ``core.landmarks.descent.POINTS``
    order (what ``Reconstruction.fit_points`` holds), validated as an array; else None."""
    if isinstance(landmarks, (str, Path, dict)):
        return None
    inner = np.asarray(landmarks, dtype=np.float64)
    if inner.shape != (len(POINTS), 2):
        raise InvalidInput(f"Landmarks given as an array must be the {len(POINTS)} inner points "
                           f"({len(POINTS)}, 2) in core.landmarks.descent.POINTS order; got shape "
                           f"{inner.shape}.")
    if not np.all(np.isfinite(inner)):
        raise InvalidInput("Landmarks given as an array hold points that are not finite.")
    return inner


def load_landmarks(landmarks, image_size):
    """Named points from a dict, a POINTS.json path, an iBUG-68 .pts path or the inner points
    (51, 2) (their first seven are the named ones); validated."""
    if isinstance(landmarks, (str, Path)):
        return lm.load_points(landmarks, image_size)
    inner = _inner_array(landmarks)
    if inner is not None:
        return lm.validate_points(lm.points_dict(inner[:len(lm.NAMES)]), image_size)
    return lm.validate_points(dict(landmarks), image_size)


def _given_inner_points(landmarks, config):
    """The inner points (``core.landmarks.descent.POINTS`` order, (51, 2) px) of landmarks given as a
    68-point iBUG .pts file or as that array, when the config fits inner points; else None."""
    if config.inner_points_eta is None:
        return None
    if isinstance(landmarks, (str, Path)):
        return (lm.read_pts(landmarks)[list(POINTS)] if Path(landmarks).suffix.lower() == ".pts"
                else None)
    return _inner_array(landmarks)


def find_points(pixels, config=None, detection=None, crop=None):
    """The feature points of the most confident face of a photo, found automatically:
    (named points {name: [x, y]}, the inner points (51, 2) in ``core.landmarks.descent.POINTS`` order,
    the Detection), original px.  ``detection`` / ``crop``: a
    video's chosen face (else the photo is searched).  Raises NoFaceFound below
    ``config.min_face_score``."""
    config = config or ReconstructionConfig()
    detection = detection or best_face(pixels, config.detection, rank=config.face)
    if detection.score < config.min_face_score:
        which = f"face {config.face}" if config.face else "the most likely one"
        raise NoFaceFound(
            f"No confident face: {which} has a confidence of "
            f"{detection.score:.2f}, below {config.min_face_score:.2f}. Use a photo with a "
            "clearer, more frontal face, give the landmarks by hand, or lower the minimum "
            "face confidence.")
    crop, found = locate_in_image(pixels, crop or crop_face(pixels, detection), config.corners)
    return found.landmarks(), crop.to_original(found.descent.positions), detection


def _stage(timings, name, progress, fraction, cancel):
    if cancel is not None and cancel():
        raise Cancelled("Reconstruction cancelled.")
    if progress is not None:
        progress(fraction, name)
    timings[name] = time.perf_counter()


def reconstruct(image, landmarks=None, config=None, progress=None, cancel=None, model=None):
    """A textured head from one photo and its feature points.

    image: a path to a photo or a video, or an (H,W,3) uint8 RGB array; landmarks: dict
    name -> [x, y] (original image pixels, x right, y down), a POINTS.json / .pts path, the
    inner points (51, 2) in ``core.landmarks.descent.POINTS`` order (as ``find_points`` gives them and
    ``Reconstruction.fit_points`` holds them, e.g. corrected by hand), or None to find them
    automatically (the chosen frame's pixels for a video); config:
    ``ReconstructionConfig``; model: an already loaded ``MorphableModel`` (else loaded).
    """
    config = config or ReconstructionConfig()
    t0 = time.perf_counter()
    marks = {}
    source = str(image) if isinstance(image, (str, Path)) else ""
    frame, detection, crop = -1, None, None
    if source and Path(source).suffix.lower() in VIDEO_SUFFIXES:
        if config.face:
            raise InvalidInput("Choosing a face by its rank is for photos; a video's face is "
                               "the most confident of its frames (choose the frame instead).")
        _stage(marks, "video", progress, 0.0, cancel)
        sub = None if progress is None else (lambda f, m: progress(0.3 * f, m))
        chosen = best_frame(source, config.video, sub, cancel)
        pixels, frame, detection, crop = chosen.image, chosen.frame_index, chosen.detection, chosen.crop
    else:
        _stage(marks, "load", progress, 0.0, cancel)
        pixels = read_image(image) if source else check_image(image)
    h, w = pixels.shape[:2]
    model = model or load_model(config.model_path)
    inner = None                   # the inner points (P, 2) original px: found, or from a .pts
    if landmarks is not None:
        points = load_landmarks(landmarks, (w, h))
        inner = _given_inner_points(landmarks, config)
    else:
        if detection is None:
            _stage(marks, "detection", progress, 0.3, cancel)
            detection = best_face(pixels, config.detection, rank=config.face)
        _stage(marks, "corners", progress, 0.4, cancel)
        points, inner, detection = find_points(pixels, config, detection, crop)
        if config.inner_points_eta is None:
            inner = None

    _stage(marks, "fit", progress, 0.5, cancel)
    inner_vertices = None if inner is None else model.landmarks68[list(POINTS)]
    if inner is not None:
        names = list(lm.NAMES)
        expressions = OBSERVABLE_EXPRESSIONS if config.fit_expression else ()
        fit = fit_landmarks(inner, inner_vertices, model,
                            replace(config.fit, eta=config.inner_points_eta,
                                    expressions=expressions))
    else:
        names = [n for n in config.fit_points if n in points]
        if len(names) < 4:
            raise InvalidInput(f"At least four of {', '.join(config.fit_points)} are needed "
                               f"to fit the head; got {', '.join(names) or 'none'}.")
        fit = fit_landmarks(lm.points_array(points, names),
                            [model.landmark_vertices[n] for n in names], model, config.fit)
    vertices = model.shape(fit.identity)

    _stage(marks, "texture", progress, 0.55, cancel)
    tex = extract_texture(pixels, model.shape(fit.identity, fit.expression), fit.pose, model,
                          config.texture)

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
        expression=fit.expression.astype(np.float32),
        image_size=(w, h), residual_px=fit.residual_px, mahalanobis=fit.mahalanobis,
        timings=timings, source=source, frame=frame,
        detection_box=None if detection is None else tuple(float(v) for v in detection.box),
        detection_score=None if detection is None else float(detection.score),
        detection_angle=None if detection is None else float(detection.angle),
        fit_points=inner, fit_vertices=inner_vertices, lighting=tex.lighting)
    if progress is not None:
        progress(1.0, "done")
    return result
