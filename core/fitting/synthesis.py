"""Analysis-by-synthesis: the head whose rendering reproduces the photo (paper, Section 5,
Eq. 25).

From the landmark fit (``core.fitting.map_fit``), identity c (all modes), the sparse ARKit
expression weights e, the colour model's coefficients b (``core.model.colour``), the light
L and the scaled orthographic camera (R, s, t) are refined together to minimise

    E = E_I + E_F + ||c||^2 + ||b||^2 + (2 / expression_mean) sum(e)                (Eq. 25)

    E_I = (image_weight / n) sum_i rho(||I(p_i) - a_i * (B(R n_i) @ L)|| / image_sigma)
    E_F = sum_j ||q_j - p_j||^2 / (s0^2 eta) + sum_k ||o_k - p_k||^2 / (s0^2 outline_eta)

The image term E_I runs over n vertices sampled among the face's visible skin (its eyes,
brows, nostrils and mouth opening left out by the model's landmarks): p_i the vertex's
projection, I the photo in linear RGB (sRGB decoded) sampled there, a_i the colour model's
albedo, B the second-order spherical harmonics of the camera-space normal
(``core.texture.shading``) and L (9,3) their coefficients per channel (which carry the
camera's gains; with ``SynthesisConfig.occlusion`` the head's occlusion of its own light,
``core.model.occlusion``, enters B or a).  rho is a truncated Huber norm on each vertex's colour residual (quadratic
up to ``huber`` sigmas, linear to ``outlier`` sigmas, constant beyond: hair, a beard, a
specular highlight, anything the colour model explains badly stops pulling); with
``image_from_start`` image_sigma and image_weight are the photo's own, estimated from its
residuals (``core.fitting.synthesis_scale``).  E_F holds the
51 inner points q_j on their model vertices and, when given, the 17 outline points o_k on the
model's current occluding contour (``core.fitting.outline``: dynamic correspondence), in cm
through the start's scale s0 (px/cm); its
weight falls level by level (``point_weights``) as the image term takes over.  The priors
are those of the landmark fit (Eq. 21-22 divided by eta), and the expression weights e are
also held near the landmark fit's e0 by a Gaussian, ||e - e0||^2 / expression_sd^2, added
to the E above (the photo's colours alone would rather be explained by expressions).  The
colour coefficients and light are fitted alone first (``appearance_iterations``).

Deviations, said plainly: the paper's stochastic Newton on random triangles is replaced by
Levenberg-Marquardt with analytic Jacobians on a deterministic sample of visible vertices
(the same vertices while the visibility does not change), coarse to fine (the photo blurred
by ``blur_cm`` of face per level); within an iteration the vertices' model-space normals are
held fixed (their rotation is differentiated, their change with the shape is not) and the
visibility, samples and outline correspondences are refreshed between iterations.  The
light is spherical harmonics rather than the paper's Phong model.  The camera is the
landmark fit's weak perspective.  The result is the iterate of least total cost E measured
on the finest level, never worse than the start.

Coordinates: model cm (y up, +z front); image px (x right, y down).  Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import Cancelled, InvalidInput, LikenessError
from ..model.camera import Pose, rodrigues
from ..texture.shading import N_SH, srgb_to_linear
from .map_fit import OBSERVABLE_EXPRESSIONS
from .synthesis_anchor import Anchor
from .synthesis_config import SynthesisConfig
from .synthesis_cost import _Problem, _State, _total, skin_vertices
from .synthesis_pairs import ratio_spread
from .synthesis_scale import residual_scale
from .synthesis_steps import expressions_out, identity_unseen

__all__ = ["SynthesisConfig", "SynthesisFit", "fit_synthesis", "skin_vertices",
           "colour_model_or_standin", "StandInColour"]

#: Levenberg-Marquardt's first damping, relative to the diagonal (Marquardt).
_MU0 = 1e-3


@dataclass(frozen=True, eq=False)
class SynthesisFit:
    """identity (K,); expression (E,) weights over all the model's shapes (zero where not
    fitted); colour (k,) the colour model's coefficients; lighting (9,3) spherical harmonics
    per channel, linear RGB (``core.texture.shading``); pose; cost_start, cost: the total E
    (finest level) at the start and of the result; iterations run; accepted: of them, the
    steps that lowered the cost; photometric_rms: RMS colour residual (linear RGB, per
    channel) over the sampled skin the robust norm keeps; samples (n,) the image term's
    vertices at the end; outline (17,) the outline's vertices at the end (None: no outline);
    albedo: the (N,3) linear albedo of every model vertex; image_sigma, image_weight: the
    colour term's scale (linear RGB) and weight the shape's iterations used (the config's,
    or with ``image_from_start`` the photo's, ``core.fitting.synthesis_scale``); residuals
    (n,3): the photo's linear colours less the modelled ones at ``samples`` (finest level)."""

    identity: np.ndarray
    expression: np.ndarray
    colour: np.ndarray
    lighting: np.ndarray
    pose: Pose
    cost_start: float
    cost: float
    iterations: int
    accepted: int
    photometric_rms: float
    samples: np.ndarray
    outline: np.ndarray = None
    albedo: np.ndarray = None
    image_sigma: float = None
    image_weight: float = None
    residuals: np.ndarray = None


@dataclass(frozen=True, eq=False)
class StandInColour:
    """A colour model with a mean only (one skin tone everywhere, no modes): the interface of
    ``core.model.colour.ColourModel`` used here, for when no colour model is installed."""

    vertices: np.ndarray
    mean: np.ndarray
    modes: np.ndarray
    skin: np.ndarray

    @property
    def n_modes(self):
        return self.modes.shape[0]

    def head_albedo(self, n_vertices, coefficients=None):
        out = np.tile(self.skin.astype(np.float64), (n_vertices, 1))
        a = self.mean.astype(np.float64).copy()
        if coefficients is not None and len(coefficients):
            a += np.tensordot(np.asarray(coefficients, np.float64),
                              self.modes[:len(coefficients)], 1)
        out[self.vertices] = a
        return out


#: The stand-in's skin tone: sRGB (200, 155, 130), linear.
STANDIN_SKIN = srgb_to_linear(np.array([200.0, 155.0, 130.0]) / 255.0)


def colour_model_or_standin(model):
    """``core.model.colour.load_colour_model()`` when it is installed, else a
    ``StandInColour`` over the face region (the constant skin tone ``STANDIN_SKIN``)."""
    try:
        from ..model.colour import load_colour_model
        return load_colour_model()
    except (ImportError, LikenessError, OSError):
        a, b = model.regions["face"]
        v = np.arange(a, b)
        return StandInColour(v, np.tile(STANDIN_SKIN, (len(v), 1)).astype(np.float32),
                             np.zeros((0, len(v), 3), np.float32),
                             STANDIN_SKIN.astype(np.float32))


def _blur(image, sigma):
    """Separable Gaussian blur of (H,W,C) float32 by sigma px (edges repeated)."""
    if sigma < 0.3:
        return image
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    out = np.pad(image, ((0, 0), (r, r), (0, 0)), mode="edge")
    out = sum(w * out[:, i:i + image.shape[1]] for i, w in enumerate(k))
    out = np.pad(out, ((r, r), (0, 0), (0, 0)), mode="edge")
    return sum(w * out[i:i + image.shape[0]] for i, w in enumerate(k)).astype(np.float32)


class _Level:
    """The photo at one level: a crop of it in linear RGB, blurred, sampled bilinearly at
    original-image pixel coordinates, with the interpolant's exact derivative."""

    def __init__(self, crop, origin, sigma):
        self.image = _blur(crop, sigma).astype(np.float64)
        self.origin = np.asarray(origin, np.float64)

    def sample(self, p, gradient=True):
        """Colours (n,3) at p (n,2) px and, if asked, their derivative (n,3,2) by x, y."""
        img = self.image
        h, w = img.shape[:2]
        x = np.clip(p[:, 0] - self.origin[0], 0, w - 1)
        y = np.clip(p[:, 1] - self.origin[1], 0, h - 1)
        x0 = np.minimum(np.floor(x).astype(np.int64), w - 2)
        y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        i00, i01 = img[y0, x0], img[y0, x0 + 1]
        i10, i11 = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
        top = i00 + fx * (i01 - i00)
        bottom = i10 + fx * (i11 - i10)
        colour = top + fy * (bottom - top)
        if not gradient:
            return colour, None
        gx = (1 - fy) * (i01 - i00) + fy * (i11 - i10)
        gy = bottom - top
        return colour, np.stack([gx, gy], -1)


def _step(problem, st, delta):
    o = problem.offsets
    w = delta[o[3]:o[4]]
    pose = Pose(st.pose.rotation @ rodrigues(w), st.pose.scale + delta[o[4]],
                st.pose.translation + delta[o[5]:o[6]])
    return _State(st.c + delta[o[0]:o[1]], np.clip(st.e + delta[o[1]:o[2]], 0.0, 1.0),
                  st.b + delta[o[2]:o[3]], pose,
                  st.L + delta[o[6]:o[7]].reshape(3, N_SH).T)


def _normal_equations(problem, st, blocks):
    """H (P,P), g (P,) of the Gauss-Newton step: (H + damping) delta = g."""
    P = problem.offsets[-1]
    o = problem.offsets
    H = np.zeros((P, P))
    g = np.zeros(P)
    for blk in blocks:
        r, w, Jm = blk[0], blk[1], blk[2]
        Jw = Jm * w[:, None]
        H += Jm.T @ Jw
        g += Jw.T @ r
    # The priors: ||c||^2, ||b||^2 (Hessian 1 each), the expressions' linear term.
    idx = np.r_[o[0]:o[1], o[2]:o[3]]
    H[idx, idx] += 1.0
    g[o[0]:o[1]] -= st.c
    g[o[2]:o[3]] -= st.b
    sd = problem.config.expression_sd
    g[o[1]:o[2]] -= 1.0 / problem.config.expression_mean + (st.e - problem.e0) / sd ** 2
    H[np.arange(o[1], o[2]), np.arange(o[1], o[2])] += 1.0 / sd ** 2
    if problem.anchor is not None:
        problem.anchor.add(H, g, st, o)
    return H, g


def fit_synthesis(pixels, start, points, point_vertices, model, config=SynthesisConfig(),
                  outline=None, expressions=OBSERVABLE_EXPRESSIONS, colour=None,
                  progress=None, cancel=None):
    """Refine a landmark fit by analysis-by-synthesis (the module docstring's Eq. 25).

    pixels (H,W,3) uint8 RGB, sRGB; start: the ``core.fitting.LandmarkFit`` to start from
    (its identity, expression weights over all the model's shapes and pose); points (n,2) px
    and point_vertices (n,) its points and their model vertices; outline (17,2) px, the iBUG
    jaw-line points, or None; expressions: the names of the expression shapes refined (as
    the start's ``LandmarkFitConfig.expressions``; the others stay 0); colour: a colour model (None:
    ``colour_model_or_standin``); progress(fraction in [0,1], message) and cancel() are
    called every iteration (cancel() true raises ``Cancelled``).  Returns a SynthesisFit.
    """
    img = np.asarray(pixels)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InvalidInput(f"fit_synthesis needs an (H, W, 3) RGB photo; got shape {img.shape}.")
    q = np.asarray(points, np.float64).reshape(-1, 2)
    if outline is not None:
        outline = np.asarray(outline, np.float64)
        if outline.shape != (17, 2) or not np.isfinite(outline).all():
            raise InvalidInput("The outline is the 17 jaw-line points of the iBUG 68, (17, 2) "
                               f"pixels; got shape {outline.shape}.")
    h, w = img.shape[:2]
    colour = colour if colour is not None else colour_model_or_standin(model)
    names = list(model.expression_names)
    start_e = np.zeros(len(names)) if start.expression is None else np.asarray(start.expression)
    unknown = [n for n in expressions if n not in names]
    if unknown:
        raise InvalidInput(f"fit_synthesis: the model has no expression shapes "
                           f"{', '.join(unknown)}.")
    problem = _Problem(model, colour, q, point_vertices, outline, config,
                       [names.index(n) for n in expressions], w, h, start.pose.scale)
    problem.e0 = start_e[problem.chosen].astype(np.float64)
    c0 = np.zeros(problem.K)
    c0[:len(start.identity)] = start.identity
    st = _State(c0, start_e[problem.chosen].astype(np.float64), np.zeros(problem.Kb),
                start.pose, np.zeros((N_SH, 3)))
    if Anchor.wanted(config):
        problem.anchor = Anchor(config, model, start.pose.rotation, c0)
    # The crop of the photo around the face, in linear RGB.
    X = problem.face_shape(st)
    p = st.pose.project(X)
    margin = 0.25 * (p.max(0) - p.min(0)) + 8
    lo = np.maximum(np.floor(p.min(0) - margin), 0).astype(int)
    hi = np.minimum(np.ceil(p.max(0) + margin), [w - 1, h - 1]).astype(int)
    crop = srgb_to_linear(img[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1] / 255.0).astype(np.float32)
    levels = [_Level(crop, lo, b * st.pose.scale) for b in config.blur_cm]
    finest = levels[-1]
    last_weight = config.point_weights[-1]

    def true_cost(state):
        fixed = problem.refresh(state, last_weight)
        return problem.cost(state, fixed, finest), fixed

    fixed = problem.refresh(st, last_weight)
    if config.image and len(fixed["samples"]) >= 50:
        st.L = problem.light(st, fixed, finest)
        if config.image_term == "ratio" and config.ratio_from_start:
            problem.ratio_sigma = max(config.ratio_sigma, ratio_spread(problem, st, fixed, finest))
    cost_start, fixed = true_cost(st)
    start_state = st.copy()
    best, best_cost, best_fixed = start_state, cost_start, fixed
    total = config.image or problem.outline is not None
    done = accepted = 0
    o = problem.offsets
    appearance = np.r_[o[2]:o[3], o[6]:o[7]]          # the colour coefficients and the light
    modes = problem.K if config.shape_modes is None else min(config.shape_modes, problem.K)
    weights = np.array([o[1] + k for k, j in enumerate(problem.chosen)
                        if names[j] not in config.held_expressions], np.int64)
    weights = weights if config.shape_expressions else np.arange(0)
    camera = {"none": np.arange(o[3], o[6]), "rotation": np.arange(o[4], o[6]),
              "camera": np.arange(0)}[config.pose_held]
    shaping = np.r_[np.arange(o[0], o[0] + modes), weights, camera]
    if config.image_term != "ratio" or config.ratio_appearance:
        shaping = np.r_[shaping, appearance]
    shaping = None if len(shaping) == o[-1] else shaping
    schedule = [(levels[0], config.point_weights[0], appearance, "colour")] * (
        config.appearance_iterations if config.image else 0)
    for level, iters, pw in zip(levels, config.iterations, config.point_weights):
        schedule += [(level, pw, shaping, config.image_term)] * (
            iters if total and config.shape else 0)
    total = len(schedule)
    mu, previous = _MU0, None
    rescale = config.image and config.image_from_start and config.image_term == "colour"
    update = config.image_scale_update
    scaled = None                                  # the level the scale was last set on
    reshade = config.image and config.occlusion != "off" and config.occlusion_shape == "level"
    shaded = None                                  # the level the occlusion was last made on
    for level, pw, free, term in schedule:
        remeasure = False
        if reshade and free is not appearance and level is not shaded:
            shaded = level                             # the level's first shape iteration
            problem.set_occlusion(_own_occlusion(problem, st))
            remeasure = level is finest
        if rescale and free is not appearance and (update == "iteration" or level is not scaled):
            rescale, scaled = update != "start", level     # the shape's first iteration
            at = finest if update == "start" else level
            remeasure |= _scale_from(problem, st, at, last_weight) and (at is finest)
        if remeasure:
            # The total cost is measured with the new scale or occlusion: the start's and
            # the best's.
            cost_start, fixed = true_cost(start_state)
            candidate, candidate_fixed = best, best_fixed
            best, best_cost, best_fixed = start_state, cost_start, fixed
            if candidate is not start_state:
                c, f = true_cost(candidate)
                if c < best_cost:
                    best, best_cost, best_fixed = candidate, c, f
        if (level, term) != previous:
            mu, previous = _MU0, (level, term)
        if cancel is not None and cancel():
            raise Cancelled("Reconstruction cancelled.")
        fixed = problem.refresh(st, pw)
        blocks, prior = problem.terms(st, fixed, level, term=term)
        current = _total(blocks, prior)
        if level is finest and term == config.image_term and current < best_cost:      # the total cost E of st
            best, best_cost, best_fixed = st, current, fixed
        if config.expressions_lips_cm > 0 and term == "colour" and free is not appearance:
            blocks = expressions_out(problem, blocks, fixed)
        if config.identity_unseen > 0 and term == "colour" and free is not appearance:
            blocks = identity_unseen(problem, blocks, config.identity_unseen)
        H, g = _normal_equations(problem, st, blocks)
        if free is not None:                       # the others held: their rows out
            keep = np.zeros(len(g), bool)
            keep[free] = True
            H = np.where(keep[:, None] & keep[None, :], H, np.diag(np.where(keep, 0, 1.0)))
            g = np.where(keep, g, 0.0)
        diag = np.maximum(np.diag(H), 1e-9)
        for _try in range(6):
            trial = _step(problem, st, np.linalg.solve(H + mu * np.diag(diag), g))
            if problem.cost(trial, fixed, level, term) < current:
                st, mu = trial, max(mu / 3, 1e-7)
                accepted += 1
                break
            mu *= 10
        done += 1
        if progress is not None:
            progress(done / total, f"analysis by synthesis {done}/{total}")
    if done:
        final_cost, fixed = true_cost(st)
        if final_cost < best_cost:
            best, best_cost, best_fixed = st, final_cost, fixed
    fixed = best_fixed
    if config.image and config.image_term == "ratio" and done and len(fixed["samples"]):
        best, best_cost = _photo_gains(problem, best, fixed, finest, best_cost)
    rms, residuals = _photometric_rms(problem, best, fixed, finest)
    expression = np.zeros(len(names))
    expression[problem.chosen] = best.e
    albedo = colour.head_albedo(model.n_vertices, best.b) if hasattr(colour, "head_albedo") \
        else None
    return SynthesisFit(best.c, expression, best.b, best.L, best.pose, float(cost_start),
                        float(best_cost), done, accepted, rms, fixed["samples"],
                        fixed["outline"], albedo, float(problem.image_sigma),
                        float(problem.image_weight), residuals)


def _own_occlusion(problem, st):
    """The head's occlusion (``core.model.occlusion.head_occlusion``) of state st's whole
    shape, ``config.occlusion_directions`` directions at 256 px."""
    from ..model.occlusion import head_occlusion
    e = np.zeros(len(problem.model.expression_names))
    e[problem.chosen] = st.e
    X = problem.model.shape(st.c, e)
    return head_occlusion(problem.model, X, problem.config.occlusion_directions, 256)


def _scale_from(problem, st, level, point_weight):
    """Set the colour term's scale and weight from the residuals at state st
    (``synthesis_scale.residual_scale``; the weight its count of effectively independent
    residuals times ``image_scale_weight``); False (nothing changed) with too few samples."""
    cfg = problem.config
    fixed = problem.refresh(st, point_weight)
    if len(fixed["samples"]) < 50:
        return False
    observed, modelled = problem.colours(st, fixed, level)
    sigma, n_eff = residual_scale(observed - modelled, problem.model.mean[fixed["samples"]],
                                  cfg.independent_block_cm, cfg.outlier)
    trust = (1.0 if not cfg.image_trust_sigma > 0
             else min(1.0, (cfg.image_trust_sigma / sigma) ** 2))
    problem.image_sigma = sigma
    problem.image_weight = cfg.image_scale_weight * n_eff * trust
    return True


def _photo_gains(problem, st, fixed, level, cost):
    """(state, its total cost): st with its light scaled per channel by the median ratio of
    the photo's colours to the modelled ones over the samples, when that does not raise the
    total cost (else st).  The "ratio" term is blind to a per-channel gain, so its
    iterations leave the light's level where they drift it; this puts it back at the
    photo's for the texture's light and the preview's render."""
    observed, modelled = problem.colours(st, fixed, level)
    ok = modelled > 0.02
    gains = np.array([np.median(observed[ok[:, k], k] / modelled[ok[:, k], k])
                      if ok[:, k].sum() >= 10 else 1.0 for k in range(3)])
    trial = st.copy()
    trial.L = st.L * np.clip(gains, 0.1, 10.0)[None, :]
    trial_cost = problem.cost(trial, fixed, level)
    return (trial, trial_cost) if trial_cost <= cost else (st, cost)


def _photometric_rms(problem, st, fixed, level):
    """(RMS colour residual (linear RGB, per channel) over the samples the robust norm keeps,
    the residuals (n,3) at every sample)."""
    if not len(fixed["samples"]):
        return float("nan"), np.zeros((0, 3))
    observed, modelled = problem.colours(st, fixed, level)
    r = observed - modelled
    keep = np.linalg.norm(r, axis=1) <= problem.config.outlier * problem.image_sigma
    return (float(np.sqrt((r[keep] ** 2).mean())) if keep.any() else float("nan")), r
