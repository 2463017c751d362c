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
quadratic in e, solved by accelerated projected gradient (``_box_qp``).  With no
expressions the fit is the paper's, unchanged.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInput
from ..model.camera import Pose, rodrigues

__all__ = ["LandmarkFitConfig", "LandmarkFit", "fit_landmarks", "map_solve",
           "OBSERVABLE_EXPRESSIONS", "skew_columns"]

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


@dataclass(frozen=True)
class LandmarkFitConfig:
    """eta: sigma_N^2 of the feature points in cm^2 (Eq. 21; 0.09 = 3 mm noise);
    n_identity: how many identity modes to fit; passes: most linearisation passes;
    tolerance: stop when the rotation update is below this (radians) and scale/shift too;
    expressions: names of the model's expression shapes fitted too (empty: none, the
    paper's fit); expression_mean: the mean of each weight's prior, an exponential on
    [0, 1] (most shapes are off in a face: the prior keeps them at 0 unless the points ask;
    0.3 chosen on synthetic faces, ``bench/expression.py --seed 0``)."""

    eta: float = 0.09
    n_identity: int = 100
    passes: int = 8
    tolerance: float = 1e-5
    expressions: tuple = ()
    expression_mean: float = 0.3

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


@dataclass(frozen=True, eq=False)
class LandmarkFit:
    """identity (K,) coefficients; pose; residual_px: RMS point error in pixels;
    mahalanobis: ||c|| (the paper's confidence measure); passes used;
    projected (n,2) fitted point positions in pixels; expression (E,) weights in [0, 1]
    over all the model's expression shapes (zero where not fitted)."""

    identity: np.ndarray
    pose: Pose
    residual_px: float
    mahalanobis: float
    passes: int
    projected: np.ndarray
    expression: np.ndarray = None


def map_solve(Q, y, eta):
    """Eq. 22: c = V diag(w / (w^2 + eta)) U^T y, with Q = U diag(w) V^T."""
    U, w, Vt = np.linalg.svd(Q, full_matrices=False)
    return Vt.T @ ((w / (w * w + eta)) * (U.T @ y))


def _box_qp(H, g, x, iterations=2000, tol=1e-10):
    """min 1/2 x^T H x - g^T x over 0 <= x <= 1 (H positive semi-definite), from x:
    accelerated projected gradient (FISTA with restarts)."""
    step = 1.0 / max(np.linalg.eigvalsh(H)[-1], 1e-12)
    x = np.clip(x, 0.0, 1.0)
    z, t = x.copy(), 1.0
    for _ in range(iterations):
        new = np.clip(z - step * (H @ z - g), 0.0, 1.0)
        if np.abs(new - x).max() < tol:
            return new
        t_next = (1 + np.sqrt(1 + 4 * t * t)) / 2
        momentum = (t - 1) / t_next
        if (new - x) @ (H @ new - g) > 0:          # going uphill: restart the momentum
            momentum, t_next = 0.0, 1.0
        z, x, t = new + momentum * (new - x), new, t_next
    return x


def _map_solve_with_expression(Q, D, y, eta, mean, e):
    """Eq. 22 with expression columns D (m, E) beside the identity's Q (m, K): minimises
    ||Q c + D e - y||^2 + eta ||c||^2 + 2 eta / mean * sum(e) over 0 <= e <= 1 (the
    exponential prior of the weights, scaled like Eq. 21), the identity eliminated exactly
    (for fixed e it is map_solve(Q, y - D e, eta)).  Returns (c, e)."""
    # min_c ||Q c - r||^2 + eta ||c||^2 = r^T S r with S = eta (Q Q^T + eta I)^-1.
    S = eta * np.linalg.inv(Q @ Q.T + eta * np.eye(len(Q)))
    e = _box_qp(D.T @ S @ D, D.T @ S @ y - eta / mean, e)
    return map_solve(Q, y - D @ e, eta), e


def skew_columns(X):
    """(n,3) -> (n,3,3): d(R [w]x X)/dw = -R [X]x, returned as -[X]x per point."""
    n = len(X)
    S = np.zeros((n, 3, 3))
    S[:, 0, 1], S[:, 0, 2] = X[:, 2], -X[:, 1]
    S[:, 1, 0], S[:, 1, 2] = -X[:, 2], X[:, 0]
    S[:, 2, 0], S[:, 2, 1] = X[:, 1], -X[:, 0]
    return S


def _initial_pose(X, q):
    """Frontal pose with the least-squares scale and translation (paper, Section 5 start)."""
    x2 = X @ _J.T
    xm, qm = x2.mean(0), q.mean(0)
    dx, dq = x2 - xm, q - qm
    s = float((dx * dq).sum() / max((dx * dx).sum(), 1e-12))
    s = abs(s) if s != 0 else 1.0
    return Pose(np.eye(3), s, qm - s * xm)


def fit_landmarks(points, vertex_ids, model, config=LandmarkFitConfig(), pose=None):
    """Fit identity and pose to ``points`` (n,2) px of model vertices ``vertex_ids`` (n,).

    Works with the five points of the paper or any larger set (all 68).  ``pose`` is an
    optional starting camera (default: frontal, least-squares scale and shift).
    """
    q = np.asarray(points, np.float64).reshape(-1, 2)
    ids = np.asarray(vertex_ids, np.int64)
    K = min(config.n_identity, model.n_identity)
    X0 = model.mean[ids].astype(np.float64)                      # (n,3)
    B = model.identity[:K, ids, :].astype(np.float64)            # (K,n,3)
    B = np.transpose(B, (1, 2, 0))                               # (n,3,K)
    names = list(model.expression_names)
    try:
        chosen = [names.index(n) for n in config.expressions]
    except ValueError as exc:
        raise ValueError(f"LandmarkFitConfig.expressions: {exc}; the model's shapes are "
                         f"{', '.join(names)}.") from None
    Dx = np.transpose(model.expression[chosen][:, ids, :].astype(np.float64), (1, 2, 0))
    c, e = np.zeros(K), np.zeros(len(chosen))
    pose = pose or _initial_pose(X0, q)
    n = len(q)
    used = 0
    for used in range(1, config.passes + 1):
        R, s, t = pose.rotation, pose.scale, pose.translation
        JR = _J @ R                                                # (2,3)
        X = X0 + B @ c + Dx @ e                                    # current shape at points
        Q = (s * np.einsum("ij,njk->nik", JR, B)).reshape(2 * n, K)
        D = (s * np.einsum("ij,njk->nik", JR, Dx)).reshape(2 * n, len(chosen))
        y = (q - (X0 @ JR.T * s + t)).reshape(2 * n)
        P = np.empty((n, 2, 6))
        P[:, :, 0:3] = s * np.einsum("ij,njk->nik", JR, skew_columns(X))
        P[:, :, 3] = X @ JR.T
        P[:, :, 4:6] = np.eye(2)
        P = P.reshape(2 * n, 6)
        # Residuals in cm, so that eta is sigma_N^2 in cm^2.
        Q, D, P, y = Q / s, D / s, P / s, y / s
        Pp = np.linalg.pinv(P)
        M = np.eye(2 * n) - P @ Pp
        if chosen:
            c, e = _map_solve_with_expression(M @ Q, M @ D, M @ y, config.eta,
                                              config.expression_mean, e)
        else:
            c = map_solve(M @ Q, M @ y, config.eta)
        p = Pp @ (y - Q @ c - D @ e)
        w, ds, dt = p[:3], p[3], p[4:6]
        pose = Pose(R @ rodrigues(w), s + ds, t + dt)
        if (np.linalg.norm(w) < config.tolerance and abs(ds) < config.tolerance * s
                and np.linalg.norm(dt) < config.tolerance * s):
            break
    X = X0 + B @ c + Dx @ e
    projected = pose.project(X)
    residual = float(np.sqrt(((projected - q) ** 2).sum(1).mean()))
    weights = np.zeros(len(names))
    weights[chosen] = e
    return LandmarkFit(c, pose, residual, float(np.linalg.norm(c)), used, projected, weights)
