"""Eye and mouth corners (and a first nose tip) in a 200x200 face crop: the pipeline of
Sections 2.2-2.3, composed from ``regression``, ``refinement``, ``plausibility`` (Eq. 1), ``nose``,
and then ``descent`` (learned steps on the whole configuration and the face's other inner
points; beyond the paper).

``locate_corners(crop, config)`` takes a :class:`core.detection.crop.FaceCrop` (the square around a
detected face, resampled to 200x200) and returns a :class:`CornerResult`: the seven named
points in crop pixels and in original pixels, with the blobs and candidates for display.
``locate_in_image(image, crop, config)`` does the same and then once more in the square of
what it found (the training crops' framing of those corners, ``core.detection.crop.face_square``),
turned upright by the roll it found (beyond the paper).

Which crop: the pipeline's own, ``core.detection.crop_face`` of the shipped detector's box;
the weights were trained on exactly those crops (``core.training.corner_data.build_crops``;
outer eye corners about 80 px apart, the six corners centred near (100, 105)).
"""

from dataclasses import dataclass, replace
from functools import lru_cache
import time

import numpy as np

from .plausibility import (PlausibilityConfig, CornerPrior, PlausibilityResult,
                            choose_configuration)
from ..detection.crop import REFERENCE_SIZE, FaceCrop, crop_square, face_square
from .cnn import CnnConfig, load_cnn_model, refine_with_cnn
from .heatmap import HeatmapConfig, load_heatmap_model, locate_heatmap, refined_by_heatmap
from .correction import CORRECTIONS, corrected_result
from .jaw_edges import JawEdgeConfig, refined_jaw
from .outline_net import OutlineNetConfig, refined_outline
from .descent import DescentConfig, DescentResult, FaceDescent, load_descent_model
from ..errors import InvalidInput
from ..io.imageops import to_grey
from .points import NAMES, OUTLINE_MIRROR, POINTS, POINTS_MIRROR
from .nose import (NoseChoiceConfig, NoseConfig, NoseModel, NoseResult, choose_nose,
                   nose_candidates)
from .refinement import (ClassifierModel, RefinementConfig, RefinementResult, REFERENCE,
                         refine_corners)
from .regression import RegressionConfig, RegressionModel, RegressionResult, regress_corners
from ..io.storage import WEIGHTS_DIR, load_weights

__all__ = ["CornerConfig", "CornerModels", "CornerResult", "locate_corners", "locate_in_image",
           "roll_in_crop", "load_corner_models", "refined_by_cnn", "WEIGHTS_NAME",
           "WEIGHTS_VERSION"]

WEIGHTS_NAME = "corners"
WEIGHTS_VERSION = 1
REMAKE = "python -m core.training.corners"


@dataclass(frozen=True)
class CornerConfig:
    """All settings of the corner pipeline.  ``stages``: "regression" (Sec. 2.2 alone),
    "classification" (SVMs searched around the mean training position, no regression:
    the paper's footnote 3) or "full" (regression + refinement + configuration).  The
    supervised descent steps (``core.landmarks.descent``) then start from that stage's corners;
    ``descent=DescentConfig(steps=0)`` leaves the paper's stages alone."""

    stages: str = "full"
    regression: RegressionConfig = RegressionConfig()
    refinement: RefinementConfig = RefinementConfig()
    plausibility: PlausibilityConfig = PlausibilityConfig()
    descent: DescentConfig = DescentConfig()
    nose: NoseConfig = NoseConfig()
    #: How the nose tip is chosen among the candidates (``core.landmarks.nose.choose_nose``);
    #: measure "descent" keeps the descent's nose tip and does not score them.
    nose_choice: NoseChoiceConfig = NoseChoiceConfig()
    #: Side of the search window of "classification" (crop px): the SVMs alone.
    classification_search: int = 61
    #: Directory of corners.npz/.json (None: core/weights).
    weights_dir: str = None
    #: locate_in_image: run the stages a second time, in the square of the corners found,
    #: turned upright (False: the first crop's result as it is).
    second_pass: bool = True
    #: Test-time mirror averaging: the stages (regression to descent) run again on the crop
    #: flipped left to right, their points are flipped back (each point to its mirror
    #: partner, ``core.landmarks.points.POINTS_MIRROR``), and the two sets are averaged; about
    #: twice the corner stages' time.  ``locate_in_image`` uses it in its last pass only (the
    #: first pass just frames the second).  The result is then exactly mirror-symmetric: the
    #: same face flipped gives the same points flipped.
    mirror: bool = True
    #: The corner network after the descent (``core.landmarks.cnn``; on by default):
    #: ``locate_in_image`` runs it on its last pass's result.
    cnn: CnnConfig = CnnConfig()
    #: The whole-face heatmap network after the corner network (``core.landmarks.heatmap``;
    #: off by default): the named (or all inner) points move ``blend`` of the way to its points.
    heatmap: HeatmapConfig = HeatmapConfig()
    #: The outline network after the descent (``core.landmarks.outline_net``; on by default):
    #: moves the 17 jaw-line points across the line, on the last pass's result (after ``cnn``).
    outline_net: OutlineNetConfig = OutlineNetConfig()
    #: The outline moved onto the photo's colour steps along its normals, after the outline
    #: network (``core.landmarks.jaw_edges``; off by default: docs/accuracy.md, "The jaw from
    #: the photo's edges").
    jaw_edges: JawEdgeConfig = JawEdgeConfig()
    #: The inner points moved to dlib's convention at the very end (``core.landmarks.correction``,
    #: a name of its ``CORRECTIONS``; "none", the default: as the networks found them).
    correction: str = "none"

    def __post_init__(self):
        if not isinstance(self.mirror, bool) or not isinstance(self.second_pass, bool):
            raise InvalidInput("CornerConfig.mirror and CornerConfig.second_pass are True or "
                               f"False; got {self.mirror!r} and {self.second_pass!r}.")
        if self.correction not in CORRECTIONS:
            raise InvalidInput(f"CornerConfig.correction is one of {', '.join(CORRECTIONS)}; "
                               f"got {self.correction!r}.")


@dataclass(frozen=True, eq=False)
class CornerModels:
    regression: RegressionModel
    classifiers: dict
    prior: CornerPrior
    nose: NoseModel
    descent: FaceDescent
    meta: dict


@lru_cache(maxsize=4)
def load_corner_models(directory=None):
    """Read corners.npz/.json and descent.npz/.json (cached).  Raises MissingModelFile /
    InvalidModelFile."""
    a, meta = load_weights(WEIGHTS_NAME, {WEIGHTS_VERSION}, directory or WEIGHTS_DIR, REMAKE)
    r = meta["regression"]
    reg = RegressionModel(a["regression_images"].astype(np.float32),
                          a["regression_dual_coef_q"] * a["regression_dual_coef_scale"],
                          a["regression_target_mean"], float(r["gamma"]), int(r["window"]),
                          float(r["scale"]))
    clf = {c: ClassifierModel(a[f"svm{c}_mean"].astype(np.float32),
                              a[f"svm{c}_basis"].astype(np.float32),
                              a[f"svm{c}_support_vectors"].astype(np.float32),
                              a[f"svm{c}_dual_coef"].astype(np.float32),
                              float(a[f"svm{c}_intercept"]), float(a[f"svm{c}_gamma"]),
                              REFERENCE[c])
           for c in (0, 1, 4)}
    prior = CornerPrior(a["configuration_mean"], a["configuration_cov"])
    nose = NoseModel(a["nose_joint_mean"], a["nose_joint_cov"])
    return CornerModels(reg, clf, prior, nose, load_descent_model(directory), meta)


@dataclass(frozen=True, eq=False)
class CornerResult:
    """The seven points and what led to them.

    points: (7, 2) crop px in NAMES order (the descent's first seven points);
    points_original: (7, 2) original image px; regression / refinement / configuration /
    descent / nose: the stage results (refinement and configuration None for
    stages="regression"; descent: all its points, ``core.landmarks.descent.POINTS``, and their path,
    one entry when it is off; with ``CornerConfig.mirror`` its positions and outline are the
    average of the crop's and the flipped crop's, the other stages and the path the crop's
    alone; nose: the paper's candidates given the corners, with their
    scores by the model in ``nose.choice`` unless ``nose_choice.measure`` is "descent"); timings:
    seconds per stage, as ((name, seconds), ...).
    """

    points: np.ndarray
    points_original: np.ndarray
    regression: RegressionResult
    refinement: RefinementResult
    configuration: PlausibilityResult
    descent: DescentResult
    nose: NoseResult
    timings: tuple = ()

    def landmarks(self):
        """Name -> [x, y] original px, the format of core.landmarks.points."""
        return {n: [float(x), float(y)] for n, (x, y) in zip(NAMES, self.points_original)}


def _stages(grey, config, models, timings):
    """The stages up to the descent on one grey crop (200, 200): (regression, refinement,
    configuration, descent) results, each stage's seconds appended to ``timings``."""
    t = time.perf_counter()
    reg = regress_corners(grey, models.regression, config.regression)
    timings.append(("regression", time.perf_counter() - t))
    refinement = configuration = None
    corners = reg.positions
    if config.stages != "regression":
        t = time.perf_counter()
        if config.stages == "classification":
            centres = models.regression.target_mean.reshape(6, 2)
            rcfg = RefinementConfig(config.classification_search, config.refinement.threshold,
                                    config.refinement.min_blob)
        else:
            centres, rcfg = reg.positions, config.refinement
        refinement = refine_corners(grey, centres, models.classifiers, rcfg)
        timings.append(("refinement", time.perf_counter() - t))
        t = time.perf_counter()
        configuration = choose_configuration([refinement.blob_points(c) for c in range(6)],
                                             models.prior, config.plausibility)
        timings.append(("configuration", time.perf_counter() - t))
        corners = configuration.positions
    t = time.perf_counter()
    descent = models.descent.run(grey, corners, config.descent)
    timings.append(("descent", time.perf_counter() - t))
    return reg, refinement, configuration, descent


def _flipped_back(points, mirror, size):
    """Points (..., K, 2) found in a crop flipped left to right -> the crop's own pixels:
    x -> size - 1 - x (pixel centres), each point taken from its mirror partner's row."""
    p = np.asarray(points, np.float64)[..., list(mirror), :].copy()
    p[..., 0] = size - 1 - p[..., 0]
    return p


def _mirror_average(descent, flipped, size):
    """The DescentResult of a crop averaged with that of the crop flipped left to right
    (``flipped``, in the flipped crop's pixels): positions and outline the mean of the two;
    path the crop's own."""
    positions = (descent.positions + _flipped_back(flipped.positions, POINTS_MIRROR, size)) / 2
    outline = descent.outline
    if outline is not None:
        outline = (outline + _flipped_back(flipped.outline, OUTLINE_MIRROR, size)) / 2
    return replace(descent, positions=positions, outline=outline)


def locate_corners(crop, config=CornerConfig(), models=None):
    """Eye and mouth corners and a nose tip in a FaceCrop (200x200), Sections 2.2-2.3 (and
    with ``config.mirror`` the same on the crop flipped left to right, averaged)."""
    if not isinstance(crop, FaceCrop) or crop.image.shape[:2] != (REFERENCE_SIZE,) * 2:
        raise InvalidInput("locate_corners needs a 200x200 FaceCrop from core.detection.crop.crop_square.")
    if config.stages not in ("regression", "classification", "full"):
        raise InvalidInput(f"CornerConfig.stages must be 'regression', 'classification' or "
                           f"'full', not {config.stages!r}.")
    models = models or load_corner_models(config.weights_dir)
    grey = to_grey(crop.image)
    timings = []
    reg, refinement, configuration, descent = _stages(grey, config, models, timings)
    if config.mirror:
        t = time.perf_counter()
        flipped = _stages(np.ascontiguousarray(grey[:, ::-1]), config, models, [])[3]
        descent = _mirror_average(descent, flipped, grey.shape[1])
        timings.append(("mirror", time.perf_counter() - t))
    points = descent.positions[:len(NAMES)]
    nose = nose_candidates(points[:6], models.nose, config.nose)
    if config.nose_choice.measure != "descent":
        t = time.perf_counter()
        choice = choose_nose(crop.image, points[:6], points[6], nose.candidates,
                             config.nose_choice)
        nose = replace(nose, choice=choice)
        moved = descent.positions.copy()
        moved[6] = choice.position
        descent = replace(descent, positions=moved)       # the outline stays
        points = moved[:len(NAMES)]
        timings.append(("nose", time.perf_counter() - t))
    return CornerResult(points, crop.to_original(points), reg, refinement, configuration,
                        descent, nose, tuple(timings))



def roll_in_crop(points):
    """Degrees the face stands rolled in its crop: the angle of the line from the right to
    the left outer eye corner (points (>=4, 2) crop px, NAMES order; y down: positive is
    clockwise on screen)."""
    d = np.asarray(points, np.float64)[3] - np.asarray(points, np.float64)[0]
    return float(np.degrees(np.arctan2(d[1], d[0])))


def locate_in_image(image, crop, config=CornerConfig(), models=None):
    """``locate_corners`` on ``crop``, a FaceCrop cut from ``image`` (H, W, 3) uint8, then
    (``config.second_pass``) once more in the square that the corners found define as the
    training crops framed theirs (``core.detection.crop.face_square``), turned by the roll they show:
    the face centred, scaled and upright as the models know faces, whatever the detector's
    box was (a head rolled 25 degrees, or one found in a turned copy, is seen upright;
    docs/accuracy.md measures the second pass).  ``config.mirror`` applies to the last pass
    only, and so does ``config.cnn`` (the corner network, when enabled, after the full
    stages: ``refined_by_cnn``; not after the paper's stages alone, ``stages`` "regression"
    or "classification", whose points it was not trained on; the six corners only when the
    nose tip is the model's choice, ``nose_choice.measure`` other than "descent"), and so does
    ``config.heatmap`` (the whole-face heatmap network, off by default, after the corner
    network: ``core.landmarks.heatmap.refined_by_heatmap``), and so does
    ``config.outline_net`` (the outline network on the descent's jaw line, after the full
    stages: ``core.landmarks.outline_net.refined_outline``); ``config.correction`` (off by
    default) then moves the inner points to dlib's convention (``core.landmarks.correction``;
    after the full stages only; the model's nose choice stays where it was chosen).
    Returns (the crop used, its CornerResult)."""
    models = models or load_corner_models(config.weights_dir)
    if not config.second_pass:
        again = crop
    else:
        found = locate_corners(crop, replace(config, mirror=False), models)
        angle = crop.angle + roll_in_crop(found.points)
        centre, side = face_square(found.points_original, angle)
        again = crop_square(image, centre, side, crop.size, angle)
    found = locate_corners(again, config, models)
    if config.heatmap.enabled and config.heatmap.start and config.stages == "full":
        # The last pass's descent again, from the heatmap network's six corners (before the
        # corner network, which then refines it as usual).
        model = load_heatmap_model(config.heatmap.weights_dir)
        t = time.perf_counter()
        heat = locate_heatmap(to_grey(again.image), model, config.heatmap.mirror,
                               config.heatmap.window).points
        found = started_by_heatmap(again, found, heat, config, models)
        found = replace(found, timings=found.timings + (("heatmap", time.perf_counter() - t),))
    if config.cnn.enabled and config.stages == "full":
        cnn = config.cnn
        if config.nose_choice.measure != "descent":      # the model's nose stays as chosen
            cnn = replace(cnn, points=min(cnn.points, 6))
        found = refined_by_cnn(again, found, cnn)
    if config.heatmap.enabled and not config.heatmap.start and config.stages == "full":
        found = refined_by_heatmap(again, found, load_heatmap_model(config.heatmap.weights_dir),
                                   config.heatmap,
                                   keep_nose=config.nose_choice.measure != "descent")
    if config.outline_net.enabled and config.stages == "full":
        found = refined_outline(again, found, config.outline_net)
    if config.jaw_edges.enabled and config.stages == "full":
        found = refined_jaw(image, again, found, config.jaw_edges)
    if config.correction != "none" and config.stages == "full":
        found = corrected_result(again, found, config.correction,
                                 keep_nose=config.nose_choice.measure != "descent")
    return again, found


def started_by_heatmap(crop, found, heat, config=CornerConfig(), models=None):
    """``HeatmapConfig.start``: a CornerResult of ``crop`` whose descent is run again from the
    heatmap network's six corners (``heat``: its (68, 2) points, crop px) instead of the
    paper stages' (``found``'s), with ``config.descent``, and with ``config.mirror`` averaged
    with the same on the crop flipped (the six flipped to their partners), as the last pass
    averages its own; the nose tip stays ``found``'s when it is the model's choice
    (``nose_choice.measure`` other than "descent"); the other stages' results ``found``'s."""
    models = models or load_corner_models(config.weights_dir)
    grey = to_grey(crop.image)
    six = np.asarray(heat, np.float64)[list(POINTS[:6])]
    descent = models.descent.run(grey, six, config.descent)
    if config.mirror:
        flipped = _flipped_back(six, POINTS_MIRROR[:6], grey.shape[1])   # into the flipped crop
        other = models.descent.run(np.ascontiguousarray(grey[:, ::-1]), flipped, config.descent)
        descent = _mirror_average(descent, other, grey.shape[1])
    points = descent.positions[:len(NAMES)].copy()
    if config.nose_choice.measure != "descent":
        points[6] = found.points[6]
    return replace(found, points=points, points_original=crop.to_original(points),
                   descent=descent)


def refined_by_cnn(crop, found, config=CnnConfig()):
    """A CornerResult of ``crop`` with its first ``config.points`` named points moved by the
    corner network (``core.landmarks.cnn.refine_with_cnn``), in ``points``,
    ``points_original`` and ``descent.positions`` alike; its seconds added as "cnn"."""
    t = time.perf_counter()
    model = load_cnn_model(config.weights_dir)
    moved = refine_with_cnn(to_grey(crop.image), found.points, model, config).positions
    positions = found.descent.positions.copy()
    positions[:len(moved)] = moved
    points = positions[:len(NAMES)]
    return replace(found, points=points, points_original=crop.to_original(points),
                   descent=replace(found.descent, positions=positions),
                   timings=found.timings + (("cnn", time.perf_counter() - t),))
