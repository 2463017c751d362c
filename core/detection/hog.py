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

The responses are computed as a cascade (:func:`cascade_responses`): a first stage at every
k-th anchor each way (:func:`coarse_responses`, a quarter of the anchors), then the full
responses only around the anchors it passes (:func:`responses_at`); :func:`responses`
gives them at every anchor.
"""

import numpy as np

from ..io.imageops import bilinear_sample

__all__ = ["CELL", "STRIDE", "BINS", "TEMPLATE", "CONTEXT", "CLIP", "STEP", "hog_features",
           "responses", "coarse_responses", "responses_at", "cascade_responses",
           "mirror_filter", "template_side", "level_boxes", "square_features", "MARGIN",
           "local_maxima"]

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


#: Level px around a filter's square sampled with it by :func:`square_features` (its cells'
#: blocks lie inside).
MARGIN = 8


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
    b = np.zeros(L.shape, np.uint8)
    for edge in _COS_EDGES:
        b += c <= edge
    # Half cells: STRIDE x STRIDE px sums per bin, one scatter per px of a half cell (each
    # half cell once in a scatter).
    h2, w2 = h // STRIDE, w // STRIDE
    half = np.zeros((h2 * w2, BINS), np.float32)
    at = np.arange(h2 * w2) * BINS
    flat = half.reshape(-1)
    for dy in range(STRIDE):
        for dx in range(STRIDE):
            px = np.s_[dy:h2 * STRIDE:STRIDE, dx:w2 * STRIDE:STRIDE]
            flat[at + b[px].ravel()] += mag[px].ravel()
    half = half.reshape(h2, w2, BINS)
    k = CELL // STRIDE
    hc, wc = h2 - k + 1, w2 - k + 1
    # the k x k half cells added in raster order (the first taken as it is: 0 + x = x, the
    # sums being >= 0)
    C = half[:hc, :wc].copy()
    for dy in range(k):
        for dx in range(k):
            if dy or dx:
                C += half[dy:dy + hc, dx:dx + wc]
    # Block energy: block (i, j) = cells (i, j), (i, j + k), (i + k, j), (i + k, j + k).
    e = np.einsum("ijk,ijk->ij", C, C)
    E = e[:-k, :-k] + e[:-k, k:] + e[k:, :-k] + e[k:, k:]           # (hc - k, wc - k)
    # Cell (i, j) lies in the blocks with top-left (i - k or i, j - k or j); at the border
    # the nearest block stands in for a missing one.
    Ep = E[np.clip(np.arange(-k, hc), 0, hc - k - 1)][:, np.clip(np.arange(-k, wc), 0, wc - k - 1)]
    # min(C n, CLIP) summed over the four blocks' n: C times their sum where no block clips
    # (C times the largest n stays within CLIP), the clipped sum elsewhere.
    ns = [1.0 / np.sqrt(Ep[oy:oy + hc, ox:ox + wc] + EPS) for oy in (0, k) for ox in (0, k)]
    F = C * (0.25 * (ns[0] + ns[1] + ns[2] + ns[3]))[:, :, None]
    top = np.maximum(np.maximum(ns[0], ns[1]), np.maximum(ns[2], ns[3]))
    clipped = np.flatnonzero(C * top[:, :, None] > CLIP)
    c, cell = C.reshape(-1)[clipped], clipped // BINS
    F.reshape(-1)[clipped] = 0.25 * sum(np.minimum(c * n.reshape(-1)[cell], CLIP) for n in ns)
    return F


def responses(features, filters, biases):
    """Responses of P filters (P, T, T, BINS) with biases (P,) at every anchor of features
    (hc, wc, BINS): (P, hc - (T - 1) k, wc - (T - 1) k) float32, k = CELL / STRIDE (empty
    when the level is smaller than a template).  The anchors fall into k x k classes by
    (i mod k, j mod k); on each class the filter is a dense correlation
    (:func:`coarse_responses` is the class (0, 0))."""
    k = CELL // STRIDE
    P, T = len(filters), np.shape(filters)[1]
    nh, nw = (n - (T - 1) * k for n in features.shape[:2])
    out = np.zeros((P, max(nh, 0), max(nw, 0)), np.float32)
    if nh <= 0 or nw <= 0:
        return out
    Wt, bias = _taps(filters, biases)
    for py in range(min(k, nh)):
        for px in range(min(k, nw)):
            out[:, py::k, px::k] = _dense(features[py::k, px::k], Wt, T, P) + bias
    return out


def coarse_responses(features, filters, biases):
    """The responses (P, ceil(nh / k), ceil(nw / k)) float32 at the anchors (k i, k j) only,
    every k-th anchor each way (nh, nw as :func:`responses`'; a quarter of its work): the
    first stage of :func:`cascade_responses`."""
    k = CELL // STRIDE
    P, T = len(filters), np.shape(filters)[1]
    nh, nw = (n - (T - 1) * k for n in features.shape[:2])
    if nh <= 0 or nw <= 0:
        return np.zeros((P, max(-(-nh // k), 0), max(-(-nw // k), 0)), np.float32)
    Wt, bias = _taps(filters, biases)
    return _dense(features[::k, ::k], Wt, T, P) + bias


def responses_at(features, filters, biases, iy, ix):
    """The responses (P, n) float32 at the anchors (iy, ix) (n,) only (as :func:`responses`
    gives them there).  A filter row's T taps read T BINS consecutive values of a copy of
    the features with their columns sorted by j mod k; each such run that some anchor
    needs is multiplied by all filter rows once (neighbouring anchors share most runs),
    and each anchor sums its T rows' products."""
    k = CELL // STRIDE
    P, T = len(filters), np.shape(filters)[1]
    hc, wc, bins = features.shape
    iy, ix = np.asarray(iy), np.asarray(ix)
    wq = -(-wc // k)
    Fq = np.zeros((hc, k, wq, bins), np.float32)          # (y, x mod k, x // k, bin)
    for p in range(k):
        Fq[:, p, :len(range(p, wc, k))] = features[:, p::k]
    flat = Fq.reshape(-1)
    runs = np.lib.stride_tricks.as_strided(flat, (flat.size // bins - T + 1, T * bins),
                                           (bins * flat.itemsize, flat.itemsize))
    # run of anchor n's filter row a: features row iy + k a, columns ix + k b (b < T)
    rows = ((iy[:, None] + k * np.arange(T)) * k + (ix % k)[:, None]) * wq + (ix // k)[:, None]
    used = np.zeros(len(runs), bool)
    used[rows] = True
    needed = np.nonzero(used)[0]
    at = np.zeros(len(runs), np.int64)
    at[needed] = np.arange(len(needed))
    W = np.asarray(filters, np.float32)                   # (p, a, b, c) -> ((b, c), (a, p))
    D = (runs[needed] @ W.transpose(2, 3, 1, 0).reshape(T * bins, T * P)).reshape(-1, T, P)
    out = D[at[rows], np.arange(T)].sum(1)                # (n, P)
    return out.T + np.asarray(biases, np.float32)[:, None]


def cascade_responses(features, filters, biases, first, coarse=None):
    """The best filter's response (nh, nw) float32 (-inf where not evaluated) and the
    anchors (nh, nw) bool whose 3x3 neighbourhood it holds in full.  The first stage
    (:func:`coarse_responses`, every k-th anchor each way) passes the anchors whose best
    response is at least ``first``; the responses are then evaluated at every anchor within
    two anchors of a passed one (:func:`responses_at`), and the anchors within one of a
    passed one are returned as complete: every anchor lies within one of some first-stage
    anchor, so an anchor is left out only when all its first-stage neighbours are below
    ``first``.  ``coarse``: the first stage's best responses (``coarse_responses(...).max(0)``)
    when already computed (a search of the same features at another ``first``)."""
    k = CELL // STRIDE
    T = np.shape(filters)[1]
    nh, nw = (n - (T - 1) * k for n in features.shape[:2])
    R = np.full((max(nh, 0), max(nw, 0)), -np.inf, np.float32)
    if nh <= 0 or nw <= 0:
        return R, np.zeros(R.shape, bool)
    passed = np.zeros(R.shape, bool)
    if coarse is None:
        coarse = coarse_responses(features, filters, biases).max(0)
    passed[::k, ::k] = coarse >= first
    complete = _grown(passed)
    iy, ix = np.nonzero(_grown(complete))
    if len(iy):
        R[iy, ix] = responses_at(features, filters, biases, iy, ix).max(0)
    return R, complete


def _grown(mask):
    """mask (h, w) bool grown by one entry each way (3x3): along the rows, then the columns."""
    rows = mask.copy()
    rows[1:] |= mask[:-1]
    rows[:-1] |= mask[1:]
    out = rows.copy()
    out[:, 1:] |= rows[:, :-1]
    out[:, :-1] |= rows[:, 1:]
    return out


def _taps(filters, biases):
    """The filters as one matrix (BINS T, T P), rows (bin, column b), columns (row a,
    filter p), and the biases (P, 1, 1) float32."""
    W = np.asarray(filters, np.float32)
    P, T, _, bins = W.shape
    Wt = np.ascontiguousarray(W.transpose(1, 0, 3, 2).reshape(T * P, bins * T))   # (a p, c b)
    return Wt, np.asarray(biases, np.float32)[:, None, None]


def _dense(F, Wt, T, P):
    """The dense correlation of features F (h, w, BINS) with the filters (:func:`_taps`,
    transposed: (T P, BINS T)): (P, h - T + 1, w - T + 1).  One matrix product for the
    filters' rows (each row's T taps in a window of T columns), then T shifted sums."""
    h, w, bins = F.shape
    n, m = h - T + 1, w - T + 1
    X = np.lib.stride_tricks.sliding_window_view(F, T, axis=1)           # (h, m, bins, T)
    X = np.ascontiguousarray(X).reshape(h * m, bins * T)
    Z = (Wt @ X.T).reshape(T, P, h, m)                                   # (a, p, y, x)
    out = Z[0, :, :n].copy()
    for a in range(1, T):
        out += Z[a, :, a:a + n]
    return out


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


def square_features(pyramid, cx, cy, box, template=TEMPLATE, mirror=False, angle=0.0):
    """The (template, template, BINS) float32 features of the filter square of a face box of
    side ``box`` centred at (cx, cy), original px, as a filter at an anchor of a level sees
    them: the square (the box grown by CONTEXT) and MARGIN level px around it resampled as
    the pyramid levels are (level px u at original x0 + (u + 0.5) s - 0.5, from the base of
    ``pyramid`` (``core.detection.proposals.Pyramid``) block-reduced by the largest power of
    two <= s), optionally mirrored.  ``angle``: degrees the face box is rolled about its
    centre (a Detection's ``angle``, ``core.detection.crop``'s convention: the square's
    offset o from the centre lies at centre + rotation(angle) o in the image); the square is
    then sampled upright in the face's frame (0: the upright grid above, exactly).  The HOG
    training's patches, the re-scorer's (``core.detection.hog_proposals``) and the context
    stage's (``core.detection.hog_context``) features."""
    s = box * CONTEXT / template_side(template)
    n = template_side(template) + 2 * MARGIN
    m, base = pyramid.base(s)
    half = template_side(template) / 2 + MARGIN
    if not angle:
        u = (np.arange(n) + 0.5) * s - 0.5
        X, Y = np.meshgrid(cx - half * s + u, cy - half * s + u)
    else:
        U, V = np.meshgrid((np.arange(n) + 0.5) * s - half * s,
                           (np.arange(n) + 0.5) * s - half * s)
        a = np.radians(float(angle))
        X = cx - 0.5 + np.cos(a) * U - np.sin(a) * V
        Y = cy - 0.5 + np.sin(a) * U + np.cos(a) * V
    patch = bilinear_sample(base, (X - (m - 1) / 2) / m, (Y - (m - 1) / 2) / m)
    F = hog_features(patch[:, ::-1] if mirror else patch)
    k, i = CELL // STRIDE, MARGIN // STRIDE
    return F[i:i + template * k:k, i:i + template * k:k]


def local_maxima(R, threshold, complete=None):
    """(iy, ix) of the entries of R (h, w) at or above threshold that are 3x3 local maxima
    (ties go to the first in raster order), among the ``complete`` ones (h, w) bool if
    given."""
    ok = R >= threshold
    iy, ix = np.nonzero(ok if complete is None else ok & complete)
    if not len(iy):
        return iy, ix
    P = np.pad(np.where(ok, R, -np.inf), 1, constant_values=-np.inf)
    v = P[iy + 1, ix + 1]
    keep = np.ones(len(iy), bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                nb = P[iy + 1 + dy, ix + 1 + dx]
                keep &= (v > nb) if (dy, dx) < (0, 0) else (v >= nb)
    return iy[keep], ix[keep]
