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
camera's gains).  rho is a truncated Huber norm on each vertex's colour residual (quadratic
up to ``huber`` sigmas, linear to ``outlier`` sigmas, constant beyond: hair, a beard, a
specular highlight, anything the colour model explains badly stops pulling).  E_F holds the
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
from .synthesis_cost import _Problem, _State, _total, skin_vertices
from .synthesis_pairs import ratio_spread

__all__ = ["SynthesisConfig", "SynthesisFit", "fit_synthesis", "skin_vertices",
           "colour_model_or_standin", "StandInColour"]

#: Levenberg-Marquardt's first damping, relative to the diagonal (Marquardt).
_MU0 = 1e-3


@dataclass(frozen=True)
class SynthesisConfig:
    """enabled: run the stage (False: the landmark fit alone, the texture's light the
    left-right one of ``core.texture.illumination``);
    shape: refine the shape, expression and camera too (Eq. 25 whole); False: only the
    colour coefficients and the light are fitted (the appearance iterations) and the shape,
    expression and camera stay the landmark fit's: the light for the texture
    (``texture_light``) without the image term's pull on the shape (on real photos that
    pull does not yet beat the point fit, docs/accuracy.md);
    image: use the image term E_I (False: the points and outline only); outline: use the 17
    outline points when they are given; samples: visible skin vertices in E_I per iteration;
    blur_cm: per level, the Gaussian blur of the photo (its sigma in cm of face; 0 the photo
    itself), coarse to fine; iterations: Levenberg-Marquardt iterations per level (as many
    entries as ``blur_cm``); appearance_iterations: iterations first, on the coarsest level,
    of the colour coefficients and the light alone (the shape held: a face whose albedo is
    still the mean one would otherwise bend to explain its colours); point_weights: per level, the factor on E_F (falls as the image
    term takes over); image_weight: E_I's weight (the number of independent colour
    residuals it counts as, whatever ``samples`` is); image_sigma: the residual's scale,
    linear RGB; huber, outlier: the robust norm's corners, in image_sigmas; eta: the inner
    points' variance, cm^2 (Eq. 21); outline_eta: the outline points' (looser: a silhouette
    slides along itself); expression_mean: the mean of the expression weights' exponential
    prior (as ``LandmarkFitConfig``); expression_sd: how far (a standard deviation) the weights
    may move from the landmark fit's (the image term alone would rather explain the
    photo's colours by expressions); n_colour: colour modes fitted (None: all);
    min_cos: a vertex seen more obliquely than this cosine stays out of E_I; seed: of the
    vertex sample's order; texture_light: divide this fit's light out of the texture
    (``core.texture.relighting``) instead of the light the texture estimates from mirror
    pairs (``core.texture.illumination``); texture_light_whole: that light is the fit's
    whole spherical-harmonics light (``relighting.FittedLighting``); False: left and right
    from the mirror pairs, above, below and the front from the fit, shrunk by
    light_threshold (``relighting.AboveFrontLight``; the light's relative strength
    |(b_y, b_z)| lost, >= 0);
    image_term: the image term of the shape's iterations: "colour" (E_I above) or "ratio"
    (``core.fitting.synthesis_pairs``: the log-intensity differences of pairs of samples
    ``pair_cm`` (lo, hi) apart on the mean face, each sample with its ``pairs_per_sample``
    nearest, against the model's; scale ``ratio_sigma``, log intensity; weighted as the
    visible skin's count of independent residuals, one per ``independent_cm`` squared);
    ratio_from_start: the scale is the larger of ``ratio_sigma`` and the pair residuals'
    robust spread at the start (what the model does not explain of this photo);
    ratio_lips_cm: pairs with a vertex within this of the lips' points (mean face) left out
    (0: none); the appearance iterations and the start's light use the colour term either
    way; shape_modes: the identity modes (the first, of largest variance) the shape's
    iterations refine, the others held at the start's (None: all); shape_expressions: they
    refine the expression weights too (False: held at the start's); ratio_appearance: the
    "ratio" iterations refine the colour coefficients and the light too (False: held at
    the appearance iterations' fit, which the colour term makes); ratio_photo_gradient:
    the "ratio" steps follow the photo's own gradient as the vertices move (False: only the
    shading's change, the photo taken as locally flat: an inexact Gauss-Newton step whose
    cost is still the true one, so a step that raises it is refused)."""

    enabled: bool = False
    shape: bool = True
    image: bool = True
    outline: bool = True
    samples: int = 1000
    blur_cm: tuple = (0.1, 0.0)
    iterations: tuple = (5, 5)
    appearance_iterations: int = 2
    point_weights: tuple = (1.0, 0.5)
    image_weight: float = 1000.0
    image_sigma: float = 0.03
    huber: float = 1.5
    outlier: float = 5.0
    eta: float = 0.36
    outline_eta: float = 0.5
    expression_mean: float = 0.3
    expression_sd: float = 0.1
    n_colour: int = None
    min_cos: float = 0.25
    seed: int = 0
    texture_light: bool = False
    texture_light_whole: bool = False
    light_threshold: float = 0.2
    image_term: str = "colour"
    pair_cm: tuple = (0.5, 1.0)
    pairs_per_sample: int = 3
    ratio_sigma: float = 0.05
    independent_cm: float = 1.0
    ratio_from_start: bool = False
    ratio_lips_cm: float = 0.0
    shape_modes: int = None
    ratio_appearance: bool = True
    ratio_photo_gradient: bool = True
    shape_expressions: bool = True

    def __post_init__(self):
        def fail(rule, value):
            raise InvalidInput(f"SynthesisConfig.{rule}; got {value!r}.")
        for name in ("enabled", "shape", "image", "outline", "texture_light",
                     "texture_light_whole", "ratio_from_start", "ratio_appearance",
                     "ratio_photo_gradient", "shape_expressions"):
            if not isinstance(getattr(self, name), bool):
                fail(f"{name} is true or false", getattr(self, name))
        if not (self.shape or self.image):
            fail("shape false (the light alone) needs the image term (image true)", self.image)
        if not (isinstance(self.samples, int) and self.samples >= 50):
            fail("samples is a whole number of vertices, at least 50", self.samples)
        levels = len(self.blur_cm)
        if levels < 1 or any(not b >= 0 for b in self.blur_cm):
            fail("blur_cm is one blur (cm, >= 0) per level, at least one level", self.blur_cm)
        if len(self.iterations) != levels or any(
                not (isinstance(i, int) and i >= 0) for i in self.iterations):
            fail(f"iterations is one whole number >= 0 per level ({levels})", self.iterations)
        if len(self.point_weights) != levels or any(not w > 0 for w in self.point_weights):
            fail(f"point_weights is one factor > 0 per level ({levels})", self.point_weights)
        for name in ("image_weight", "image_sigma", "eta", "outline_eta", "expression_mean",
                     "expression_sd"):
            if not getattr(self, name) > 0:
                fail(f"{name} must be above 0", getattr(self, name))
        if not 0 < self.huber < self.outlier:
            fail("huber and outlier are sigmas with 0 < huber < outlier",
                 (self.huber, self.outlier))
        if self.n_colour is not None and not (isinstance(self.n_colour, int)
                                              and self.n_colour >= 0):
            fail("n_colour is a number of colour modes (or null for all)", self.n_colour)
        if self.image_term not in ("colour", "ratio"):
            fail('image_term is "colour" or "ratio"', self.image_term)
        if len(self.pair_cm) != 2 or not 0 <= self.pair_cm[0] < self.pair_cm[1]:
            fail("pair_cm is (lo, hi) cm with 0 <= lo < hi", self.pair_cm)
        if not (isinstance(self.pairs_per_sample, int) and self.pairs_per_sample >= 1):
            fail("pairs_per_sample is a whole number >= 1", self.pairs_per_sample)
        if self.shape_modes is not None and not (isinstance(self.shape_modes, int)
                                                 and self.shape_modes >= 0):
            fail("shape_modes is a number of identity modes (or null for all)",
                 self.shape_modes)
        if not self.ratio_lips_cm >= 0:
            fail("ratio_lips_cm is a distance in cm, >= 0", self.ratio_lips_cm)
        for name in ("ratio_sigma", "independent_cm"):
            if not getattr(self, name) > 0:
                fail(f"{name} must be above 0", getattr(self, name))
        if not self.light_threshold >= 0:
            fail("light_threshold is a relative light strength >= 0", self.light_threshold)
        if not 0 <= self.min_cos < 1:
            fail("min_cos is a cosine in [0, 1)", self.min_cos)


@dataclass(frozen=True, eq=False)
class SynthesisFit:
    """identity (K,); expression (E,) weights over all the model's shapes (zero where not
    fitted); colour (k,) the colour model's coefficients; lighting (9,3) spherical harmonics
    per channel, linear RGB (``core.texture.shading``); pose; cost_start, cost: the total E
    (finest level) at the start and of the result; iterations run; accepted: of them, the
    steps that lowered the cost; photometric_rms: RMS colour residual (linear RGB, per
    channel) over the sampled skin the robust norm keeps; samples (n,) the image term's
    vertices at the end; outline (17,) the outline's vertices at the end (None: no outline);
    albedo: the (N,3) linear albedo of every model vertex."""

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
    weights = np.arange(o[1], o[2]) if config.shape_expressions else np.arange(0)
    shaping = np.r_[np.arange(o[0], o[0] + modes), weights, np.arange(o[3], o[6])]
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
    for level, pw, free, term in schedule:
        if (level, term) != previous:
            mu, previous = _MU0, (level, term)
        if cancel is not None and cancel():
            raise Cancelled("Reconstruction cancelled.")
        fixed = problem.refresh(st, pw)
        blocks, prior = problem.terms(st, fixed, level, term=term)
        current = _total(blocks, prior)
        if level is finest and term == config.image_term and current < best_cost:      # the total cost E of st
            best, best_cost, best_fixed = st, current, fixed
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
    rms = _photometric_rms(problem, best, fixed, finest)
    expression = np.zeros(len(names))
    expression[problem.chosen] = best.e
    albedo = colour.head_albedo(model.n_vertices, best.b) if hasattr(colour, "head_albedo") \
        else None
    return SynthesisFit(best.c, expression, best.b, best.L, best.pose, float(cost_start),
                        float(best_cost), done, accepted, rms, fixed["samples"],
                        fixed["outline"], albedo)


def _photometric_rms(problem, st, fixed, level):
    """RMS colour residual (linear RGB, per channel) over the samples the robust norm keeps."""
    if not len(fixed["samples"]):
        return float("nan")
    observed, modelled = problem.colours(st, fixed, level)
    r = observed - modelled
    keep = np.linalg.norm(r, axis=1) <= problem.config.outlier * problem.config.image_sigma
    return float(np.sqrt((r[keep] ** 2).mean())) if keep.any() else float("nan")
