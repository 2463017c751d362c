"""Candidate windows for the detector to score: Haar proposals or the numpy cascade (paper,
Section 2.1).

Two proposal stages (``DetectionConfig.proposals``):

- ``"haar"``: OpenCV's Haar cascade (Viola & Jones, the paper's reference [14],
  ``haarcascade_frontalface_alt2``) proposes boxes with a permissive neighbour count; each
  box is mapped to a scan window by a rule fitted in training and the SVM scores it over
  3x3 shifts and three scales (:meth:`Scanner.haar_candidates`).  Needs cv2 at run time.
- ``"cascade"``: pure numpy, after Romdhani et al. ([11]) and Kienzle et al. ([13]): every
  window of an image pyramid is scored by the linear SVMs at once (one FFT correlation per
  level, window sums from integral images) and 3x3 local maxima survive
  (:meth:`Scanner.candidates`); the RBF stages then score them and overlapping windows are
  merged (:func:`nms`).

- ``"hog"``: pure numpy: HOG pose filters over a pyramid (``core.detection.hog``) propose
  boxes, scored like Haar boxes over a wider neighbourhood, the best window then
  hill-climbed (``core.detection.hog_proposals.HogScanner``).

All sample windows from one :class:`Pyramid`.  Coordinates: original image pixels, x
right, y down, origin top-left, pixel centres at integer coordinates; a window or box
(x, y, w, h) spans [x, x + w) x [y, y + h).
"""

from functools import lru_cache

import numpy as np

from .scoring import WINDOW, REMAKE, Scorer, normalise_windows
from ..errors import InvalidInput
from ..io.imageops import bilinear_sample, block_reduce
from ..io.opencv import have_opencv

__all__ = ["Scanner", "Pyramid", "HAAR_NEIGHBOURS", "HAAR_MIN_SIZE", "haar_cascade",
           "sample_windows", "window_stats", "box_overlap", "best_windows", "nms"]

#: Haar boxes need this many raw neighbours to be proposed (OpenCV's minNeighbors).
HAAR_NEIGHBOURS = 1
#: The Haar cascade runs on a copy of the image in which the smallest face is this many px.
HAAR_MIN_SIZE = 24


def base_factor(S):
    """The largest power of two m <= S (1 for S < 2): the block reduction :class:`Pyramid`
    samples S original px per sample from."""
    m = 1
    while m * 2 <= S:
        m *= 2
    return m


class Pyramid:
    """A grey image and its block-reduced copies (factors 1, 2, 4, ...), made as needed.

    A window of S original px per window px is sampled from the copy reduced by the
    largest power of two m <= S (:meth:`base`), so that bilinear sampling never skips
    pixels: the numpy cascade's levels, the windows around Haar boxes and the training
    windows all come from here."""

    def __init__(self, grey):
        self.bases = {1: np.asarray(grey, np.float32)}
        #: None, or a dict in which the HOG stage keeps its levels and their features for
        #: another search of the same image (``HogScanner.hog_levels`` and ``hog_maps``;
        #: ``Detector.detect`` sets one for its searches of the image as it is).
        self.hog_cache = None

    def base(self, S):
        """(m, the image block-reduced by m (float32)) for S original px per sample
        (m = :func:`base_factor` of S)."""
        m = base_factor(S)
        while m not in self.bases:
            q = max(b for b in self.bases if b < m)
            self.bases[q * 2] = block_reduce(self.bases[q], 2)
        return m, self.bases[m]

    def window(self, x0, y0, S, angle=0.0):
        """The (19,19) window with top-left corner (x0, y0) and S original px per window px
        (window pixel u has its centre at x0 + (u + 0.5) S - 0.5), optionally rotated by
        ``angle`` radians about its centre; sampled bilinearly from :meth:`base`."""
        m, base = self.base(S)
        u = (np.arange(WINDOW) + 0.5) * S
        X, Y = np.meshgrid(u, u)
        if angle:
            c = WINDOW * S / 2
            ca, sa = np.cos(angle), np.sin(angle)
            X, Y = c + ca * (X - c) - sa * (Y - c), c + sa * (X - c) + ca * (Y - c)
        X = (x0 + X - 0.5 - (m - 1) / 2) / m
        Y = (y0 + Y - 0.5 - (m - 1) / 2) / m
        return bilinear_sample(base, X, Y)


    def windows(self, wins):
        """(n,19,19) float32 windows (x0, y0, S) rows of wins (n, 3), as :meth:`window`
        samples them (no rotation), all of one base in one bilinear_sample call."""
        wins = np.asarray(wins, np.float64).reshape(-1, 3)
        out = np.zeros((len(wins), WINDOW, WINDOW), np.float32)
        u = np.arange(WINDOW) + 0.5
        ms = np.array([self.base(S)[0] for S in wins[:, 2]])
        for m in np.unique(ms):
            k = np.nonzero(ms == m)[0]
            _, base = self.base(m)
            x0, y0, S = wins[k, 0, None], wins[k, 1, None], wins[k, 2, None]
            X = (x0 + u[None] * S - 0.5 - (m - 1) / 2) / m          # (n, 19)
            Y = (y0 + u[None] * S - 0.5 - (m - 1) / 2) / m
            out[k] = bilinear_sample(base, np.broadcast_to(X[:, None, :], (len(k), WINDOW, WINDOW)),
                                     np.broadcast_to(Y[:, :, None], (len(k), WINDOW, WINDOW)))
        return out


def sample_windows(grey, wins):
    """(n,19,19) float32 windows of a grey image; wins (n,3) = (x0, y0, S), see
    :meth:`Pyramid.window`."""
    pyramid = Pyramid(grey)
    out = np.zeros((len(wins), WINDOW, WINDOW), np.float32)
    for k, (x0, y0, S) in enumerate(wins):
        out[k] = pyramid.window(x0, y0, S)
    return out


def _resample(base, f, w2, h2, m):
    """Bilinear, separable: level pixel (u, v) samples the original pixel whose centre is at
    ((u + 0.5) s - 0.5) with s = f * m; ``base`` is the original block-reduced by m."""
    hb, wb = base.shape
    # original coordinate -> base coordinate: (X - (m - 1) / 2) / m
    ys = np.clip(((np.arange(h2) + 0.5) * f * m - 0.5 - (m - 1) / 2) / m, 0, hb - 1)
    xs = np.clip(((np.arange(w2) + 0.5) * f * m - 0.5 - (m - 1) / 2) / m, 0, wb - 1)
    y0 = np.minimum(ys.astype(np.int64), hb - 2)
    x0 = np.minimum(xs.astype(np.int64), wb - 2)
    fy = (ys - y0).astype(np.float32)[:, None]
    fx = (xs - x0).astype(np.float32)[None, :]
    rows = base[y0] * (1 - fy) + base[y0 + 1] * fy
    return rows[:, x0] * (1 - fx) + rows[:, x0 + 1] * fx


def window_stats(level, min_std=2.0):
    """Mean and std of every WINDOW x WINDOW window (top-left indexed), via integral images;
    std is floored at min_std grey levels so that flat windows normalise to ~0."""
    lv = level.astype(np.float64)
    lv = lv - lv.mean()          # smaller sums: less cancellation in the variance
    n = WINDOW * WINDOW

    def box_sum(a):
        ii = np.zeros((a.shape[0] + 1, a.shape[1] + 1))
        ii[1:, 1:] = a.cumsum(0).cumsum(1)
        return ii[WINDOW:, WINDOW:] - ii[:-WINDOW, WINDOW:] - ii[WINDOW:, :-WINDOW] + \
            ii[:-WINDOW, :-WINDOW]

    s1, s2 = box_sum(lv), box_sum(lv * lv)
    mean = s1 / n
    var = np.maximum(s2 / n - mean * mean, 0)
    return mean + level.mean(dtype=np.float64), np.maximum(np.sqrt(var), min_std)


@lru_cache(maxsize=512)
def _fast_len(n):
    """Smallest m >= n whose prime factors are 2, 3 and 5 (fast FFT sizes)."""
    m = n
    while True:
        k = m
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


def box_overlap(box, boxes):
    """Intersection-over-union (n,) and intersection area (n,) of one box (x, y, w, h)
    with boxes (n, 4), original px."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    iw = np.clip(np.minimum(box[0] + box[2], boxes[:, 0] + boxes[:, 2]) -
                 np.maximum(box[0], boxes[:, 0]), 0, None)
    ih = np.clip(np.minimum(box[1] + box[3], boxes[:, 1] + boxes[:, 3]) -
                 np.maximum(box[1], boxes[:, 1]), 0, None)
    inter = iw * ih
    return inter / (box[2] * box[3] + boxes[:, 2] * boxes[:, 3] - inter), inter


def outside_better(scored, inside):
    """Scored boxes [(box (x, y, w, h), ..., probability)] less those whose box has at least
    ``inside`` of its area inside the box of a more probable one kept (the more probable
    first; ties by order); kept in their order."""
    order = sorted(range(len(scored)), key=lambda i: -scored[i][-1])
    kept = []
    for i in order:
        box = scored[i][0]
        within = box_overlap(box, [scored[j][0] for j in kept])[1]
        if not len(within) or within.max() < inside * box[2] * box[3]:
            kept.append(i)
    return [scored[i] for i in sorted(kept)]


def best_windows(decisions, group, n):
    """Each proposal's best-scoring window: [(k, i)] for proposals k < n in order, i the
    index into ``decisions`` (windows, ``group`` naming each one's proposal) of proposal k's
    highest decision; proposals whose windows were all rejected (-inf) are left out."""
    out = []
    for k in range(n):
        idx = np.nonzero(group == k)[0]
        i = idx[np.argmax(decisions[idx])]
        if np.isfinite(decisions[i]):
            out.append((k, i))
    return out


def nms(boxes, scores, overlap, contain=0.7):
    """Greedy non-maximum suppression, best first: [(kept index, indices averaged into its
    box, indices suppressed by it (itself included)), ...].
    A window joins a kept one when their IoU exceeds ``overlap`` or one mostly contains the
    other (intersection > ``contain`` of the smaller; None: by the IoU alone)."""
    order = np.argsort(-scores, kind="stable")
    area = boxes[:, 2] * boxes[:, 3]
    alive = np.ones(len(boxes), bool)
    out = []
    for i in order:
        if not alive[i]:
            continue
        iou, inter = box_overlap(boxes[i], boxes)
        near = alive & (iou > overlap)
        if contain is not None:
            near |= alive & (inter > contain * np.minimum(area[i], area))
        # Only windows of similar placement refine the box; all near ones are suppressed.
        members = np.nonzero(alive & (iou > 0.5))[0]
        near_idx = np.nonzero(near)[0]
        alive[near] = False
        out.append((i, members if len(members) else np.array([i]), near_idx))
    return out


@lru_cache(maxsize=1)
def haar_cascade():
    """OpenCV's ``haarcascade_frontalface_alt2`` classifier (loaded once)."""
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise InvalidInput('Haar proposals need OpenCV (opencv-python-headless); install it '
                           f'or use DetectionConfig(proposals="cascade") ({exc}).')
    cc = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_alt2.xml")
    if cc.empty():  # pragma: no cover
        raise InvalidInput("OpenCV's haarcascade_frontalface_alt2.xml is missing; use "
                           'DetectionConfig(proposals="cascade").')
    return cc


class Scanner(Scorer):
    """The detector's arrays and decisions (:class:`core.detection.scoring.Scorer`) and the
    scan of an image for candidate windows, both proposal stages."""

    def proposals(self, config):
        """The proposal stage ``config`` asks for, with "auto" resolved: "haar" where the
        weights have it and OpenCV imports, else "hog" where the weights have the HOG
        stage (more accurate than the cascade, docs/detection.md), else "cascade"."""
        if config.proposals != "auto":
            return config.proposals
        if self.haar_rule_ is not None and have_opencv():
            return "haar"
        return "hog" if self.hog_rule_ is not None else "cascade"

    # -- the numpy cascade -------------------------------------------------------------

    def scales(self, shape, config):
        """Pyramid scales (original px per level px), smallest first."""
        h, w = shape
        box_scale = self.box_rule_[2]
        # A window of side WINDOW at scale s reports a box of side WINDOW * s * box_scale.
        s_min = max(config.min_face, config.min_face_fraction * min(h, w)) / (WINDOW * box_scale)
        largest = min(h, w) if config.max_face == 0 else config.max_face
        s_max = min(largest / (WINDOW * box_scale), min(h, w) / WINDOW)
        out = []
        s = s_min
        while s <= s_max + 1e-9:
            out.append(s)
            s *= config.scale_step
        return out

    def candidates(self, grey, config):
        """Windows of every level passing the linear stage.

        Returns (windows (n,361) float32 normalised, boxes (n,4) float64 scan windows in
        original px)."""
        h, w = grey.shape
        pyramid = Pyramid(grey)
        all_x, all_boxes = [], []
        for s in self.scales((h, w), config):
            m, base = pyramid.base(s)
            level = _resample(base, s / m, int(w / s), int(h / s), m)
            if level.shape[0] < WINDOW or level.shape[1] < WINDOW:
                continue
            x, boxes = self._level_candidates(level, s)
            if len(x):
                all_x.append(x)
                all_boxes.append(boxes)
        if not all_x:
            return np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4))
        return np.concatenate(all_x), np.concatenate(all_boxes)

    def linear_maps(self, level):
        """Window mean, std (floored) and the L linear decisions of every window of a level,
        each (h - 18, w - 18), top-left indexed: w_l . (x - mean) / std + b_l."""
        mean, std = window_stats(level)
        h, w = level.shape
        fh, fw = _fast_len(h), _fast_len(w)
        spec = np.fft.rfft2(level - level.mean(), (fh, fw))
        out = []
        for l in range(len(self.linear_w_)):
            key = (l, fh, fw)
            if key not in self._spectra:
                self._spectra[key] = np.fft.rfft2(self.linear_w_[l, ::-1, ::-1], (fh, fw))
            corr = np.fft.irfft2(spec * self._spectra[key], (fh, fw))[WINDOW - 1:h, WINDOW - 1:w]
            # corr was taken on (level - its mean): add that mean back through the filter sum.
            wsum = self.linear_w_[l].sum()
            out.append((corr + (level.mean() - mean) * wsum) / std + self.linear_b_[l])
        return mean, std, out

    def _level_candidates(self, level, s):
        mean, std, lin = self.linear_maps(level)
        ok = np.ones(mean.shape, bool)
        for l, t in enumerate(self.linear_t_):
            ok &= lin[l] >= t
        # Keep only 3x3 local maxima of the last linear decision: neighbouring windows of one
        # face are near-duplicates, the RBF stages see the best-aligned one.  Ties go to the
        # first window in raster order.
        iy, ix = np.nonzero(ok)
        if len(iy):
            last = np.pad(np.where(ok, lin[-1], -np.inf), 1, constant_values=-np.inf)
            v = last[iy + 1, ix + 1]
            keep = np.ones(len(iy), bool)
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dy == 0 and dx == 0:
                        continue
                    nb = last[iy + 1 + dy, ix + 1 + dx]
                    keep &= (v > nb) if (dy, dx) < (0, 0) else (v >= nb)
            iy, ix = iy[keep], ix[keep]
        if not len(iy):
            return np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4))
        views = np.lib.stride_tricks.sliding_window_view(level, (WINDOW, WINDOW))
        x = views[iy, ix].reshape(len(iy), -1)
        x = (x - mean[iy, ix, None]) / std[iy, ix, None]
        side = WINDOW * s
        boxes = np.stack([ix * s, iy * s, np.full(len(iy), side), np.full(len(iy), side)], 1)
        return x.astype(np.float32), boxes

    # -- Haar proposals ----------------------------------------------------------------

    def haar_candidates(self, grey, config):
        """Windows around OpenCV Haar cascade boxes.  Each grouped Haar box (with its count
        of raw neighbours) is mapped to a scan window by haar_rule (fitted in training) and
        the SVM scores that window shifted by -1, 0, 1 window px and scaled by 1/1.1, 1, 1.1.
        Returns (windows (n,361) normalised, boxes (n,4) scan windows, group (n,) Haar box
        index, counts (m,) raw neighbours per Haar box)."""
        if self.haar_rule_ is None:
            raise InvalidInput("These detector weights have no Haar proposal stage; use "
                               f'DetectionConfig(proposals="cascade") or `{REMAKE}`.')
        rects, counts = self._haar_boxes(grey, config)
        return self._rule_windows(grey, rects, counts, self.haar_rule_)

    def _rule_windows(self, grey, rects, counts, rule, reach=1, pyramid=None):
        """The windows the SVM scores around proposed boxes (m, 4) with raw counts (m,):
        see :meth:`haar_candidates`; ``rule`` = (r, ox, oy) maps a box to a scan window,
        shifted by -reach..reach window px at scale 1; sampled from ``pyramid`` in one
        batch where given (else window by window, as the Haar path always has)."""
        if len(rects) == 0:
            return (np.zeros((0, WINDOW * WINDOW), np.float32), np.zeros((0, 4)),
                    np.zeros(0, int), np.zeros(0))
        r, ox, oy = rule
        wins = []
        steps = range(-reach, reach + 1)
        for k, (x, y, hw, _) in enumerate(rects):
            ws = r * hw
            cx, cy = x + hw * (0.5 + ox), y + hw * (0.5 + oy)
            for f in (1 / 1.1, 1.0, 1.1):
                shifts = [(0, 0)] if f != 1.0 else [(i, j) for i in steps for j in steps]
                S = ws * f / WINDOW
                for i, j in shifts:
                    wins.append((cx + i * S - ws * f / 2, cy + j * S - ws * f / 2, S, k))
        wins = np.array(wins)
        x = sample_windows(grey, wins[:, :3]) if pyramid is None else pyramid.windows(wins[:, :3])
        boxes = np.stack([wins[:, 0], wins[:, 1], wins[:, 2] * WINDOW, wins[:, 2] * WINDOW], 1)
        return normalise_windows(x), boxes, wins[:, 3].astype(int), np.asarray(counts, np.float64)

    def _haar_boxes(self, grey, config):
        """OpenCV's grouped Haar boxes (m, 4) in original px and their raw neighbour counts
        (m,), for the faces ``config`` searches."""
        h, w = grey.shape
        side = max(config.min_face, config.min_face_fraction * min(h, w))
        # A Haar box of side hs reports a face box of about hs * r * box_scale.
        r = self.haar_rule_[0]
        min_size = int(max(20, side / (r * self.box_rule_[2])))
        big = min(h, w) if config.max_face == 0 else config.max_face / (r * self.box_rule_[2])
        img = np.clip(grey + 0.5, 0, 255).astype(np.uint8)
        # Large images: run the Haar cascade on a copy shrunk so that the smallest face is
        # HAAR_MIN_SIZE px there (its scan starts there anyway; this saves the per-scale
        # resizing of the full image); the SVM then scores full-resolution windows.
        f = max(1.0, min_size / HAAR_MIN_SIZE)
        if f > 1.0:
            import cv2
            img = cv2.resize(img, (max(1, int(w / f)), max(1, int(h / f))),
                             interpolation=cv2.INTER_AREA)
        ms = int(round(min_size / f))
        rects, counts = haar_cascade().detectMultiScale2(
            img, scaleFactor=1.1, minNeighbors=HAAR_NEIGHBOURS, minSize=(ms, ms),
            maxSize=(int(big / f), int(big / f)))
        return np.asarray(rects, np.float64).reshape(-1, 4) * f, counts
