"""The analysis-by-synthesis stage's settings (``core.fitting.synthesis``, Eq. 25): one
frozen dataclass, validated where it is made."""

from dataclasses import dataclass

from ..errors import InvalidInput

__all__ = ["SynthesisConfig"]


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
    visible skin's count of independent residuals, one per ``independent_cm`` squared,
    times ``ratio_weight``);
    ratio_from_start: the scale is the larger of ``ratio_sigma`` and the pair residuals'
    robust spread at the start (what the model does not explain of this photo);
    ratio_relative_eps: the offset added to the modelled intensities before their log is
    ``synthesis_pairs.EPS`` times the modelled over the photo's mean per channel (the term
    exactly blind to a per-channel gain on the light; False: EPS itself);
    ratio_lips_cm: pairs with a vertex within this of the lips' points (mean face) left out
    (0: none); the appearance iterations and the start's light use the colour term either
    way; shape_modes: the identity modes (the first, of largest variance) the shape's
    iterations refine, the others held at the start's (None: all); shape_expressions: they
    refine the expression weights too (False: held at the start's); ratio_appearance: the
    "ratio" iterations refine the colour coefficients and the light too (False: held at
    the appearance iterations' fit, which the colour term makes); ratio_photo_gradient:
    the "ratio" steps follow the photo's own gradient as the vertices move (False: only the
    shading's change, the photo taken as locally flat: an inexact Gauss-Newton step whose
    cost is still the true one, so a step that raises it is refused);
    image_from_start: the colour term's scale and weight from the photo itself
    (``core.fitting.synthesis_scale``), set once, after the appearance iterations, at the
    shape's first iteration: image_sigma the colour residuals' robust spread there, and
    image_weight their count of effectively independent residuals (the samples over the
    design effect of ``independent_block_cm`` cubes on the mean face) times
    ``image_scale_weight``; the total cost, the start's included, is then measured with
    them (False: ``image_sigma`` and ``image_weight`` as set); image_scale_update: with
    image_from_start, "start" (set once, from the finest level's photo), "level" (set again
    at each level's first shape iteration from that level's photo, the blurred one on a
    coarse level, and the state reached) or "iteration" (so at every shape iteration: the
    scale follows the residuals as the fit explains them); the total cost is measured with
    the last scale set on the finest level;
    occlusion: the head's occlusion of its own light in the shading (``core.model.occlusion``,
    computed on the mean shape, held as the shape moves): "off" (the spherical-harmonics
    shading of the normal, as if nothing of the head hid any of the sky), "ambient" (that
    shading times the vertex's ambient occlusion), "transfer" (each vertex's occluded
    transfer: a light from the side darkens the side of the nose, one from above the eye
    sockets) or "relative" (the transfer over the ambient occlusion: only how the shadowing
    changes with the light's direction, for a colour model whose albedo was learned without
    occlusion and so already holds the average darkening); occlusion_shape: the occlusion
    of the model's mean shape ("mean", the shipped table) or made again on the current
    shape at each level's first shape iteration ("level", ``occlusion_directions``
    directions, about a second and a half each time);
    jaw_band_cm: the skin within this many cm of the jaw line (the mean face's, through the
    fixed outline vertices) and beneath it kept out of the image term
    (``core.fitting.synthesis_band``; 0: none); jaw_band_only: the image term on that band
    alone instead (a diagnostic: what the jaw's own pixels say); nose_cm: the skin within
    this many cm of the nose's points (iBUG 27-35, mean face) kept out of the image term
    (``synthesis_band.near_nose``; 0: none); lips_cm: the same for the lips' points (iBUG
    48-67; the colour term's, as ``ratio_lips_cm`` is the ratio term's); held_expressions: names of expression shapes
    the shape's iterations hold at the start's weights (the others refined as
    ``shape_expressions`` says; e.g. the jaw's, ("jawOpen", "jawLeft", "jawRight"), which
    move the chin);
    expressions_lips_cm: the colour term's samples within this many cm of the lips' points
    (iBUG 48-67, mean face; a large value: all of them) do not move the expression weights:
    their rows of the shape's Gauss-Newton step have no expression columns, so the weights
    follow the points, the priors and the rest of the skin (an inexact step: the total cost
    still measures those samples, and a step that raises it is refused; 0: none);
    identity_unseen: the colour term moves the identity only along what the points do not
    see: in the shape's iterations its rows' identity columns Jc become Jc V_u V_u^T, V_u the
    identity directions whose squared singular value in the point blocks' weighted Jacobian
    (the 51 points and the outline, as weighted in that iteration; the identity in the
    prior's units, precision 1) is below identity_unseen times the prior's precision
    (``synthesis_steps.identity_unseen``; an inexact step: the total cost still measures every
    term, and a step that raises it is refused; 0: off, the colour term's whole Jacobian);
    outline_match: the outline points' model vertices, "contour" (the current occluding
    contour's, matched each iteration, ``core.fitting.outline``) or "fixed" (the model's
    fixed outline vertices, as the default point fit has them,
    ``LandmarkFitConfig(outline="fixed")``; its weight there, an eighth of an inner point's,
    is outline_eta 8 * 0.36 = 2.88);
    pose_held: what of the camera the shape's iterations hold at the start's (the point
    fit's): "none", "rotation" or "camera" (rotation, scale and translation);
    pose_sd_deg: a Gaussian anchor of the rotation to the start's, this standard deviation in
    degrees of its change (0: none; ``core.fitting.synthesis_anchor``); identity_anchor_sd:
    one of the identity to the start's, in the modes' standard deviations (0: none; beside
    the prior ||c||^2 towards the mean); nose_anchor_sd: one of the nose's shape (the face
    vertices within ``nose_anchor_cm`` of the nose's points, mean face) to the start's, cm
    of its vertices' RMS displacement by the identity (0: none); jaw_anchor_sd: the same for
    the jaw's region (``synthesis_anchor.lower_face``: the face vertices within
    ``jaw_anchor_cm`` of the jaw line or below the mouth corners, mean face; 0: none);
    image_trust_sigma: with image_from_start, each time the scale is set the colour term's
    weight is multiplied by min(1, (image_trust_sigma / image_sigma)^2), the share of the
    residual's variance within what the colour model follows (linear RGB; 0: not)."""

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
    ratio_weight: float = 1.0
    ratio_from_start: bool = False
    ratio_relative_eps: bool = False
    ratio_lips_cm: float = 0.0
    shape_modes: int = None
    ratio_appearance: bool = True
    ratio_photo_gradient: bool = True
    shape_expressions: bool = True
    image_from_start: bool = False
    independent_block_cm: float = 2.0
    image_scale_weight: float = 1.0
    image_scale_update: str = "start"
    occlusion: str = "off"
    occlusion_shape: str = "mean"
    occlusion_directions: int = 64
    jaw_band_cm: float = 0.0
    jaw_band_only: bool = False
    nose_cm: float = 0.0
    lips_cm: float = 0.0
    held_expressions: tuple = ()
    expressions_lips_cm: float = 0.0
    identity_unseen: float = 0.0
    outline_match: str = "contour"
    pose_held: str = "none"
    pose_sd_deg: float = 0.0
    identity_anchor_sd: float = 0.0
    nose_anchor_sd: float = 0.0
    nose_anchor_cm: float = 1.5
    jaw_anchor_sd: float = 0.0
    jaw_anchor_cm: float = 1.5
    image_trust_sigma: float = 0.0

    def __post_init__(self):
        def fail(rule, value):
            raise InvalidInput(f"SynthesisConfig.{rule}; got {value!r}.")
        for name in ("enabled", "shape", "image", "outline", "texture_light",
                     "texture_light_whole", "ratio_from_start", "ratio_appearance", "ratio_relative_eps",
                     "ratio_photo_gradient", "shape_expressions", "image_from_start",
                     "jaw_band_only"):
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
        if self.image_scale_update not in ("start", "level", "iteration"):
            fail('image_scale_update is "start", "level" or "iteration"',
                 self.image_scale_update)
        if self.occlusion not in ("off", "ambient", "transfer", "relative"):
            fail('occlusion is "off", "ambient", "transfer" or "relative"', self.occlusion)
        if self.occlusion_shape not in ("mean", "level"):
            fail('occlusion_shape is "mean" or "level"', self.occlusion_shape)
        if not (isinstance(self.occlusion_directions, int) and self.occlusion_directions >= 8):
            fail("occlusion_directions is a whole number >= 8", self.occlusion_directions)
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
        for name in ("ratio_sigma", "independent_cm", "ratio_weight", "independent_block_cm",
                     "image_scale_weight"):
            if not getattr(self, name) > 0:
                fail(f"{name} must be above 0", getattr(self, name))
        if self.outline_match not in ("contour", "fixed"):
            fail('outline_match is "contour" or "fixed"', self.outline_match)
        if not (isinstance(self.held_expressions, tuple)
                and all(isinstance(n, str) for n in self.held_expressions)):
            fail("held_expressions is a tuple of expression names", self.held_expressions)
        if self.pose_held not in ("none", "rotation", "camera"):
            fail('pose_held is "none", "rotation" or "camera"', self.pose_held)
        for name in ("jaw_band_cm", "nose_cm", "lips_cm", "expressions_lips_cm",
                     "identity_unseen", "pose_sd_deg",
                     "identity_anchor_sd", "nose_anchor_sd", "jaw_anchor_sd",
                     "image_trust_sigma"):
            if not getattr(self, name) >= 0:
                fail(f"{name} is >= 0 (0: off)", getattr(self, name))
        if not self.light_threshold >= 0:
            fail("light_threshold is a relative light strength >= 0", self.light_threshold)
        for name in ("nose_anchor_cm", "jaw_anchor_cm"):
            if not getattr(self, name) > 0:
                fail(f"{name} is a distance in cm, > 0", getattr(self, name))
        if not 0 <= self.min_cos < 1:
            fail("min_cos is a cosine in [0, 1)", self.min_cos)
