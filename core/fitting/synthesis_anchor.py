"""Anchors of the analysis-by-synthesis fit (``core.fitting.synthesis``) to its start, the
point fit: Gaussian priors added to Eq. 25 that hold what the image term should not move
where the colour model cannot follow the photo.

    E_A = ||phi||^2 / pose_sd^2 + ||c - c0||^2 / identity_anchor_sd^2
          + sum_regions (1 / m) sum_i ||B_i (c - c0)||^2 / region_sd^2

- phi (3,) radians: the rotation's change from the start's, log(R0^T R) (``pose_sd_deg``,
  degrees; on the james renders the image term turns a turned head 4-8 degrees further to
  explain its shading);
- c0 (K,) the start's identity: the identity held near the point fit's, not only near 0
  (``identity_anchor_sd``, in the modes' standard deviations);
- the anchored regions: B_i (3,K) the identity basis (cm) at a region's m face vertices (the
  narrow face, mean face), its shape held at the point fit's (region_sd, cm: the RMS
  displacement of its vertices by the identity's change that costs one unit), however the
  rest of the face moves the identity.  Two regions, each with its own sd (0: off):
  the nose, the vertices within ``nose_anchor_cm`` of the nose's points (iBUG 27-35;
  ``nose_anchor_sd``); the jaw, ``lower_face``: the vertices within ``jaw_anchor_cm`` of the
  jaw line (the polyline through the model's 17 fixed outline vertices) or below the mouth
  corners' level (iBUG 48, 54) between the jaw line's ends: the chin, the lower lip's skin
  and the jaw's underside (``jaw_anchor_sd``).

Each term is quadratic in the Gauss-Newton step (the rotation's to first order: R' = R
exp([w]) gives phi' = phi + w); the total cost that accepts a step and picks the result
measures them exactly.  Plain numpy.
"""

import numpy as np

from ..model.camera import rotation_log
from .synthesis_band import jaw_band, near_nose

__all__ = ["Anchor", "lower_face", "anchored_regions"]


def lower_face(model, vertices, cm):
    """(n,) bool: which of the model vertices ``vertices`` (n,) are the jaw's region on the
    mean face: within ``cm`` cm of the jaw line (``synthesis_band.jaw_band``'s polyline, or
    beneath it) or lower (model y) than the mouth corners (iBUG 48, 54) between the jaw
    line's ends (model x)."""
    X = model.mean[np.asarray(vertices)].astype(np.float64)
    J = model.mean[model.landmarks68[:17]].astype(np.float64)
    corners = model.mean[model.landmarks68[[48, 54]], 1].astype(np.float64)
    inside = (X[:, 0] > J[:, 0].min()) & (X[:, 0] < J[:, 0].max())
    return jaw_band(model, vertices, cm) | (inside & (X[:, 1] < corners.max()))


def anchored_regions(config, model):
    """[(name, vertices (m,) int64, sd cm)]: the regions ``config`` anchors (sd > 0), among
    the narrow face's vertices."""
    a, b = model.regions.get("narrow_face", model.regions["face"])
    ids = np.arange(a, b)
    out = []
    if config.nose_anchor_sd > 0:
        out.append(("nose", ids[near_nose(model, ids, config.nose_anchor_cm)],
                    config.nose_anchor_sd))
    if config.jaw_anchor_sd > 0:
        out.append(("jaw", ids[lower_face(model, ids, config.jaw_anchor_cm)],
                    config.jaw_anchor_sd))
    return out


class Anchor:
    """The anchors E_A (module docstring) of a ``SynthesisConfig`` to a start: rotation R0
    (3,3), identity c0 (K,); model: the morphable model (its identity basis at the nose)."""

    def __init__(self, config, model, R0, c0):
        self.R0 = np.asarray(R0, np.float64)
        self.c0 = np.asarray(c0, np.float64).copy()
        self.rot_w = (0.0 if not config.pose_sd_deg > 0
                      else 1.0 / np.radians(config.pose_sd_deg) ** 2)
        self.id_w = (0.0 if not config.identity_anchor_sd > 0
                     else 1.0 / config.identity_anchor_sd ** 2)
        self.regions = None                      # (K,K): the regions' quadratic form, summed
        for _name, ids, sd in anchored_regions(config, model):
            B = model.identity[:, ids, :].astype(np.float64)             # (K,m,3)
            B = B.reshape(len(B), -1).T                                    # (3m,K)
            Q = B.T @ B / (len(ids) * sd ** 2)                             # (K,K)
            self.regions = Q if self.regions is None else self.regions + Q

    @staticmethod
    def wanted(config):
        """Whether ``config`` asks for any anchor."""
        return (config.pose_sd_deg > 0 or config.identity_anchor_sd > 0
                or config.nose_anchor_sd > 0 or config.jaw_anchor_sd > 0)

    def cost(self, st):
        """E_A (float) at state st (its ``pose.rotation`` and identity ``c``)."""
        out = 0.0
        if self.rot_w:
            phi = rotation_log(self.R0.T @ st.pose.rotation)
            out += self.rot_w * float(phi @ phi)
        dc = st.c - self.c0
        if self.id_w:
            out += self.id_w * float(dc @ dc)
        if self.regions is not None:
            out += float(dc @ self.regions @ dc)
        return out

    def add(self, H, g, st, offsets):
        """Add E_A's Gauss-Newton terms to H (P,P) and g (P,) in place (the step solves
        (H + damping) delta = g; offsets: the parameters' block starts, ``_Problem``'s)."""
        o = offsets
        if self.rot_w:
            phi = rotation_log(self.R0.T @ st.pose.rotation)
            k = np.arange(o[3], o[4])
            H[k, k] += self.rot_w
            g[o[3]:o[4]] -= self.rot_w * phi
        dc = st.c - self.c0
        if self.id_w:
            k = np.arange(o[0], o[1])
            H[k, k] += self.id_w
            g[o[0]:o[1]] -= self.id_w * dc
        if self.regions is not None:
            H[o[0]:o[1], o[0]:o[1]] += self.regions
            g[o[0]:o[1]] -= self.regions @ dc
