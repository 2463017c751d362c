"""MAP fit of shape and pose to 2D feature points (paper, Section 4, Eq. 20-22).

Given image points q_j (pixels, x right, y down) of model vertices k_j, find identity
coefficients c and a scaled orthographic pose (``core.model.camera.Pose``) maximising the posterior

    E = || Q c + P p - y ||^2 + eta ||c||^2                                  (Eq. 21)

where the columns of Q are the identity modes (which already carry sigma_i, Eq. 7) seen
through the current camera, y the points minus the projected mean shape, and p the pose
increments.  As in the paper (after Blanz et al. 2004), rotation and scale are additive
terms (first-order for rotation) next to translation; after each pass the angles are
recovered, the camera updated, and the system solved again.  It is stable after the second
pass; we iterate until the update is negligible (at most ``passes``).

Deviation, said plainly: the pose terms are not regularised (their prior is flat), so they
are eliminated exactly by projecting onto the orthogonal complement of their columns before
Eq. 22 is applied to the identity part; residuals are measured in centimetres (pixels
divided by the scale) so that eta = sigma_N^2 has units of cm^2 whatever the image size.

Expressions (beyond the paper, whose model has none): the ICT model's ARKit blendshapes
named in ``LandmarkFitConfig.expressions`` are fitted with the identity, as weights e in
[0, 1] (ARKit's range) with an exponential prior of mean ``expression_mean`` (an L1
penalty: sparse weights, most shapes stay exactly 0), so the points
(51 found automatically: brows, eyelids, lips) are explained by a smile or an open jaw
where that is more probable than by a wider mouth of the person.  Per pass the identity is
eliminated exactly (for fixed e it is Eq. 22 of the rest), leaving a small box-constrained
quadratic in e, solved by accelerated projected gradient (``core.fitting.map_solver``).  With no
expressions the fit is the paper's, unchanged.

Each point's own noise (beyond the paper, whose sigma_N is one for all points): with
``point_variance`` v_j (relative, dimensionless) the data term of Eq. 21 becomes
sum_j ||r_j||^2 / v_j, so point j's noise variance is eta v_j cm^2; eta stays the prior's
scale and all v_j = 1 (the default, empty) is the paper's fit exactly.

The face's outline (beyond the paper): the 17 jaw-line points o_k of the iBUG 68, when
given and ``outline`` is "dynamic", enter the same linear system as the points, each on the
vertex of its stretch of the jaw that ``outline_match``'s rule picks for the current shape
and pose and that projects nearest to it (``core.fitting.outline.outline_vertices``: dynamic
correspondence, as eos does; "edge" keeps the jaw's underside and the neck out; "level"
takes the contour vertex at the fixed vertex's level along the jaw, whatever the point), matched
anew every pass once the inner points' fit has converged (or used ``passes``: its state is
the outline's start), for up to ``passes`` more; their residuals weigh 1 /
``outline_variance`` (and, with ``outline_huber``, less where a point lies far: Huber's
norm, reweighted each pass).  No z-buffer here.  "fixed" puts them on the model's fixed
outline vertices (with ``outline_far``, the far half of a face turned beyond it by the
rule).  The fit stops when the update is negligible and the correspondences no longer
change, and returns the state of least cost (``fit_cost``) of those it passed, the start's
included: never worse than the inner points' fit.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidInput
from ..model.camera import Pose, rodrigues
from ..texture.rendering import vertex_normals
from .map_solver import box_qp as _box_qp, map_solve, skew_columns
from .map_solver import map_solve_with_expression as _map_solve_with_expression
from .outline import (OUTLINE, OUTLINE_MATCHES, TURN_POINTS, ContourPatch, far_side,
                      fixed_vertices, outline_vertices, turn_variance)

__all__ = ["LandmarkFitConfig", "LandmarkFit", "fit_landmarks", "fit_cost", "map_solve",
           "OBSERVABLE_EXPRESSIONS", "OUTLINE_MODES", "skew_columns", "measured_variance"]

#: The automatic points' measured noise (``python -m core.training.point_noise``).
POINT_NOISE = Path(__file__).resolve().parent.parent / "model" / "tables" / "point_noise.json"

#: How the outline's points are matched to the model (``LandmarkFitConfig.outline``).
OUTLINE_MODES = ("off", "dynamic", "fixed")

_J = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])     # model (y up) -> image (y down)

#: The ARKit shapes the face's inner points can tell (brows, lids, jaw, lips, nose), of the
#: ICT model's 53: not the eyeball turns (eyeLook*: the points do not see the pupils),
#: cheekPuff and jawForward (they move the face mostly in depth), nor mouthClose (ARKit's
#: corrective for the lips of an open jaw, not a shape of its own).
OBSERVABLE_EXPRESSIONS = (
    "browDown_L", "browDown_R", "browInnerUp_L", "browInnerUp_R", "browOuterUp_L",
    "browOuterUp_R", "cheekSquint_L", "cheekSquint_R", "eyeBlink_L", "eyeBlink_R",
    "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R", "jawLeft", "jawOpen", "jawRight",
    "mouthDimple_L", "mouthDimple_R", "mouthFrown_L", "mouthFrown_R", "mouthFunnel",
    "mouthLeft", "mouthLowerDown_L", "mouthLowerDown_R", "mouthPress_L", "mouthPress_R",
    "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower",
    "mouthShrugUpper", "mouthSmile_L", "mouthSmile_R", "mouthStretch_L", "mouthStretch_R",
    "mouthUpperUp_L", "mouthUpperUp_R", "noseSneer_L", "noseSneer_R")


def measured_variance(path=POINT_NOISE):
    """The automatic points' noise variances relative to eta, as ``LandmarkFitConfig`` takes
    them: (inner (51,) in ``core.landmarks.points.POINTS`` order, outline (17,)) tuples of
    floats, from ``core/model/tables/point_noise.json`` (its ``relative`` entries: each
    point's measured variance over the inner points' mean; the file says how they were
    measured)."""
    data = json.loads(Path(path).read_text())
    if data.get("format") != 1:
        raise InvalidInput(f"{path} has format {data.get('format')!r}; this version reads "
                           "format 1. Remake it: python -m core.training.point_noise.")
    rel = data["relative"]
    return tuple(float(v) for v in rel["inner"]), tuple(float(v) for v in rel["outline"])


@dataclass(frozen=True)
class LandmarkFitConfig:
    """eta: sigma_N^2 of the feature points in cm^2 (Eq. 21; 0.09 = 3 mm noise);
    n_identity: how many identity modes to fit; passes: most linearisation passes;
    tolerance: stop when the rotation update is below this (radians) and scale/shift too;
    expressions: names of the model's expression shapes fitted too (empty: none, the
    paper's fit); expression_mean: the mean of each weight's prior, an exponential on
    [0, 1] (most shapes are off in a face: the prior keeps them at 0 unless the points ask;
    0.3 chosen on synthetic faces, ``bench/expression.py --seed 0``);
    outline: how the 17 outline points are used when they are given: "off" (not at all),
    "dynamic" (on the current occluding contour, re-matched every pass; ``outline_match``
    says which vertices) or "fixed" (on the
    model's fixed outline vertices, for comparison);
    point_variance: each fitted point's noise variance relative to eta (n,) in the points'
    order (empty: 1 for all, the paper's fit);
    outline_variance: the same for the 17 outline points (empty: 1 for all);
    outline_huber: an outline point whose residual (cm, at the pass's start) exceeds this
    weighs huber / residual of its weight (Huber's norm by reweighting: a jaw point the
    descent put off the face pulls less); None: plain least squares;
    outline_match: the "dynamic" outline's rule (``outline_vertices``' mode): "contour" (the
    stretch's occluding contour, nearest the point), "edge" (the contour above the jaw line
    or less than ``outline_beneath`` cm beneath it, and the jaw line itself: no underside,
    no neck) or "level" (the stretch's contour vertex at the fixed vertex's level along the
    jaw, ``core.fitting.outline.level_vertices``: the point slides across the jaw only);
    outline_pose: whether the outline's points move the camera too, or (False) the camera
    is the inner points' alone for each shape (the outline shapes identity and expression);
    outline_far: with ``outline`` "fixed", a yaw in degrees (None: off, the fixed vertices
    throughout): where the current pose's |yaw| exceeds it, the far half of the jaw (the side
    turned away, ``core.fitting.outline.far_side``: points 10-16 for yaw above 0, 0-6 below)
    goes by ``outline_match``'s rule, re-matched every pass, the chin (7-9) and the near side
    stay on their fixed vertices; at or under it the fit is the fixed one exactly;
    outline_turn: (start, width) degrees, or () (off: the fit is the one without it
    exactly): the outline points ``outline_turn_points`` names ("far", "near", "sides",
    "all": ``core.fitting.outline.turn_variance``) have their variance times 1 + ((|yaw| -
    start)_+ / width)^2 at the current pose's yaw, each pass and in the cost (a function of
    the state: the fit returns its least-cost state, never worse than its start)."""

    eta: float = 0.09
    n_identity: int = 100
    passes: int = 8
    tolerance: float = 1e-5
    expressions: tuple = ()
    expression_mean: float = 0.3
    outline: str = "off"
    point_variance: tuple = ()
    outline_variance: tuple = ()
    outline_huber: float = None
    outline_match: str = "contour"
    outline_beneath: float = 1.0
    outline_pose: bool = True
    outline_far: float = None
    outline_turn: tuple = ()
    outline_turn_points: str = "far"

    def __post_init__(self):
        if not self.eta > 0:
            raise InvalidInput(f"LandmarkFitConfig.eta is a variance in cm^2, above 0; got "
                               f"{self.eta}.")
        if not (isinstance(self.n_identity, int) and self.n_identity >= 0):
            raise InvalidInput("LandmarkFitConfig.n_identity is a number of identity modes, 0 "
                               f"or more; got {self.n_identity!r}.")
        if not (isinstance(self.passes, int) and self.passes >= 1):
            raise InvalidInput(f"LandmarkFitConfig.passes must be at least 1; got "
                               f"{self.passes!r}.")
        if not self.tolerance > 0:
            raise InvalidInput(f"LandmarkFitConfig.tolerance must be positive; got "
                               f"{self.tolerance}.")
        if not self.expression_mean > 0:
            raise InvalidInput("LandmarkFitConfig.expression_mean is the mean of an exponential "
                               f"prior, above 0; got {self.expression_mean}.")
        if self.outline not in OUTLINE_MODES:
            raise InvalidInput(f"LandmarkFitConfig.outline is one of {', '.join(OUTLINE_MODES)}; "
                               f"got {self.outline!r}.")
        for name in ("point_variance", "outline_variance"):
            v = getattr(self, name)
            if not isinstance(v, tuple) or not all(
                    isinstance(x, (int, float)) and np.isfinite(x) and x > 0 for x in v):
                raise InvalidInput(f"LandmarkFitConfig.{name} is a tuple of relative variances, "
                                   f"each above 0 (empty: 1 for all); got {v!r}.")
        if self.outline_huber is not None and not self.outline_huber > 0:
            raise InvalidInput("LandmarkFitConfig.outline_huber is a residual in cm, above 0, "
                               f"or None; got {self.outline_huber!r}.")
        if self.outline_match not in OUTLINE_MATCHES:
            raise InvalidInput("LandmarkFitConfig.outline_match is one of "
                               f"{', '.join(OUTLINE_MATCHES)}; got {self.outline_match!r}.")
        if not self.outline_beneath >= 0:
            raise InvalidInput("LandmarkFitConfig.outline_beneath is a distance in cm, 0 or "
                               f"more; got {self.outline_beneath!r}.")
        if not isinstance(self.outline_pose, bool):
            raise InvalidInput("LandmarkFitConfig.outline_pose is True or False; got "
                               f"{self.outline_pose!r}.")
        if self.outline_far is not None and not (
                isinstance(self.outline_far, (int, float)) and 0 <= self.outline_far < 90):
            raise InvalidInput("LandmarkFitConfig.outline_far is a yaw in degrees, 0 to 90, or "
                               f"None; got {self.outline_far!r}.")
        if self.outline_turn != () and not (
                isinstance(self.outline_turn, tuple) and len(self.outline_turn) == 2
                and all(isinstance(x, (int, float)) for x in self.outline_turn)
                and 0 <= self.outline_turn[0] < 90 and self.outline_turn[1] > 0):
            raise InvalidInput("LandmarkFitConfig.outline_turn is (start, width) in degrees, "
                               f"0 <= start < 90, width above 0, or (); got "
                               f"{self.outline_turn!r}.")
        if self.outline_turn_points not in TURN_POINTS:
            raise InvalidInput("LandmarkFitConfig.outline_turn_points is one of "
                               f"{', '.join(TURN_POINTS)}; got {self.outline_turn_points!r}.")
        if self.outline_variance and len(self.outline_variance) != len(OUTLINE):
            raise InvalidInput("LandmarkFitConfig.outline_variance has one entry per outline "
                               f"point ({len(OUTLINE)}) or none; got "
                               f"{len(self.outline_variance)}.")


@dataclass(frozen=True, eq=False)
class LandmarkFit:
    """identity (K,) coefficients; pose; residual_px: RMS point error in pixels;
    mahalanobis: ||c|| (the paper's confidence measure); passes used;
    projected (n,2) fitted point positions in pixels; expression (E,) weights in [0, 1]
    over all the model's expression shapes (zero where not fitted); outline (17,) int64 the
    model vertices the outline's points were matched to at the end (None: no outline used);
    outline_px: their RMS error in pixels (None without)."""

    identity: np.ndarray
    pose: Pose
    residual_px: float
    mahalanobis: float
    passes: int
    projected: np.ndarray
    expression: np.ndarray = None
    outline: np.ndarray = None
    outline_px: float = None


def _initial_pose(X, q):
    """Frontal pose with the least-squares scale and translation (paper, Section 5 start)."""
    x2 = X @ _J.T
    xm, qm = x2.mean(0), q.mean(0)
    dx, dq = x2 - xm, q - qm
    s = float((dx * dq).sum() / max((dx * dx).sum(), 1e-12))
    s = abs(s) if s != 0 else 1.0
    return Pose(np.eye(3), s, qm - s * xm)


def fit_landmarks(points, vertex_ids, model, config=LandmarkFitConfig(), pose=None,
                  outline=None):
    """Fit identity and pose to ``points`` (n,2) px of model vertices ``vertex_ids`` (n,).

    Works with the five points of the paper or any larger set (all 68).  ``pose`` is an
    optional starting camera (default: frontal, least-squares scale and shift); outline
    (17,2) px: the iBUG 68's jaw-line points (subject's right ear to left), used as
    ``config.outline`` says (None: none).
    """
    q = np.asarray(points, np.float64).reshape(-1, 2)
    ids = np.asarray(vertex_ids, np.int64)
    n_points = len(q)
    if config.point_variance and len(config.point_variance) != n_points:
        raise InvalidInput(f"LandmarkFitConfig.point_variance has {len(config.point_variance)} "
                           f"entries for {n_points} points; give one per point or none.")
    use_outline = outline is not None and config.outline != "off"
    if use_outline:
        outline = np.asarray(outline, np.float64)
        if outline.shape != (len(OUTLINE), 2) or not np.isfinite(outline).all():
            raise InvalidInput("The outline is the 17 jaw-line points of the iBUG 68, (17, 2) "
                               f"pixels; got shape {outline.shape}.")
    K = min(config.n_identity, model.n_identity)
    names = list(model.expression_names)
    try:
        chosen = [names.index(n) for n in config.expressions]
    except ValueError as exc:
        raise ValueError(f"LandmarkFitConfig.expressions: {exc}; the model's shapes are "
                         f"{', '.join(names)}.") from None

    def bases(v):
        X0 = model.mean[v].astype(np.float64)                                  # (n,3)
        B = np.transpose(model.identity[:K, v, :].astype(np.float64), (1, 2, 0))  # (n,3,K)
        Dx = np.transpose(model.expression[:, v, :][chosen].astype(np.float64), (1, 2, 0))
        return X0, B, Dx

    X0_in, B_in, Dx_in = bases(ids)
    weights_in = (None if not config.point_variance
                  else 1.0 / np.asarray(config.point_variance, np.float64))
    weights_out = (np.ones(len(OUTLINE)) if not config.outline_variance
                   else 1.0 / np.asarray(config.outline_variance, np.float64))
    far = config.outline_far if config.outline == "fixed" else None
    contour = (ContourPatch(model, K, chosen, config.outline_match, config.outline_beneath, far)
               if use_outline and (config.outline == "dynamic" or far is not None) else None)
    fixed = fixed_vertices(model)
    c, e = np.zeros(K), np.zeros(len(chosen))
    pose = pose or _initial_pose(X0_in, q)
    used = 0
    matched = previous = best = None
    joined = False                  # the outline joins once the inner points' fit converged
    for used in range(1, config.passes * (2 if use_outline else 1) + 1):
        R, s, t = pose.rotation, pose.scale, pose.translation
        if joined and contour is None:
            matched = fixed
        elif joined:
            matched = contour.match(outline, c, e, pose)
        if matched is None:
            X0, B, Dx, qa, weights = X0_in, B_in, Dx_in, q, weights_in
        else:
            X0o, Bo, Dxo = bases(matched)
            cost = _cost(config, pose, c, e, X0_in + B_in @ c + Dx_in @ e, q,
                         X0o + Bo @ c + Dxo @ e, outline)
            if best is None or cost < best[0]:
                best = (cost, c, e, pose, matched)
            X0, B, Dx = (np.concatenate([X0_in, X0o]), np.concatenate([B_in, Bo]),
                         np.concatenate([Dx_in, Dxo]))
            qa = np.concatenate([q, outline])
            w_out = weights_out / _turn(config, pose)
            if config.outline_huber is not None:
                r = np.linalg.norm(pose.project(X0o + Bo @ c + Dxo @ e) - outline, axis=1) / s
                w_out = w_out * np.minimum(1.0, config.outline_huber / np.maximum(r, 1e-12))
            weights = np.concatenate([np.ones(n_points) if weights_in is None else weights_in,
                                      w_out])
        n = len(qa)
        JR = _J @ R                                                # (2,3)
        X = X0 + B @ c + Dx @ e                                    # current shape at points
        Q = (s * np.einsum("ij,njk->nik", JR, B)).reshape(2 * n, K)
        D = (s * np.einsum("ij,njk->nik", JR, Dx)).reshape(2 * n, len(chosen))
        y = (qa - (X0 @ JR.T * s + t)).reshape(2 * n)
        P = np.empty((n, 2, 6))
        P[:, :, 0:3] = s * np.einsum("ij,njk->nik", JR, skew_columns(X))
        P[:, :, 3] = X @ JR.T
        P[:, :, 4:6] = np.eye(2)
        P = P.reshape(2 * n, 6)
        # Residuals in cm, so that eta is sigma_N^2 in cm^2.
        Q, D, P, y = Q / s, D / s, P / s, y / s
        if weights is not None:                    # each residual by 1 / sqrt(v_j)
            root = np.repeat(np.sqrt(weights), 2)
            Q, D, P, y = Q * root[:, None], D * root[:, None], P * root[:, None], y * root
        if matched is None or config.outline_pose:
            Pp = np.linalg.pinv(P)
            M = np.eye(2 * n) - P @ Pp
        else:
            # The camera from the inner points alone, p = pinv(P_in) (y - Q c - D e)_in; every
            # residual is then M (y - Q c - D e) with M below, exactly (the outline's rows see
            # the camera move, they do not move it).
            m = 2 * n_points
            Pp = np.zeros((6, 2 * n))
            Pp[:, :m] = np.linalg.pinv(P[:m])
            M = np.eye(2 * n) - P @ Pp
        if chosen:
            c, e = _map_solve_with_expression(M @ Q, M @ D, M @ y, config.eta,
                                              config.expression_mean, e)
        else:
            c = map_solve(M @ Q, M @ y, config.eta)
        p = Pp @ (y - Q @ c - D @ e)
        w, ds, dt = p[:3], p[3], p[4:6]
        pose = Pose(R @ rodrigues(w), s + ds, t + dt)
        settled = (not use_outline or np.array_equal(matched, fixed) and config.outline == "fixed"
                   or (previous is not None and np.array_equal(previous, matched)))
        previous = matched
        small = (np.linalg.norm(w) < config.tolerance and abs(ds) < config.tolerance * s
                 and np.linalg.norm(dt) < config.tolerance * s)
        if use_outline and not joined:
            joined = small or used == config.passes
        elif settled and small:
            break
    if best is not None:            # the outline's rule re-matched at the end: never worse
        end = contour.match(outline, c, e, pose) if contour is not None else matched
        X0o, Bo, Dxo = bases(end)
        if _cost(config, pose, c, e, X0_in + B_in @ c + Dx_in @ e, q, X0o + Bo @ c + Dxo @ e,
                 outline) > best[0]:
            _, c, e, pose, matched = best
    X = X0_in + B_in @ c + Dx_in @ e
    projected = pose.project(X)
    residual = float(np.sqrt(((projected - q) ** 2).sum(1).mean()))
    weights = np.zeros(len(names))
    weights[chosen] = e
    outline_px = None
    if matched is not None:
        X0o, Bo, Dxo = bases(matched)
        po = pose.project(X0o + Bo @ c + Dxo @ e)
        outline_px = float(np.sqrt(((po - outline) ** 2).sum(1).mean()))
    return LandmarkFit(c, pose, residual, float(np.linalg.norm(c)), used, projected, weights,
                       matched, outline_px)


def _cost(config, pose, c, e, X_in, q, X_out=None, outline=None):
    """Eq. 21's cost (cm^2, with the expression prior) at a state: the points at X_in (n,3),
    the outline's at X_out (17,3) (None: no outline), each squared residual over its
    relative variance (no Huber)."""
    def term(X, p, v):
        r = ((pose.project(X) - p) / pose.scale) ** 2
        return float((r.sum(1) / (np.asarray(v) if len(v) else 1.0)).sum())
    cost = term(X_in, q, config.point_variance) + (
        0.0 if X_out is None else term(X_out, outline, np.asarray(
            config.outline_variance or np.ones(len(OUTLINE))) * _turn(config, pose)))
    return cost + config.eta * (float(c @ c) + 2 / config.expression_mean * float(np.sum(e)))


def _turn(config, pose):
    """(17,) the factor on the outline's variances at ``pose`` (``outline_turn``; ones off)."""
    if not config.outline_turn:
        return np.ones(len(OUTLINE))
    return turn_variance(pose, *config.outline_turn, config.outline_turn_points)


def fit_cost(fit, points, vertex_ids, model, config=LandmarkFitConfig(), outline=None):
    """The cost ``fit_landmarks`` minimises (cm^2, Eq. 21 with the expression prior) at the
    state of ``fit`` (a ``LandmarkFit``): the points' squared residuals (px over the pose's
    scale) over their relative variances, and, with ``outline`` (17,2) px and
    ``config.outline`` not "off", the outline's, each on the vertex ``config``'s rule matches
    it to at that state (re-matched here: a function of the state alone); plus eta ||c||^2 +
    2 eta / expression_mean * sum(e).  Plain squares (no Huber)."""
    c = np.asarray(fit.identity, np.float64)
    full = np.asarray(fit.expression, np.float64)
    X = model.shape(np.r_[c, np.zeros(model.n_identity - len(c))], full).astype(np.float64)
    e = full[[list(model.expression_names).index(n) for n in config.expressions]]
    X_out = None
    if outline is not None and config.outline != "off":
        fixed = fixed_vertices(model)
        far = (list(far_side(fit.pose, config.outline_far)) if config.outline == "fixed"
               else list(OUTLINE))
        if far:
            fixed[far] = outline_vertices(outline, X, vertex_normals(X, model.triangles),
                                          fit.pose, model, mode=config.outline_match,
                                          beneath=config.outline_beneath)[far]
        X_out = X[fixed]
    return _cost(config, fit.pose, c, e, X[np.asarray(vertex_ids, np.int64)],
                 np.asarray(points, np.float64).reshape(-1, 2), X_out, outline)
