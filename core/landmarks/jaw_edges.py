"""The face's outline moved onto the photo's edges (beyond the paper; issue 15).

After the outline network (``core.landmarks.outline_net``), each of the 17 jaw-line points
is searched for along its line normal (``outline_net.line_frames``: from its neighbours,
pointing out of the face) for the place where the photo changes from one colour to another:
the face against the background, the jaw against the neck's shadow.  The profile is read
in the original photo (bilinear, each sample the mean of a short strip across the normal),
in units of the face's size: ``iod``, the distance of the outer eye corners (the inner
points' first and fourth, ``core.landmarks.points.NAMES``).  At each split ``t`` of the
profile (offset along the normal, within ``reach`` iod), the ``window`` iod of the profile
on either side are compared: their mean colours' distance over their pooled standard
deviation (plus ``floor`` levels), a step's contrast measured against the texture around it
(stubble, skin pores and noise give steps that are small for their spread).  That score
times a Gaussian prior on ``t`` (sigma ``prior`` iod: the network's point is likely) picks
the split; the point moves there by ``gain`` of the way when the score exceeds ``gate``
and both windows lie inside the photo, else stays.  The moves are then median-filtered
over each point and its two neighbours (an isolated jump is not trusted).

Coordinates: image px, x right, y down; colours RGB levels 0-255.  Plain numpy.
"""

from dataclasses import dataclass, replace
import time

import numpy as np

from ..errors import InvalidInput
from ..io.imageops import bilinear_sample
from .outline_net import line_frames

__all__ = ["JawEdgeConfig", "jaw_steps", "refine_jaw", "refined_jaw"]


@dataclass(frozen=True)
class JawEdgeConfig:
    """enabled: run after the outline network (``core.landmarks.locating.locate_in_image``);
    reach: how far the split is searched along the normal, each way (iod); window: the
    length compared on each side of a split (iod); step: the profile's spacing (iod);
    strip: half the length, across the normal, of the strip each sample averages (iod);
    prior: sigma of the Gaussian prior on the move (iod; 0: flat); gate: the least score
    (contrast over pooled spread) a move needs; floor: levels added to the spread; gain:
    the share of the found move taken; smooth: median of each move with its neighbours'."""

    enabled: bool = False
    reach: float = 0.08
    window: float = 0.05
    step: float = 0.004
    strip: float = 0.015
    prior: float = 0.04
    gate: float = 3.0
    floor: float = 2.0
    gain: float = 1.0
    smooth: bool = True

    def __post_init__(self):
        if not isinstance(self.enabled, bool) or not isinstance(self.smooth, bool):
            raise InvalidInput("JawEdgeConfig.enabled and .smooth are True or False; got "
                               f"{self.enabled!r} and {self.smooth!r}.")
        for name in ("reach", "window", "step"):
            if not getattr(self, name) > 0:
                raise InvalidInput(f"JawEdgeConfig.{name} is a length in eye distances, "
                                   f"above 0; got {getattr(self, name)!r}.")
        for name in ("strip", "prior", "gate", "floor"):
            if not getattr(self, name) >= 0:
                raise InvalidInput(f"JawEdgeConfig.{name} is 0 or more; got "
                                   f"{getattr(self, name)!r}.")
        if not 0.0 <= self.gain <= 1.0:
            raise InvalidInput(f"JawEdgeConfig.gain is a share from 0 to 1; got {self.gain!r}.")


def jaw_steps(image, outline, iod, config=JawEdgeConfig()):
    """The steps along each outline point's normal: (splits (S,) px offsets along the
    outward normal, scores (17, S) contrast over pooled spread, valid (17, S) bool: both
    windows inside the image, normals (17, 2)).  image (H, W, 3) RGB; outline (17, 2) px;
    iod: the outer eye corners' distance, px."""
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[..., None]
    p = np.asarray(outline, np.float64)
    n, tangent = line_frames(p)
    step = config.step * iod
    w = max(1, int(round(config.window / config.step)))
    k = int(round(config.reach / config.step))
    t = (np.arange(-k - w, k + w) + 0.5) * step            # sample centres; splits between
    m = max(0, int(round(config.strip / config.step)))
    u = np.arange(-m, m + 1) * step                        # across the normal
    at = (p[:, None, None, :] + t[None, :, None, None] * n[:, None, None, :]
          + u[None, None, :, None] * tangent[:, None, None, :])          # (17, T, U, 2)
    height, width = img.shape[:2]
    x, y = at[..., 0], at[..., 1]
    inside = (x >= 0) & (x <= width - 1) & (y >= 0) & (y <= height - 1)
    colours = bilinear_sample(img, x, y).astype(np.float64)
    prof = colours.mean(2)                                           # (17, T, C)
    inside = inside.all(2)
    zero = np.zeros((len(p), 1))
    c1 = np.concatenate([zero[..., None].repeat(prof.shape[-1], -1), np.cumsum(prof, 1)], 1)
    c2 = np.concatenate([zero, np.cumsum((prof ** 2).sum(-1), 1)], 1)
    bad = np.concatenate([zero, np.cumsum(~inside, 1)], 1)
    s = np.arange(w, len(t) - w + 1)                       # split before sample s
    mi, mo = (c1[:, s] - c1[:, s - w]) / w, (c1[:, s + w] - c1[:, s]) / w
    vi = (c2[:, s] - c2[:, s - w]) / w - (mi ** 2).sum(-1)
    vo = (c2[:, s + w] - c2[:, s]) / w - (mo ** 2).sum(-1)
    spread = np.sqrt(np.maximum(vi + vo, 0.0) / 2)
    scores = np.linalg.norm(mo - mi, axis=-1) / (spread + config.floor + 1e-9)
    valid = (bad[:, s + w] - bad[:, s - w]) == 0
    return (s - k - w) * step, scores, valid, n


def refine_jaw(image, outline, iod, config=JawEdgeConfig()):
    """The outline (17, 2) px moved onto the photo's steps (module docstring): (17, 2) px.
    image (H, W, 3) RGB; iod: the outer eye corners' distance, px."""
    p = np.asarray(outline, np.float64)
    if p.shape != (17, 2) or not np.isfinite(p).all() or not iod > 0:
        raise InvalidInput("refine_jaw needs the 17 outline points (17, 2) px and the eye "
                           f"distance above 0; got shape {p.shape} and {iod!r}.")
    splits, scores, valid, n = jaw_steps(image, p, iod, config)
    weighted = np.where(valid, scores, 0.0)
    if config.prior > 0:
        weighted = weighted * np.exp(-0.5 * (splits / (config.prior * iod)) ** 2)
    best = np.argmax(weighted, 1)
    rows = np.arange(len(p))
    move = np.where(valid[rows, best] & (scores[rows, best] > config.gate), splits[best], 0.0)
    if config.smooth:
        padded = np.r_[move[0], move, move[-1]]
        move = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), 0)
    return p + config.gain * move[:, None] * n


def refined_jaw(image, crop, found, config=JawEdgeConfig()):
    """A ``core.landmarks.locating.CornerResult`` of ``crop`` (a FaceCrop cut from ``image``
    (H, W, 3) uint8) with ``descent.outline`` moved by ``refine_jaw`` in the original photo
    (the eye distance from its inner points 0 and 3, the outer eye corners); its seconds
    added as "jaw_edges".  A result without an outline is returned as it is."""
    if found.descent.outline is None:
        return found
    t = time.perf_counter()
    outline = crop.to_original(found.descent.outline)
    eyes = crop.to_original(found.descent.positions[[0, 3]])
    moved = refine_jaw(image, outline, float(np.linalg.norm(eyes[1] - eyes[0])), config)
    return replace(found, descent=replace(found.descent, outline=crop.from_original(moved)),
                   timings=found.timings + (("jaw_edges", time.perf_counter() - t),))
