"""Numpy HOG proposals: histograms of oriented gradients over an image pyramid scored by a
few linear pose filters (after Dalal & Triggs 2005 and Felzenszwalb et al. 2010, the design
dlib's face detector ships), the OpenCV-free stage that proposes boxes for the SVM to score
(``DetectionConfig(proposals="hog")``; :meth:`core.detection.hog_proposals.HogScanner.hog_scored`).

Features of a level image (float32 grey, level px): central-difference gradients, their
magnitude binned by unsigned orientation into ``BINS`` bins of 180/BINS degrees (hard
binning; the gradient turned into the half plane y >= 0 has an angle t in [0, 180] degrees
from +x towards +y, y down; bin b holds t in [b, b + 1) * 180/BINS, t = 180 (a horizontal
gradient towards -x) the last bin, so that the mirror image's features are the mirrored
features, :func:`mirror_filter`), summed over cells of ``CELL`` x ``CELL`` px placed every ``STRIDE`` px (cell
(i, j) spans px [STRIDE i, STRIDE i + CELL) in y and x), each cell normalised by the four
blocks of 2x2 cells (neighbouring cells ``CELL`` px apart) it belongs to, clipped at
``CLIP`` and averaged over the four (:func:`hog_features`, (hc, wc, BINS) float32).

A pose filter is T x T cells CELL px apart: (T, T, BINS) weights and a bias (T =
``TEMPLATE`` for filters trained now; a weights file's filters carry their own T, read from
their shape).  Its response at anchor (i, j) is
sum_{a,b} F[i + a k, j + b k] . W[a, b] + bias with k = CELL / STRIDE (:func:`responses`);
the template then spans level px [STRIDE i, STRIDE i + T CELL).  A turned pose's
filter is also run mirrored (:func:`mirror_filter`).  The template's square is the
reported face box grown by ``CONTEXT`` about its centre (some of the head's outline).
"""

import numpy as np

__all__ = ["CELL", "STRIDE", "BINS", "TEMPLATE", "CONTEXT", "CLIP", "STEP", "hog_features",
           "responses", "mirror_filter", "template_side", "level_boxes"]

#: Cell side, level px.
CELL = 4
#: Distance between neighbouring cells' corners, level px (cells overlap by half).
STRIDE = 2
#: Unsigned orientation bins.
BINS = 9
#: Filter side of the filters trained now, cells (a weights file's filters may have another:
#: detector format 3 has 6, the first format 4 file 8).
TEMPLATE = 10
#: The filter's square is the reported face box grown by this factor about its centre.
CONTEXT = 1.2
#: Normalised cell values are clipped here (Dalal & Triggs' 0.2).
CLIP = 0.2
#: Ratio of neighbouring pyramid levels (original px per level px).
STEP = 2 ** 0.25
#: Block energy added before the normalisation (a block of gradient ~2 grey levels per px):
#: flat or noisy regions normalise to small values instead of amplified noise.
EPS = 4 * (CELL * CELL * 2.0) ** 2


#: cos of the bins' lower edges 1..BINS-1 (float32, as the cosines are compared).
_COS_EDGES = np.cos(np.arange(1, BINS) * np.pi / BINS).astype(np.float32)


def template_side(template=TEMPLATE):
    """The square of a filter of ``template`` cells, level px."""
    return template * CELL


def hog_features(level):
    """(hc, wc, BINS) float32 normalised cell histograms of a level image (h, w), see the
    module docstring; hc = (h // STRIDE) - 1 (likewise wc)."""
    L = np.asarray(level, np.float32)
    h, w = L.shape
    gx = np.zeros_like(L)
    gy = np.zeros_like(L)
    gx[:, 1:-1] = L[:, 2:] - L[:, :-2]
    gy[1:-1, :] = L[2:, :] - L[:-2, :]
    mag = np.sqrt(gx * gx + gy * gy)
    # The bin without arctan2 (the slowest step): the gradient turned into the half plane
    # y >= 0, its angle t from +x is at least bin k's lower edge where cos t <= cos(edge).
    c = np.where(gy < 0, -gx, gx) / np.maximum(mag, 1e-6)
    b = np.zeros(L.shape, np.int64)
    for edge in _COS_EDGES:
        b += c <= edge
    # Half cells: STRIDE x STRIDE px sums per bin, by one bincount.
    h2, w2 = h // STRIDE, w // STRIDE
    rows = np.arange(h2 * STRIDE) // STRIDE
    cols = np.arange(w2 * STRIDE) // STRIDE
    cell = (rows[:, None] * w2 + cols[None, :]) * BINS + b[:h2 * STRIDE, :w2 * STRIDE]
    half = np.bincount(cell.ravel(), mag[:h2 * STRIDE, :w2 * STRIDE].ravel(),
                       h2 * w2 * BINS).reshape(h2, w2, BINS).astype(np.float32)
    k = CELL // STRIDE
    hc, wc = h2 - k + 1, w2 - k + 1
    C = np.zeros((hc, wc, BINS), np.float32)
    for dy in range(k):
        for dx in range(k):
            C += half[dy:dy + hc, dx:dx + wc]
    # Block energy: block (i, j) = cells (i, j), (i, j + k), (i + k, j), (i + k, j + k).
    e = (C * C).sum(2)
    E = e[:-k, :-k] + e[:-k, k:] + e[k:, :-k] + e[k:, k:]           # (hc - k, wc - k)
    # Cell (i, j) lies in the blocks with top-left (i - k or i, j - k or j); at the border
    # the nearest block stands in for a missing one.
    Ep = E[np.clip(np.arange(-k, hc), 0, hc - k - 1)][:, np.clip(np.arange(-k, wc), 0, wc - k - 1)]
    F = np.zeros_like(C)
    for oy in (0, k):
        for ox in (0, k):
            n = 1.0 / np.sqrt(Ep[oy:oy + hc, ox:ox + wc] + EPS)
            F += np.minimum(C * n[:, :, None], CLIP)
    return F * 0.25


def responses(features, filters, biases):
    """Responses of P filters (P, T, T, BINS) with biases (P,) at every anchor of features
    (hc, wc, BINS): (P, hc - (T - 1) k, wc - (T - 1) k) float32, k = CELL / STRIDE (empty
    when the level is smaller than a template)."""
    k = CELL // STRIDE
    hc, wc, _ = features.shape
    P, T = len(filters), np.shape(filters)[1]
    span = (T - 1) * k
    nh, nw = hc - span, wc - span
    if nh <= 0 or nw <= 0:
        return np.zeros((P, max(nh, 0), max(nw, 0)), np.float32)
    Wf = np.asarray(filters, np.float32).reshape(P, T * T, BINS)
    # One product per filter tap, each a contiguous (hc, wc) map, then the shifted sums.
    G = (Wf.reshape(-1, BINS) @ features.reshape(-1, BINS).T).reshape(P, T, T, hc, wc)
    out = np.zeros((P, nh, nw), np.float32)
    for a in range(T):
        for b in range(T):
            out += G[:, a, b, a * k:a * k + nh, b * k:b * k + nw]
    return out + np.asarray(biases, np.float32)[:, None, None]


def mirror_filter(W):
    """The filter (T, T, BINS) for the mirror image: columns reversed and each
    orientation bin b swapped with BINS - 1 - b (an angle t becomes 180 - t)."""
    return np.asarray(W)[:, ::-1, ::-1]


def level_boxes(iy, ix, s, template=TEMPLATE):
    """Reported face boxes (n, 4) in original px of anchors (iy, ix) on a level of s
    original px per level px (the square of a filter of ``template`` cells shrunk by
    CONTEXT about its centre)."""
    side = template_side(template) * s
    box = side / CONTEXT
    x = (np.asarray(ix) * STRIDE) * s + (side - box) / 2
    y = (np.asarray(iy) * STRIDE) * s + (side - box) / 2
    return np.stack([x, y, np.full(len(x), box), np.full(len(x), box)], 1)
