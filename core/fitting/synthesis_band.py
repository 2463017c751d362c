"""The image term's skin without the band along the jaw (``SynthesisConfig.jaw_band_cm``,
``core.fitting.synthesis``): on real photos the skin just inside and beneath the jaw line is
where the rendered face meets the neck, its shadow under the chin, a beard's edge, or the
background when the model's jaw lies outside the person's; the colour model explains none
of those.

The jaw line is the polyline through the model's 17 fixed outline vertices
(``model.landmarks68[:17]``, ear to ear over the chin) on the mean face.  A skin vertex is
in the band when it lies within ``band_cm`` of that polyline (3D, cm), or beneath it: lower
(model y) than the polyline at its own x, the underside of the jaw and chin.

The nose (``SynthesisConfig.nose_cm``): on the james renders (the scan's own photo texture,
its light baked in) the image term reshapes the nose to explain the shine on its ridge and
tip and the shadows beside it; ``near_nose`` are the skin vertices within ``nose_cm`` of the
nose's nine points (iBUG 27-35: the bridge, the tip, the nostrils' base) on the mean face.
Plain numpy.
"""

import numpy as np

__all__ = ["jaw_band", "without_jaw_band", "near_points", "near_nose", "image_skin"]


def jaw_band(model, vertices, band_cm):
    """(n,) bool: which of the model vertices ``vertices`` (n,) lie in the band (within
    ``band_cm`` cm of the mean face's jaw line, or beneath it)."""
    X = model.mean[np.asarray(vertices)].astype(np.float64)
    J = model.mean[model.landmarks68[:17]].astype(np.float64)
    near = np.full(len(X), np.inf)
    for a, b in zip(J[:-1], J[1:]):
        t = np.clip((X - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        near = np.minimum(near, np.linalg.norm(X - (a + t[:, None] * (b - a)), axis=1))
    order = np.argsort(J[:, 0])
    line_y = np.interp(X[:, 0], J[order, 0], J[order, 1])
    inside = (X[:, 0] > J[:, 0].min()) & (X[:, 0] < J[:, 0].max())
    return (near < band_cm) | (inside & (X[:, 1] < line_y))


def without_jaw_band(model, skin, band_cm, only=False):
    """(m',) int64: the skin vertices ``skin`` (m,) outside the band (all of them when
    ``band_cm`` is 0); ``only``: those inside it instead (the image term on the jaw's band
    alone)."""
    skin = np.asarray(skin, np.int64)
    if not band_cm > 0:
        return skin
    band = jaw_band(model, skin, band_cm)
    return skin[band if only else ~band]


def near_points(model, vertices, points, cm):
    """(n,) bool: which of the model vertices ``vertices`` (n,) lie within ``cm`` cm of one
    of the iBUG 68 points ``points`` (their model vertices) on the mean face."""
    X = model.mean[np.asarray(vertices)].astype(np.float64)
    N = model.mean[model.landmarks68[list(points)]].astype(np.float64)
    return np.min(np.linalg.norm(X[:, None] - N[None], axis=2), 1) < cm


def near_nose(model, vertices, nose_cm):
    """(n,) bool: which of the model vertices ``vertices`` (n,) lie within ``nose_cm`` cm
    of one of the nose's points (iBUG 27-35) on the mean face."""
    return near_points(model, vertices, range(27, 36), nose_cm)


def image_skin(model, skin, config):
    """(m',) int64: the skin vertices ``skin`` (m,) the image term samples under ``config``
    (a ``SynthesisConfig``): without (or, ``jaw_band_only``, only) the jaw's band
    ``jaw_band_cm``, without the nose within ``nose_cm`` and the lips within ``lips_cm`` of
    their points (iBUG 48-67; 0: kept)."""
    skin = without_jaw_band(model, skin, config.jaw_band_cm, config.jaw_band_only)
    skin = skin[~near_nose(model, skin, config.nose_cm)] if config.nose_cm > 0 else skin
    return skin[~near_points(model, skin, range(48, 68), config.lips_cm)] \
        if config.lips_cm > 0 else skin
