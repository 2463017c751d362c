"""The whole reconstruction, composed from the stages (STYLE.md, habit 3).

``reconstruct`` only composes: read the input (a photo, or a video whose most confident,
most frontal face is chosen, Section 2.1); when no feature points are given, find them: the
most confident face (Section 2.1), its 200x200 crop, the eye and mouth corners and a nose
tip in it (Sections 2.2-2.4), with the face's other inner points; fit shape and pose to the
points (Section 4: the given named points, or all the automatic ones); refine shape,
expression, pose and light until the head's rendering reproduces the photo
(analysis-by-synthesis, Section 5, Eq. 25; with the face's outline when given); take the texture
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
from .landmarks.vertices import VERTEX_CHOICES, inner_vertices as _inner_vertices
from .detection.detection import DetectionConfig, best_face, crop_face
from .errors import Cancelled, InvalidInput, NoFaceFound
from .fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from .fitting.synthesis import SynthesisConfig, fit_synthesis
from .io.images import check_image, decode_scale, image_size, read_image
from .model.morphable_model import load_model
from .result import Reconstruction
from .texture.extraction import TextureConfig, extract_texture
from .texture.relighting import above_front_light, fitted_lighting
from .texture.rendering import vertex_normals
from .detection.video import VideoConfig, best_frame, is_video

__all__ = ["ReconstructionConfig", "INNER_FIT", "reconstruct", "find_points", "locate_points",
           "FoundPoints"]


#: The fit to the inner points: their scatter (eta = sigma_N^2 = 0.36 cm^2, Eq. 21: 6 mm, the
#: automatic points' scatter plus the difference between the model's landmark vertices and
#: where annotators put the points) and the photo's expression; and the face's outline where
#: the points have one (the descent's 17 jaw points, a 68-point .pts): each on the model's
#: fixed outline vertex (``model.landmarks68[:17]``), weighed an eighth of an inner point
#: (variance 8), joining once the 51-point fit has converged.  Chosen over the face's visible
#: edge (the "edge" rule of ``core.fitting.outline``, variance 16: the default of session 14)
#: on the james renders and the calibration people's held-out jaw (docs/accuracy.md, "The
#: jaw from the photo's edges").
INNER_FIT = LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS, outline="fixed",
                              outline_variance=(8.0,) * 17)


@dataclass(frozen=True)
class ReconstructionConfig:
    """All settings of a run, one frozen dataclass per stage (presets serialise this).

    Every setting has one field; ``core.presets.user_config`` turns a user's choices into
    this value for every front end.

    detection: the detector's settings, for a photo and for each frame of a video (whose
    own differences are ``video.min_face_fraction`` and ``video.copies``);
    video: the choice of a video's frame; corners: the corner stages and the descent;
    fit: the MAP fit to the face's inner points (the seven named ones and the other 44 inner
    points of the iBUG annotation, ``core.landmarks.points.POINTS``), found automatically or
    given as a 68-point .pts or that array: its ``eta`` and ``expressions`` (the ARKit shapes
    fitted with the face; ``()`` fits the identity alone, a neutral face);
    named_fit: the MAP fit when only named points are given (a POINTS.json, or with
    ``inner_points`` off): the paper's fit, to ``fit_points``.  Five points cannot tell an
    expression from a face, so its ``expressions`` are empty by default;
    inner_points: fit the inner points where there are any (False: the named ``fit_points``
    only, the paper's way);
    fit_points: the named points of ``named_fit`` (the paper's five by default; at least the
    four that fix a pose);
    synthesis: the analysis-by-synthesis fit that refines the point fit on the photo's
    pixels (``synthesis.enabled``; off by default: the point fit alone; ``shape`` off: the
    light alone, for the texture);
    texture: the texture's settings;
    model_path: the ICT Face Model Light .npz (None: LIKENESS_MODEL, then the default);
    min_face_score: the least detection probability a face needs to be reconstructed
    automatically (the detector reports faces from ``detection.threshold`` on; at 0.3 about 1%
    of the true faces of faces68's validation people are refused, and einstein.jpg's false
    face on the wall, 0.23, is too);
    face: which face of a photo, by confidence (0 the most confident, as the paper; 1 the
    next, ...: another person of a group photo; ``python -m core detect`` lists them); of a
    clip, which track (0 the clip's subject, ``core.detection.video``);
    point_vertices: which model vertex each of the 51 inner points is fitted on when the
    pipeline found the points itself: "model" (the model's own iBUG landmark vertices,
    ``MorphableModel.landmarks68``) or "measured" (the vertices the found points follow on
    average, ``core/weights/point_vertices.json``, ``core.landmarks.vertices``).  Points
    given by a user, a .pts file or dlib follow the iBUG convention the model's own list is
    placed on, and are always fitted on it."""

    detection: DetectionConfig = field(default_factory=DetectionConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    corners: CornerConfig = field(default_factory=CornerConfig)
    fit: LandmarkFitConfig = INNER_FIT
    named_fit: LandmarkFitConfig = field(default_factory=LandmarkFitConfig)
    inner_points: bool = True
    fit_points: tuple = lm.FIT_NAMES
    synthesis: SynthesisConfig = field(default_factory=SynthesisConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    model_path: str = None
    min_face_score: float = 0.3
    face: int = 0
    point_vertices: str = "model"

    def __post_init__(self):
        if self.point_vertices not in VERTEX_CHOICES:
            raise InvalidInput(f"point_vertices is one of {', '.join(VERTEX_CHOICES)}; got "
                               f"{self.point_vertices!r}.")
        unknown = [n for n in self.fit_points if n not in lm.NAMES]
        if unknown or len(set(self.fit_points)) < 4:
            raise InvalidInput("fit_points must name at least four different points of "
                               f"{', '.join(lm.NAMES)} (four fix a pose); got "
                               f"{', '.join(self.fit_points) or 'none'}.")
        if not 0.0 <= self.min_face_score < 1.0:
            raise InvalidInput("min_face_score is a probability in [0, 1); got "
                               f"{self.min_face_score}.")
        if not (isinstance(self.face, int) and self.face >= 0):
            raise InvalidInput(f"face is a rank by confidence, 0 or more; got {self.face!r}.")


def find_points(pixels, config=None, detection=None, crop=None):
    """The feature points of the most confident face of a photo, found automatically:
    (named points {name: [x, y]}, the points (68, 2) in ``core.landmarks.points.MARKED``
    order: the 51 inner points then the 17 of the outline (51, 2) where the descent's
    weights locate no outline, the Detection), original px: what the Blender markers hold
    and ``reconstruct`` takes back as its landmarks.  ``detection`` / ``crop``: a video's
    chosen face (else the photo is searched).  Raises NoFaceFound below
    ``config.min_face_score``."""
    found = locate_points(pixels, config, detection, crop)
    return found.named, found.marked, found.detection


@dataclass(frozen=True, eq=False)
class FoundPoints:
    """What ``locate_points`` finds: named points {name: [x, y]}, inner (51, 2), outline
    (17, 2) or None (descent weights without one), original px; the Detection; and the
    locating pass itself, crop (``FaceCrop``) and corners (``CornerResult``, crop px: every
    stage's estimates, blobs, configurations and nose candidates)."""

    named: dict
    inner: np.ndarray
    outline: np.ndarray
    detection: object
    crop: object
    corners: object

    @property
    def marked(self):
        """The points in ``core.landmarks.points.MARKED`` order: (68, 2), or the inner
        (51, 2) without an outline."""
        return self.inner if self.outline is None else np.vstack([self.inner, self.outline])


def locate_points(pixels, config=None, detection=None, crop=None):
    """``find_points``' search, with the outline and the locating pass's stage results, as
    one ``FoundPoints``."""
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
    outline = found.descent.outline
    return FoundPoints(found.landmarks(), crop.to_original(found.descent.positions),
                       None if outline is None else crop.to_original(outline), detection,
                       crop, found)


def _decoded(given, scale):
    """GivenPoints in a photo's px -> in the px of its image decoded reduced by ``scale``
    (``core.io.images.decode_scale``: photo px = scale x decoded px + (scale - 1) / 2)."""
    if scale == 1:
        return given

    def down(p):
        return None if p is None else (np.asarray(p, np.float64) - (scale - 1) / 2) / scale
    named = {n: [float(v) for v in down(p)] for n, p in given.named.items()}
    return lm.GivenPoints(named, down(given.inner), down(given.outline))


def _stage(timings, name, progress, fraction, cancel):
    if cancel is not None and cancel():
        raise Cancelled("Reconstruction cancelled.")
    if progress is not None:
        progress(fraction, name)
    timings[name] = time.perf_counter()


def reconstruct(image, landmarks=None, config=None, progress=None, cancel=None, model=None,
                outline=None):
    """A textured head from one photo and its feature points.

    image: a path to a photo or a video, or an (H,W,3) uint8 RGB array; landmarks: dict
    name -> [x, y] (original image pixels, x right, y down), a POINTS.json / .pts path, the
    inner points (51, 2) in ``core.landmarks.points.POINTS`` order (as
    ``Reconstruction.fit_points`` holds them) or those and the outline, (68, 2) in
    ``MARKED`` order (as ``find_points`` gives them, e.g. corrected by hand), read once by
    ``core.landmarks.points.parse_landmarks``, or None to find them automatically (the
    chosen frame's pixels for a video); config: ``ReconstructionConfig``; model: an already
    loaded ``MorphableModel`` (else loaded); outline: the face's 17 jaw-line points (17, 2)
    px in iBUG order, for the fit to the inner points (as ``config.fit.outline`` says) and
    the analysis-by-synthesis fit (None: those of a given 68-point .pts, or those the
    descent locates with the automatic points, else none).
    """
    config = config or ReconstructionConfig()
    t0 = time.perf_counter()
    marks = {}
    source = str(image) if isinstance(image, (str, Path)) else ""
    frame, track, detection, crop, scale = -1, -1, None, None, 1
    if is_video(source):
        _stage(marks, "video", progress, 0.0, cancel)
        sub = None if progress is None else (lambda f, m: progress(0.3 * f, m))
        chosen = best_frame(source, config.video, sub, cancel, detection=config.detection,
                            track=config.face)
        pixels, frame, detection, crop = chosen.image, chosen.frame_index, chosen.detection, chosen.crop
        track = chosen.track
    else:
        _stage(marks, "load", progress, 0.0, cancel)
        pixels = read_image(image) if source else check_image(image)
        scale = decode_scale(source) if source else 1
    h, w = pixels.shape[:2]
    model = model or load_model(config.model_path)
    if landmarks is not None:
        # Given points are the photo's pixels; a big photo is decoded reduced (by ``scale``).
        full = (image_size(source) or (w * scale, h * scale)) if scale > 1 else (w, h)
        given = _decoded(lm.parse_landmarks(landmarks, full, config.fit_points), scale)
        points, inner = given.named, given.inner
        outline = given.outline if outline is None else outline
    else:
        if detection is None:
            _stage(marks, "detection", progress, 0.3, cancel)
            detection = best_face(pixels, config.detection, rank=config.face)
        _stage(marks, "corners", progress, 0.4, cancel)
        found = locate_points(pixels, config, detection, crop)
        points, inner, detection = found.named, found.inner, found.detection
        outline = found.outline if outline is None else outline
    if not config.inner_points:
        inner = None

    _stage(marks, "fit", progress, 0.5, cancel)
    if inner is not None:
        names = list(lm.NAMES)
        inner_vertices = _inner_vertices(
            model, config.point_vertices if landmarks is None else "model")
        fit = fit_landmarks(inner, inner_vertices, model, config.fit, outline=outline)
    else:
        names, inner_vertices = list(config.fit_points), None
        fit = fit_landmarks(lm.points_array(points, names),
                            [model.landmark_vertices[n] for n in names], model,
                            config.named_fit)
    fit_points = inner if inner is not None else lm.points_array(points, names)
    fit_ids = inner_vertices if inner is not None else [model.landmark_vertices[n] for n in names]
    synthesis = None
    # The light alone is fitted for the texture only: not when the texture keeps the light.
    light_used = config.synthesis.shape or config.texture.illumination.correct
    if config.synthesis.enabled and light_used:
        _stage(marks, "synthesis", progress, 0.52, cancel)
        sub = None if progress is None else (lambda f, m: progress(0.52 + 0.3 * f, m))
        expressions = config.fit.expressions if inner is not None else config.named_fit.expressions
        synthesis = fit_synthesis(pixels, fit, fit_points, fit_ids, model, config.synthesis,
                                  outline=outline, expressions=expressions, progress=sub,
                                  cancel=cancel)
        identity, expression, pose = synthesis.identity, synthesis.expression, synthesis.pose
    else:
        identity, expression, pose = fit.identity, fit.expression, fit.pose
    vertices = model.shape(identity)
    posed = model.shape(identity, expression)
    residual, mahalanobis = fit.residual_px, fit.mahalanobis
    if synthesis is not None and config.synthesis.shape:
        residual = float(np.sqrt(((pose.project(posed[np.asarray(fit_ids)]) - fit_points) ** 2)
                                 .sum(1).mean()))
        mahalanobis = float(np.linalg.norm(identity))

    _stage(marks, "texture", progress, 0.85, cancel)
    light = None
    if synthesis is not None and config.synthesis.texture_light and len(synthesis.samples):
        normals = vertex_normals(posed, model.triangles)[synthesis.samples] @ pose.rotation.T
        light = fitted_lighting(synthesis, normals) if config.synthesis.texture_light_whole \
            else above_front_light(synthesis, normals, pixels,
                                   pose.project(posed[synthesis.samples]), pose.rotation,
                                   config.synthesis.light_threshold)
    tex = extract_texture(pixels, posed, pose, model, config.texture, lighting=light,
                          points=inner)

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
        pose=pose, identity=np.asarray(identity, np.float32),
        expression=np.asarray(expression, np.float32),
        image_size=(w, h), residual_px=residual, mahalanobis=mahalanobis,
        timings=timings, source=source, frame=frame, track=track, image_scale=scale,
        detection_box=None if detection is None else tuple(float(v) for v in detection.box),
        detection_score=None if detection is None else float(detection.score),
        detection_angle=None if detection is None else float(detection.angle),
        fit_points=inner, fit_vertices=inner_vertices,
        fit_outline=None if fit.outline is None else np.asarray(outline, np.float64),
        fit_outline_vertices=fit.outline, lighting=tex.lighting,
        synthesis=synthesis, segmentation=tex.segmentation)
    if progress is not None:
        progress(1.0, "done")
    return result
