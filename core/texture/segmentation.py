"""Which pixels of the photo are the person's: face skin, hair, background, clothing (and
occluders), so that the texture takes only the person's colours (``core.texture.extraction``).

Seeded by what the fit knows: the inner face polygon (the convex hull of the face's inner
points, brows to lower lip) and, above the brows, the fitted skull less an ``inset`` (hair
or scalp, whatever its colour) are certainly the person; the rest of the fitted head's
projected silhouette is probably the person; a ring of ``SegmentationConfig.margin`` head
sizes beyond it probably background, and everything farther certainly background.  On a
crop around the head, reduced to about ``SegmentationConfig.megapixels``, a graph cut on
colour models (OpenCV's ``cv2.grabCut`` with that mask, its two colour models started from
the certain regions' colours alone, without randomness, ``core.texture.cut``) decides the
uncertain pixels; where OpenCV cannot be imported (a stock Blender), a numpy fallback
decides them from colour histograms of the certain regions and a prior from the
silhouette, smoothed over a small neighbourhood (no graph cut: weaker where the
background's colours are the person's).

The person's pixels are then split by colour: skin within ``skin_distance`` (a Mahalanobis
distance) of the colours inside the face polygon, and everything in the polygon, is face
skin; the rest of the person is hair (a beard too), whatever its hue or brightness, and
so is, above the brows, whatever of the person stands out past the fitted head (the
forehead lies inside it: grey or white hair as bright as the lit face is told from it
there by where it is, not by its colour).  The person's hair colour is the median of the
hair above the brows, inside and past the fitted skull (which is often mostly forehead),
away from the person's edge (where the background mixes into its pixels).  Below the chin
(``clothing_below`` face heights under the face's lowest seed point), what is not skin by
colour, not skin by hue (``_cooler_than_skin``: the neck in shadow or light) and not the
colour of the hair seen above the brows is clothing (a collar the graph cut took for the
person, a shirt); and so is, from there down, what is like neither the face's skin nor the
throat's (the person's colours just under the chin; in a colour photo also skin's hue, not
too dark) and reaches the bottom edge through such pixels (``_clothing_reach``: a dark
collar, a white one in a grey photo, a suit as dark as the hair); the rest background.
Occluders: glasses frames, found around the eyes (given their and the brows' points) as
thin structures darker than the skin either side of them (a morphological black-hat of the
luma), in connected pieces long enough to be a rim and only when one crosses the bridge of
the nose, where a face alone has no thin dark line (``core.texture.frames``; with OpenCV).
Other occluders are not told apart: a hand in front of the face is skin-coloured and
counts as skin (in shadow below the chin, unlike the face and the throat, it can reach the
bottom edge and be labelled clothing).

The result keeps the labels at the working resolution with the mapping to the photo; the
soft ``keep`` map (the person, feathered over ``feather`` head sizes; 0 on occluders) is
what the texture samples, bilinearly, so the mask is upscaled smoothly and its edge falls off
before the boundary; ``full_labels`` upscales the labels to the photo for pictures, the
person's edge placed where the upscaled soft map crosses one half.

Images are (H,W,3) uint8 RGB, y down, pixel centres at integers.
"""

from dataclasses import dataclass
from numbers import Integral

import numpy as np

from ..errors import InvalidInput
from ..io.opencv import have_opencv
from .cut import (MIN_SAMPLES, _box, _cooler_than_skin, _distance, _grabcut, _histogram_cut,
                  _skin_model)
from .frames import glasses_frames
from .masks import _convex_hull, _dilate, _feathered, _inside_polygon, _reached_from_bottom

__all__ = ["SegmentationConfig", "Segmentation", "segment_photo", "BlankPhoto", "CLASSES",
           "CLASS_COLOURS", "BACKGROUND", "SKIN", "HAIR", "CLOTHING", "OCCLUDER"]

BACKGROUND, SKIN, HAIR, CLOTHING, OCCLUDER = range(5)
#: Class names by label value.
CLASSES = ("background", "skin", "hair", "clothing", "occluder")
#: A colour per class (sRGB uint8) for pictures of a segmentation.
CLASS_COLOURS = np.array([[40, 40, 48], [235, 170, 140], [120, 70, 30], [60, 110, 200],
                          [230, 60, 200]], np.uint8)
METHODS = ("auto", "grabcut", "numpy")


class BlankPhoto(InvalidInput):
    """The photo around the head is one flat colour: nothing to segment."""


@dataclass(frozen=True)
class SegmentationConfig:
    """How the photo is segmented (``segment_photo``).

    enabled: segment at all (False: the texture takes every pixel the head covers);
    method: "grabcut" (OpenCV's graph cut), "numpy" (the fallback) or "auto" (grabcut where
    OpenCV imports); megapixels: the working size of the crop (millions of pixels; smaller
    photos are not enlarged); context: the crop is the head's bounding box grown by this
    many head sizes on each side (a head size: the square root of the silhouette's area);
    margin: head sizes beyond the silhouette that are only probably background (farther is
    certainly background); iterations: of the graph cut; skin_distance: a person's pixel is
    skin within this Mahalanobis distance of the face polygon's colours; clothing_below:
    face heights (of the seed points) under the face's lowest seed point (the chin pulled
    in by ``jaw_inset``) from which a pixel that is neither skin (by colour or hue, within
    ``skin_distance``) nor hair-coloured (within ``skin_distance`` of the hair above the
    brows) is clothing; clothing_reach: from there down, what is like neither the face's
    skin nor the throat's and reaches the bottom edge through such pixels is clothing too
    (``_clothing_reach``); feather: head sizes over which the ``keep``
    map falls from 1 inside the person to 0 at its edge; min_contrast: 8-bit levels of
    spread (standard deviation) the crop needs, below which the photo is refused as blank;
    min_hair: the hair above the brows must cover this share of the face polygon's area for
    its colour to be the person's hair colour (``Segmentation.hair``); inset: head sizes
    inside the silhouette's edge from which, above the brows, every pixel is the person's
    (the fitted skull: hair or scalp); jaw_inset: the fitted head's 17 jaw-line points,
    pulled this share of the way to the inner points' centre, close the certain face with
    the inner points (cheeks and chin, the 68-point face polygon less the fit's error):
    a cheek in hard shadow or highlight is as much the face as its lit side; frames: look
    for glasses frames around the eyes (needs the eyes' and brows' points and OpenCV, for
    the connected pieces; otherwise none are sought); frame_width: the widest frame bar, a
    share of the distance between the eyes' centres (the black-hat's radius); frame_contrast:
    8-bit levels of luma a frame bar is darker than the skin either side of it;
    frame_length: a dark thin piece counts as a frame when it reaches this share of the
    eyes' distance (shorter ones are wrinkles, lashes, eye corners).
    """

    enabled: bool = True
    method: str = "auto"
    megapixels: float = 0.1
    context: float = 0.3
    margin: float = 0.12
    iterations: int = 2
    skin_distance: float = 3.0
    clothing_below: float = 0.15
    feather: float = 0.02
    min_contrast: float = 2.0
    min_hair: float = 0.15
    inset: float = 0.06
    jaw_inset: float = 0.2
    clothing_reach: bool = True
    frames: bool = True
    frame_width: float = 0.05
    frame_contrast: float = 15.0
    frame_length: float = 0.35

    def __post_init__(self):
        if self.method not in METHODS:
            raise InvalidInput(f"segmentation method must be one of {', '.join(METHODS)}; got "
                               f"{self.method!r}.")
        if not (isinstance(self.iterations, Integral) and not isinstance(self.iterations, bool)
                and self.iterations >= 1):
            raise InvalidInput("segmentation iterations must be a whole number >= 1; got "
                               f"{self.iterations!r}.")
        if not 0.0 <= self.jaw_inset <= 1.0:
            raise InvalidInput(f"segmentation jaw_inset is a share in [0, 1]; got "
                               f"{self.jaw_inset}.")
        for name in ("megapixels", "context", "margin", "skin_distance", "feather", "inset",
                     "frame_width", "frame_contrast", "frame_length"):
            if not getattr(self, name) > 0:
                raise InvalidInput(f"segmentation {name} must be > 0; got "
                                   f"{getattr(self, name)!r}.")
        for name in ("clothing_below", "min_contrast", "min_hair"):
            if not getattr(self, name) >= 0:
                raise InvalidInput(f"segmentation {name} must be >= 0; got "
                                   f"{getattr(self, name)!r}.")


@dataclass(frozen=True, eq=False)
class Segmentation:
    """labels (h,w) uint8 (``CLASSES``) and keep (h,w) float32 in [0,1] (the person's
    pixels, feathered) on the working grid, which maps the photo's pixel (x, y) to
    ((x - origin[0]) * scale, (y - origin[1]) * scale); photo_shape (H, W); method the one
    used ("grabcut" or "numpy"); skin (3,) float, the face polygon's median colour; hair
    (3,) float, the median colour of the hair above the brows, away from the person's edge
    (None: less of it seen than ``SegmentationConfig.min_hair``)."""

    labels: np.ndarray
    keep: np.ndarray
    origin: tuple
    scale: float
    photo_shape: tuple
    method: str
    skin: np.ndarray
    hair: np.ndarray = None

    def _grid(self, x, y):
        return ((np.asarray(x, np.float32) - self.origin[0]) * self.scale,
                (np.asarray(y, np.float32) - self.origin[1]) * self.scale)

    def keep_at(self, x, y):
        """(n,) float32 in [0,1]: the keep map bilinearly at photo pixels x, y (n,); 0
        outside the crop."""
        gx, gy = self._grid(x, y)
        h, w = self.keep.shape
        inside = (gx >= 0) & (gx <= w - 1) & (gy >= 0) & (gy <= h - 1)
        out = np.zeros(len(gx), np.float32)
        gx, gy = gx[inside], gy[inside]
        x0 = np.minimum(gx.astype(np.int32), max(w - 2, 0))
        y0 = np.minimum(gy.astype(np.int32), max(h - 2, 0))
        fx, fy = gx - x0, gy - y0
        k = self.keep.reshape(-1)                        # flat indices: faster gathers
        i = (y0 * w + x0).astype(np.int64)
        dx = np.minimum(x0 + 1, w - 1) - x0              # 1 (0 on a one-pixel grid)
        dy = (np.minimum(y0 + 1, h - 1) - y0) * w
        top = k[i] + fx * (k[i + dx] - k[i])
        bottom = k[i + dy] + fx * (k[i + dy + dx] - k[i + dy])
        out[inside] = top + fy * (bottom - top)
        return out

    def keep_image(self):
        """(H,W) uint8: the keep map at every photo pixel, bilinearly as ``keep_at`` (one
        axis, then the other), times 255 and rounded; 0 outside the crop."""
        H, W = self.photo_shape
        h, w = self.keep.shape
        out = np.zeros((H, W), np.uint8)

        def axis(origin, photo, grid):
            # The photo pixels whose grid coordinate lies in [0, grid - 1], their lower grid
            # sample and the fraction beyond it.
            lo = max(int(np.ceil(origin)), 0)
            hi = min(int(np.floor(origin + (grid - 1) / self.scale)), photo - 1)
            g = (np.arange(lo, hi + 1, dtype=np.float32) - np.float32(origin)) \
                * np.float32(self.scale)
            keep = (g >= 0) & (g <= grid - 1)
            g = np.clip(g, 0, grid - 1)
            g0 = np.minimum(g.astype(np.int64), max(grid - 2, 0))
            return lo, keep, g0, np.minimum(g0 + 1, grid - 1), (g - g0).astype(np.float32)
        xa, xin, x0, x1, fx = axis(self.origin[0], W, w)
        ya, yin, y0, y1, fy = axis(self.origin[1], H, h)
        if not len(fx) or not len(fy):
            return out
        k = self.keep
        rows = k[:, x0] + fx * (k[:, x1] - k[:, x0])                   # (h, nx)
        a = rows[y0]
        a += fy[:, None] * (rows[y1] - a)                              # (ny, nx)
        a *= np.float32(255)
        a *= yin[:, None] & xin[None, :]
        out[ya:ya + len(fy), xa:xa + len(fx)] = np.rint(a)
        return out

    def labels_at(self, x, y):
        """(n,) uint8: the label of the working pixel nearest each photo pixel x, y (n,);
        background outside the crop."""
        gx, gy = self._grid(x, y)
        h, w = self.labels.shape
        ix, iy = np.round(gx).astype(np.int64), np.round(gy).astype(np.int64)
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        out = np.full(len(ix), BACKGROUND, np.uint8)
        out[inside] = self.labels[iy[inside], ix[inside]]
        return out

    def full_labels(self):
        """(H,W) uint8: the labels at the photo's resolution (nearest working pixel), with the
        person's edge where the bilinearly upscaled person mask crosses one half."""
        H, W = self.photo_shape
        ys, xs = np.mgrid[0:H, 0:W]
        x, y = xs.ravel().astype(np.float32), ys.ravel().astype(np.float32)
        labels = self.labels_at(x, y)
        person = np.isin(self.labels, (SKIN, HAIR, OCCLUDER)).astype(np.float32)
        soft = Segmentation(self.labels, person, self.origin, self.scale, self.photo_shape,
                            self.method, self.skin).keep_at(x, y) >= 0.5
        was = np.isin(labels, (SKIN, HAIR, OCCLUDER))
        # Where the smooth edge adds a pixel to the person, it takes the person class of its
        # nearest working pixel inside (approximated by skin); where it removes one, the
        # class of the surroundings (background).
        labels[soft & ~was] = SKIN
        labels[~soft & was] = BACKGROUND
        return labels.reshape(H, W)

    def picture(self, image=None, alpha=0.6):
        """(H,W,3) uint8: the labels in ``CLASS_COLOURS``, over ``image`` (H,W,3) uint8 at
        ``alpha`` when given."""
        colours = CLASS_COLOURS[self.full_labels()].astype(np.float32)
        if image is not None:
            colours = alpha * colours + (1 - alpha) * np.asarray(image, np.float32)
        return np.clip(colours + 0.5, 0, 255).astype(np.uint8)


def segment_photo(image, head, face, config=SegmentationConfig(), up=(0.0, -1.0), eyes=None):
    """The ``Segmentation`` of a photo around its fitted head.

    image (H,W,3) uint8 RGB; head (h,w) bool: the pixels the fitted head covers, at the
    photo's resolution or a uniform fraction z of it (shape (ceil(H z), ceil(W z))); face
    (k,2) float px, k >= 3: the face's inner points (brows, eyes, nose, mouth), whose
    convex hull is certainly face; up (2,): the image direction of the head's up (y down:
    (0, -1) for an upright head); eyes (22,2) float px: the brows' and the eyes' points,
    iBUG 17-26 then 36-47 (None: no glasses frames are sought).  Raises InvalidInput when the
    shapes break these rules, when the head covers nothing, and ``BlankPhoto`` (an
    InvalidInput) when the photo around the head is blank (its colours spread less than
    ``config.min_contrast`` levels: nothing tells the person from the background).
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InvalidInput(f"segment_photo needs an (H,W,3) uint8 RGB photo; got "
                           f"{image.dtype} {image.shape}.")
    head = np.asarray(head, bool)
    face = np.asarray(face, np.float64)
    if head.ndim != 2 or not head.any():
        raise InvalidInput("segment_photo needs the head's silhouette as an (h,w) bool mask "
                           "covering at least one pixel.")
    if face.ndim != 2 or face.shape[1] != 2 or len(face) < 3 or not np.isfinite(face).all():
        raise InvalidInput(f"segment_photo needs at least three face points (k,2) px; got "
                           f"shape {face.shape}.")
    if eyes is not None:
        eyes = np.asarray(eyes, np.float64)
        if eyes.shape != (22, 2) or not np.isfinite(eyes).all():
            raise InvalidInput(f"segment_photo's eyes are the 22 brow and eye points (22,2) "
                               f"px, iBUG 17-26 then 36-47; got shape {eyes.shape}.")
    up = np.asarray(up, np.float64)
    up = up / max(np.linalg.norm(up), 1e-12)
    H, W = image.shape[:2]
    zoom = head.shape[1] / W

    # The crop: the head's box grown by ``context`` head sizes, then the working scale.
    ys, xs = np.nonzero(head)
    size = np.sqrt(head.sum()) / zoom
    lo = np.array([xs.min(), ys.min()]) / zoom - config.context * size
    hi = np.array([xs.max() + 1, ys.max() + 1]) / zoom + config.context * size
    x0, y0 = (int(max(np.floor(v), 0)) for v in lo)
    x1, y1 = int(min(np.ceil(hi[0]), W)), int(min(np.ceil(hi[1]), H))
    scale = min(1.0, np.sqrt(config.megapixels * 1e6 / max((x1 - x0) * (y1 - y0), 1)))
    w, h = max(int(round((x1 - x0) * scale)), 8), max(int(round((y1 - y0) * scale)), 8)
    sx, sy = w / (x1 - x0), h / (y1 - y0)
    scale = float(np.sqrt(sx * sy))
    small = _resized(image[y0:y1, x0:x1], w, h)
    if small.reshape(-1, 3).astype(np.float32).std(axis=0).max() < config.min_contrast:
        raise BlankPhoto("The photo is one flat colour around the head: nothing tells the "
                           "person from the background (segmentation refused).")

    # Seeds on the working grid.
    gy, gx = np.mgrid[0:h, 0:w]
    px, py = gx / sx + x0, gy / sy + y0                      # each working pixel in the photo
    hx = np.clip(np.round((px + 0.5) * zoom - 0.5).astype(np.int64), 0, head.shape[1] - 1)
    hy = np.clip(np.round((py + 0.5) * zoom - 0.5).astype(np.int64), 0, head.shape[0] - 1)
    silhouette = head[hy, hx]
    polygon = _inside_polygon(_convex_hull((face - [x0, y0]) * [sx, sy]), gx, gy)
    ring = _dilate(silhouette, max(int(round(config.margin * size * scale)), 1))
    seeds = np.where(ring, 2, 0).astype(np.uint8)               # cv2.GC_PR_BGD / GC_BGD
    seeds[silhouette] = 3                                       # cv2.GC_PR_FGD
    seeds[polygon] = 1                                          # cv2.GC_FGD
    # Above the brows, inside the fitted skull (less an inset for the fit's error), is the
    # person's hair or scalp, whatever its colour: dark hair on a black backdrop is as
    # like the backdrop as the backdrop itself.
    height = face @ up                                           # higher is larger
    along = px * up[0] + py * up[1]                              # the same, per pixel
    inset = max(int(round(config.inset * size * scale)), 1)
    skull = (_box(silhouette.astype(np.float32), inset) > 1 - 1e-6) & (along > height.max())
    seeds[skull] = 1

    method = config.method
    if method == "auto":
        method = "grabcut" if have_opencv() else "numpy"
    if method == "grabcut":
        person = _grabcut(small, seeds, config)
    else:
        person = _histogram_cut(small, seeds, size * scale)
    person |= polygon | skull

    # Skin, hair, clothing, background.
    pixels = small.reshape(-1, 3).astype(np.float64)
    mean, inverse, skin = _skin_model(pixels[polygon.ravel()])
    distance = _distance(pixels, mean, inverse).reshape(h, w)
    labels = np.full((h, w), BACKGROUND, np.uint8)
    labels[person] = HAIR
    labels[person & ((distance <= config.skin_distance) | polygon)] = SKIN
    above = along > height.max()                                   # above the brows
    labels[person & above & ~silhouette] = HAIR
    # The hair colour from the hair away from the person's edge (where the background
    # mixes into its pixels).
    inside = _box(person.astype(np.float32), max(int(round(config.feather * size * scale)), 1))
    hair_here = (labels == HAIR) & above & (inside > 1 - 1e-6)
    enough = hair_here.sum() >= config.min_hair * polygon.sum()
    hair = np.median(pixels[hair_here.ravel()], axis=0) if enough else None
    # Below the chin, what is neither skin (by colour, or by hue: the neck in shadow or
    # light) nor the colour of the hair above the brows is clothing (a collar the graph
    # cut took for the person, a shirt beside the neck).
    across = px * -up[1] + py * up[0]
    face_height = max(height.max() - height.min(), 1.0)
    centre = np.median(face @ np.array([-up[1], up[0]]))
    below = ((along < height.min() - config.clothing_below * face_height)
             & (np.abs(across - centre) < size) & (labels != SKIN))
    below &= _cooler_than_skin(pixels, pixels[polygon.ravel()]).reshape(h, w) \
        > config.skin_distance
    if enough:
        hair_mean, hair_inverse, _ = _skin_model(pixels[hair_here.ravel()])
        like_hair = _distance(pixels, hair_mean, hair_inverse).reshape(h, w)
        below &= like_hair > config.skin_distance
    labels[below] = CLOTHING
    if config.clothing_reach:
        labels[_clothing_reach(pixels, person, polygon, distance, along, across,
                               height.min() - config.clothing_below * face_height,
                               height.min(), centre, np.ptp(face @ np.array([-up[1], up[0]])),
                               config)] = CLOTHING
    if eyes is not None and config.frames and have_opencv():
        labels[glasses_frames(small, (eyes - [x0, y0]) * [sx, sy], config) & person] = OCCLUDER
    keep = _feathered(np.isin(labels, (SKIN, HAIR)), max(config.feather * size * scale, 0.5))
    keep[labels == OCCLUDER] = 0.0                   # thinner than the feather: none at all
    return Segmentation(labels, keep, (float(x0), float(y0)), scale, (H, W), method, skin, hair)


def _clothing_reach(pixels, person, polygon, distance, along, across, chin, lowest, centre,
                    width, config):
    """(h,w) bool: the person's pixels below ``chin`` (``along``, the working pixels' height
    along the head's up, px, below it) that are like neither the face's skin (``distance``
    (h,w) from its colours above ``config.skin_distance``, outside the face ``polygon``) nor
    the throat's (``_skin_model`` of the person's pixels between ``chin`` and the ``lowest``
    seed point's height, within a quarter of the face's ``width`` of its ``centre`` across:
    the neck under the chin, in whatever light) nor, in a colour photo (the face's median
    log R/G above 0.05), skin's hue (``_cooler_than_skin``) at half the face's median luma
    or more, and that reach the grid's bottom edge through such pixels or the background
    (whatever its colour), whatever the person's label there: a collar, a shirt or a suit,
    dark, white or coloured, below a neck of skin (``_reached_from_bottom``).  pixels (h*w,3) float; person, polygon (h,w) bool;
    along, across (h,w) px; chin, lowest, centre, width px."""
    h, w = person.shape
    under = along < chin
    like_skin = (distance <= config.skin_distance) | polygon
    throat = (person & ~polygon & ~under & (along < lowest)
              & (np.abs(across - centre) < 0.25 * width))
    if throat.sum() >= MIN_SAMPLES:
        mean, inverse, _ = _skin_model(pixels[throat.ravel()])
        like_skin |= _distance(pixels, mean, inverse).reshape(h, w) <= config.skin_distance
    skin = pixels[polygon.ravel()]
    luma = pixels @ [0.2126, 0.7152, 0.0722]
    if np.median(np.log(np.maximum(skin[:, 0], 1) / np.maximum(skin[:, 1], 1))) > 0.05:
        # A photo in colour: skin's hue in shadow or light, not too dark to have a hue.
        hue = ((_cooler_than_skin(pixels, skin) <= config.skin_distance)
               & (luma >= 0.5 * np.median(skin @ [0.2126, 0.7152, 0.0722])))
        like_skin |= hue.reshape(h, w)
    return _reached_from_bottom(under & ~(like_skin & person)) & person


def _resized(image, w, h):
    """(h,w,3) uint8: ``image`` resized by area averaging (OpenCV's when it imports)."""
    if image.shape[1] == w and image.shape[0] == h:
        return np.ascontiguousarray(image)
    if have_opencv():
        import cv2
        return cv2.resize(np.ascontiguousarray(image), (w, h), interpolation=cv2.INTER_AREA)
    H, W = image.shape[:2]
    ys = np.minimum(((np.arange(h) + 0.5) * H / h).astype(np.int64), H - 1)
    xs = np.minimum(((np.arange(w) + 0.5) * W / w).astype(np.int64), W - 1)
    step = max(int(np.floor(min(H / h, W / w))), 1)
    if step == 1:
        return np.ascontiguousarray(image[ys][:, xs])
    # A box of step x step source pixels around each sample (summed area table).
    c = np.zeros((H + 1, W + 1, 3))
    c[1:, 1:] = np.asarray(image, np.float64).cumsum(0).cumsum(1)
    ya, yb = np.clip(ys - step // 2, 0, H), np.clip(ys - step // 2 + step, 0, H)
    xa, xb = np.clip(xs - step // 2, 0, W), np.clip(xs - step // 2 + step, 0, W)
    box = c[yb][:, xb] - c[ya][:, xb] - c[yb][:, xa] + c[ya][:, xa]
    area = ((yb - ya)[:, None] * (xb - xa)[None, :])[..., None]
    return np.clip(box / np.maximum(area, 1) + 0.5, 0, 255).astype(np.uint8)
