"""The numpy HOG proposal stage (``DetectionConfig(proposals="hog")``): the HOG pose filters
(``core.detection.hog``, as a cascade: ``hog.cascade_responses``) over an image pyramid
propose face boxes (:meth:`HogScanner.hog_boxes`), each mapped to a scan window by the
trained hog_rule and scored by the SVM over a neighbourhood of shifts and scales as Haar
boxes are (the full SVM only on each box's best windows by the small one,
:meth:`HogScanner.hog_decisions`), its best window then hill-climbed
(:meth:`HogScanner.climb`), and its probability taken from the SVM decision, the count of
merged filter maxima, the box's filter response and, in files that have it (format 5), a
re-scorer's score of the box (:meth:`HogScanner.hog_rescores`: a linear model on the HOG
features of the box's filter square and of the square RESCORE_CONTEXT times as large, or the
file's ``hog_rescore_sides``) (:meth:`HogScanner.hog_probability`; 0 below the file's floor
``hog_floor``; in format 6 files with ``hog_platt_split``, the four-input sigmoid
``platt_hog_high`` at and above that decision).  The convolutional verifier (``HOG_CNN``, on
by default since session 21: ``core.detection.face_cnn``) leaves out proposals it rejects
(the filter threshold lowered by CNN_BELOW, 0; for one search by ``DetectionConfig.hog_below``
too, which the HOG path's second look "hog_below" sets to SECOND_BELOW); the inner search (``HOG_INNER``:
:meth:`HogScanner.inner_search`) is off by default.  No OpenCV.

Coordinates: original image pixels, x right, y down, origin top-left; a window (x0, y0, S)
has its top-left corner at (x0, y0) and S original px per window px (``Pyramid.window``).
"""

import numpy as np

from . import face_cnn, hog
from .proposals import (Pyramid, Scanner, _resample, best_windows, nms,
                        outside_better)
from .scoring import REMAKE, WINDOW, normalise_windows, platt_probability, rbf_features
from ..errors import InvalidInput

__all__ = ["HogScanner", "HOG_MAX", "HOG_OVERLAP", "HOG_REACH", "HOG_CLIMB", "HOG_FIRST",
           "HOG_FULL", "HOG_INSIDE", "HOG_INNER", "INNER_BELOW", "INNER_MAX",
           "INNER_FULL", "INNER_ACCEPT", "INNER_GRID", "CLIMB_FROM", "HOG_FLOOR",
           "RESCORE_CONTEXT", "HOG_RESCORE", "HOG_SPLIT", "HOG_BESIDE", "BESIDE_RULE",
           "HOG_CONTEXT", "HOG_LONE", "HOG_CNN", "CNN_BELOW", "SECOND_BELOW"]

#: At most this many HOG proposals (the best groups) per image go to the SVM.
HOG_MAX = 30
#: HOG boxes overlapping a better one by more than this IoU are merged into it.
HOG_OVERLAP = 0.5
#: The SVM scores a HOG box's window shifted by up to this many window px (Haar's: 1).
HOG_REACH = 2
#: At most this many hill-climbing steps move a HOG box's best window (Scanner.climb).
HOG_CLIMB = 4
#: The cascade's first stage (every second anchor) passes anchors of response >= hog_t - this.
HOG_FIRST = 0.7
#: Of each box's windows only this many, the best by the small RBF stage, reach the full SVM.
HOG_FULL = 6
#: A scored proposal with this share of its box inside a more probable one's is left out.
HOG_INSIDE = 0.9
#: The inner search of a HOG box whose own windows end below INNER_BELOW
#: (:meth:`HogScanner.inner_search`): (window sides as shares of the box side, centre
#: offsets in box sides along x, along y (y down)); None: the file's grid (format 6
#: ``hog_inner_sides``, ``hog_inner_dx``, ``hog_inner_dy``; off in files without them);
#: False: off; a grid replaces the file's for a run.
HOG_INNER = None
#: The inner search runs for boxes whose best final decision stays below this ...
INNER_BELOW = 0.0
#: ... and only for the first this many boxes (by filter response, best first).
INNER_MAX = 10
#: Of a box's inner windows this many, the best by the small RBF stage, reach the full SVM.
INNER_FULL = 2
#: An inner window replaces the box's own only when its final decision is above this too
#: (the box's filter response, high for a head, would otherwise make a face of a weak one).
INNER_ACCEPT = -0.3
#: The inner search's grid tried on the calibration people (docs/detection.md, session 13):
#: ``HOG_INNER = INNER_GRID`` turns the option on.
INNER_GRID = ((0.55, 0.7), (-0.25, 0.0, 0.25), (-0.25, 0.0, 0.25, 0.5))
#: Only windows of a final decision above this are climbed (far below it no step makes a face).
CLIMB_FROM = -1.5
#: The floor on the final SVM decision below which a HOG proposal's probability is 0: None
#: takes the file's ``hog_floor`` (-inf when the file has none, as before session 13's third
#: part); a number replaces it (-inf: no floor), for trying others.
HOG_FLOOR = None
#: The re-scorer's second square: the box's side times this (an ear's box holds half a face, a
#: face's a head and shoulders); files without ``hog_rescore_sides`` use (1, RESCORE_CONTEXT).
RESCORE_CONTEXT = 2.0
#: False: the file's re-scorer left out (its Platt's E term with it; for comparison runs;
#: a file with ``platt_hog_high`` then takes that sigmoid at every decision).
HOG_RESCORE = True
#: The SVM decision at and above which a file's ``platt_hog_high`` replaces the re-scorer's
#: sigmoid: None takes the file's ``hog_platt_split``; a number replaces it for a run (inf:
#: the re-scorer's sigmoid everywhere, -inf: the four-input one everywhere).
HOG_SPLIT = None
#: The beside rule (``detection._beside_better`` on the HOG stage's faces of an image, its
#: copies' merged in): a face of final decision below HOG_BESIDE[2], side at most HOG_BESIDE[0]
#: times a more probable face's of p >= HOG_BESIDE[3], centre within HOG_BESIDE[1] of its
#: sides of that face's centre, is left out (an ear, hair, a collar); None: off.
HOG_BESIDE = None
#: The rule tried on the calibration people (docs/detection.md, session 18).
BESIDE_RULE = (0.75, 1.0, 0.0, 0.5)
#: The context stage (``core.detection.hog_context``: where the beside rule looks, a face
#: whose surroundings' score is below a threshold is left out): True (the default since
#: session 19, docs/detection.md) the file's threshold (core/weights/hog_context.json);
#: None or False off; a number that threshold.
HOG_CONTEXT = True
#: The lone-face stage (``hog_context.lone_better``, session 20; file not shipped): None or
#: False off (the default); True hog_lone.json's threshold; a number that threshold.
HOG_LONE = None
#: The convolutional verifier (``core.detection.face_cnn``, session 21): True (the default since
#: session 21) face_cnn.json's threshold; None or False off; a number that; (t, D) only below D.
HOG_CNN = True
#: With HOG_CNN on, the filter threshold hog_t is lowered by this (faces just under it proposed).
CNN_BELOW = 0.0
#: The HOG path's second look below its filter threshold (``detection.SECOND_LOOKS``
#: "hog_below", taken by default since session 25): its search's ``DetectionConfig.hog_below``
#: (CNN_BELOW's 0.08 of sessions 16 and 21: the two calibration faces of response 0.43 and
#: 0.41 under hog_t 0.477).
SECOND_BELOW = 0.08
#: The arrays of a file's inner search grid (format 6, optional; HOG_INNER's three entries).
INNER_ARRAYS = ("hog_inner_sides", "hog_inner_dx", "hog_inner_dy")


class HogScanner(Scanner):
    """:class:`core.detection.proposals.Scanner` and the HOG proposals.

    ``platt_hog`` holds (A, B, C) or, from format 3 on, (A, B, C, D), in format 5 files with
    a re-scorer (A, B, C, D, E): p = 1 / (1 + exp(A d + C log n + D r + E s + B)) with d the
    final SVM decision, n the filter maxima merged into the box, r its best filter response
    (format 2: D = 0) and s the re-scorer's score (``hog_rescore_w`` (k, T, T, BINS),
    ``hog_rescore_b`` (), optionally ``hog_rescore_sides`` (k,), the squares as multiples of
    the box side, (1, RESCORE_CONTEXT) when absent; :meth:`hog_rescores`; none: E = 0); in
    format 6 files with ``hog_platt_split`` () and ``platt_hog_high`` (4,) = (A', B', C',
    D'), p = 1 / (1 + exp(A' d + C' log n + D' r + B')) where d >= that split (the sigmoid
    fitted without the re-scorer: a box the SVM calls a face keeps the confidence its
    decision and filter response give it, and the re-scorer ranks the boxes of lower
    decisions, ears and parts of the head); and 0 where d is below the optional
    ``hog_floor`` () (fitted by ``core.training.hog_detector.decision_floor``: a wrong box
    with a high filter response, an ear beside the face, would otherwise be probable on a
    negative decision)."""

    def __init__(self, arrays, meta=None):
        super().__init__(arrays, meta)
        if self.hog_rule_ is not None:
            platt = [float(v) for v in np.atleast_1d(self.arrays["platt_hog"])]
            #: Platt's (A, B, C) of the HOG proposals and D, on the box's filter response.
            self.platt_hog_ = tuple(platt[:3])
            self.platt_hog_response_ = platt[3] if len(platt) > 3 else 0.0
            #: E, on the re-scorer's score, and the re-scorer (weights (2 T T BINS,), bias).
            self.platt_hog_rescore_ = platt[4] if len(platt) > 4 else 0.0
            self.hog_rescore_ = (self.arrays["hog_rescore_w"].astype(np.float32).ravel(),
                                 float(self.arrays["hog_rescore_b"])) \
                if "hog_rescore_w" in self.arrays else None
            #: The re-scorer's squares, as multiples of the box's side.
            self.hog_rescore_sides_ = tuple(float(v) for v in np.atleast_1d(
                self.arrays.get("hog_rescore_sides", (1.0, RESCORE_CONTEXT))))
            #: The pose filters' side, cells (read from their shape: format 3 has 6, format 4 more).
            self.hog_template_ = int(self.hog_filters_.shape[1])
            #: The four-input sigmoid (A', B', C', D') at and above the split decision, and
            #: the split (None: neither, files without them).
            self.platt_hog_high_ = tuple(float(v) for v in self.arrays["platt_hog_high"]) \
                if "platt_hog_high" in self.arrays else None
            self.hog_platt_split_ = float(self.arrays["hog_platt_split"]) \
                if "hog_platt_split" in self.arrays else None
            #: The inner search's grid the file asks for (None: none, off).
            self.hog_inner_ = tuple(tuple(float(v) for v in np.atleast_1d(self.arrays[k]))
                                    for k in INNER_ARRAYS) \
                if INNER_ARRAYS[0] in self.arrays else None
            #: The floor on the SVM decision (-inf: none, files without ``hog_floor``).
            self.hog_floor_ = float(self.arrays["hog_floor"]) if "hog_floor" in self.arrays \
                else -np.inf

    def hog_probability(self, decision, count, response, rescore=0.0):
        """The calibrated probability (float64) of HOG faces: final decisions, counts of
        merged filter maxima, filter responses and re-scorer scores (equal shapes or
        scalars; the score is unused without a re-scorer); the four-input ``platt_hog_high_``
        where the decision is at or above the split (``hog_platt_split_``, or HOG_SPLIT when
        set; everywhere with HOG_RESCORE off); 0 where the decision is below the floor
        (``hog_floor_``, or HOG_FLOOR when set)."""
        a, b, c = self.platt_hog_
        b = b + self.platt_hog_response_ * np.asarray(response, np.float64)
        rescored = self.hog_rescore_ is not None and HOG_RESCORE
        if rescored:
            b = b + self.platt_hog_rescore_ * np.asarray(rescore, np.float64)
        p = platt_probability((a, b, c), decision, count)
        if self.platt_hog_high_ is not None:
            split = -np.inf if not rescored else \
                self.hog_platt_split_ if HOG_SPLIT is None else float(HOG_SPLIT)
            a2, b2, c2, d2 = self.platt_hog_high_
            high = platt_probability((a2, b2 + d2 * np.asarray(response, np.float64), c2),
                                     decision, count)
            p = np.where(np.asarray(decision, np.float64) >= split, high, p)
        floor = self.hog_floor_ if HOG_FLOOR is None else float(HOG_FLOOR)
        return np.where(np.asarray(decision, np.float64) >= floor, p, 0.0)

    def hog_scored(self, grey, config, pyramid=None):
        """Every HOG proposal of ``grey`` (at most HOG_MAX) scored: [(reported box (4,)
        original px, final decision, count of merged filter maxima, filter response,
        probability)] of :meth:`hog_candidates`, less those the verifier rejects (HOG_CNN) and
        each whose box lies inside a more probable one's (HOG_INSIDE of its area).
        ``pyramid``: the image's Pyramid (made here if not given)."""
        pyramid = pyramid or Pyramid(grey)
        out = [(box, d, n, r, float(self.hog_probability(d, n, r, q)))
               for box, d, n, r, q in self.hog_candidates(grey, config, pyramid)]
        return _outside_better(face_cnn.verified(out, pyramid, HOG_CNN, config.threshold))

    def hog_candidates(self, grey, config, pyramid=None):
        """Every HOG proposal of ``grey`` (at most HOG_MAX) the small RBF stage passes:
        [(reported box (4,) original px, final decision, count of merged filter maxima,
        filter response, re-scorer score (0.0 without a re-scorer))].  Each box is mapped
        to a scan window by hog_rule and the SVM scores it shifted by up to HOG_REACH window
        px and at 1/1.1 and 1.1 times its scale (as Haar boxes, ``Scanner._rule_windows``);
        the best window is hill-climbed (:meth:`climb`) when its decision is above
        CLIMB_FROM.  The rows :meth:`hog_scored` gives probabilities and Platt is fitted on
        (``core.training.hog_detector.fit_hog_platt``)."""
        if self.hog_rule_ is None:
            raise InvalidInput("These detector weights have no HOG proposal stage; use "
                               f'DetectionConfig(proposals="cascade") or `{REMAKE}`.')
        pyramid = pyramid or Pyramid(grey)
        rects, counts, resp = self.hog_boxes(grey, config, pyramid)
        x, windows, group, counts = self._rule_windows(grey, rects, counts, self.hog_rule_,
                                                       HOG_REACH, pyramid)
        if not len(x):
            return []
        d = self.hog_decisions(x, group, len(counts))
        boxes = self.report_box(windows)
        best = dict(best_windows(d, group, len(counts)))
        grid = self.inner_grid()
        out = []
        for k in range(len(counts)):
            box, di = (boxes[best[k]], float(d[best[k]])) if k in best else (None, -np.inf)
            if di > CLIMB_FROM:
                w = windows[best[k]]
                (x0, y0, S), di = self.climb(pyramid, (w[0], w[1], w[2] / WINDOW), di)
                box = self.report_box(np.array([[x0, y0, S * WINDOW, S * WINDOW]]))[0]
            if grid and di < INNER_BELOW and k < INNER_MAX:
                inner = self.inner_search(pyramid, rects[k])
                if inner is not None and inner[1] > max(di, INNER_ACCEPT):
                    (x0, y0, S), di = inner
                    box = self.report_box(np.array([[x0, y0, S * WINDOW, S * WINDOW]]))[0]
            if box is None:
                continue
            out.append((box, di, max(float(counts[k]), 1.0), float(resp[k])))
        q = self.hog_rescores(pyramid, [o[0] for o in out])
        return [(*o, float(v)) for o, v in zip(out, q)]

    def hog_features_of(self, pyramid, boxes, sides=None):
        """The re-scorer's input (m, k, T, T, BINS) float32 of reported boxes (m, 4) (x, y,
        side, side), original px: the HOG features (``hog.square_features``) of the filter
        square of a box of f times each box's side, same centre, for the k factors f of
        ``sides`` (None: the file's, ``hog_rescore_sides_``; (1, RESCORE_CONTEXT) without)."""
        T = self.hog_template_
        sides = self.hog_rescore_sides_ if sides is None else tuple(sides)
        out = np.zeros((len(boxes), len(sides), T, T, hog.BINS), np.float32)
        for i, (x, y, side, _) in enumerate(boxes):
            for j, f in enumerate(sides):
                out[i, j] = hog.square_features(pyramid, x + side / 2, y + side / 2, f * side, T)
        return out

    def hog_rescores(self, pyramid, boxes):
        """The re-scorer's scores (m,) float64 of reported boxes (m, 4): w . features + b
        (:meth:`hog_features_of`); zeros without a re-scorer (or with HOG_RESCORE off)."""
        if self.hog_rescore_ is None or not HOG_RESCORE or not len(boxes):
            return np.zeros(len(boxes))
        w, b = self.hog_rescore_
        F = self.hog_features_of(pyramid, boxes).reshape(len(boxes), -1)
        return F.astype(np.float64) @ w.astype(np.float64) + b

    def inner_search(self, pyramid, rect):
        """The best window inside a HOG box (x, y, side, side), original px, whose own
        windows fail (HOG_INNER): scan windows of side f * side for f in HOG_INNER[0],
        centred at the box centre moved by (a, b) box sides for a in HOG_INNER[1] (x) and
        b in HOG_INNER[-1] (y; the same offsets when HOG_INNER has two entries), scored
        by the small RBF stage; of the INNER_FULL best it passes the one the full SVM
        scores best is hill-climbed (:meth:`climb`).  A face seen from above (the hair and the top
        of the head fill the box) lies in the box's lower part at 0.5-0.7 of its side,
        where the rule's window (0.79 of the side, centred) misses it.  Returns ((x0, y0, S),
        final decision) or None when the small stage passes none."""
        proj, sv, sv_sq, coef, b, gamma, t = self.rbf_[0]
        x, y, side = rect[0], rect[1], rect[2]
        grid = self.inner_grid()
        cand = []
        for f in grid[0]:
            ws = f * side
            for a in grid[1]:
                for c in grid[-1]:
                    cx, cy = x + side * (0.5 + a), y + side * (0.5 + c)
                    cand.append((cx - ws / 2, cy - ws / 2, ws / WINDOW))
        x = normalise_windows(pyramid.windows(cand))
        f = rbf_features(x)
        small = self.rbf_decision(f if proj is None else f @ proj, sv, sv_sq, coef, b, gamma)
        top = [int(k) for k in np.argsort(-small, kind="stable")[:INNER_FULL] if small[k] >= t]
        if not top:
            return None
        d = self.final_decision(x[top], f[top])
        k = int(np.argmax(d))
        return self.climb(pyramid, cand[top[k]], float(d[k]))

    def inner_grid(self):
        """The inner search's grid (sides, x offsets, y offsets) for this run: HOG_INNER when
        set (False: None, off), else the file's (``hog_inner_``; None without one)."""
        if HOG_INNER is None:
            return self.hog_inner_
        return HOG_INNER or None

    def hog_decisions(self, x, group, n):
        """Final decisions (m,) float64 of the normalised windows x (m, 361) of n boxes
        (``group`` (m,) naming each window's box), -inf where not scored: the small RBF
        stage rejects windows below its threshold, as in the numpy cascade, and of each
        box's others only its HOG_FULL best by the small stage reach the full SVM (all of
        them with HOG_FULL None, or weights whose cascade is not two RBF stages)."""
        if HOG_FULL is None or len(self.rbf_) != 2:
            return self.score_windows(x)
        proj, sv, sv_sq, coef, b, gamma, t = self.rbf_[0]
        f = rbf_features(x)
        small = self.rbf_decision(f if proj is None else f @ proj, sv, sv_sq, coef, b, gamma)
        order = np.lexsort((-small, group))             # by box, best small decision first
        rank = np.empty(len(order), np.int64)
        start = np.searchsorted(group[order], np.arange(n))
        rank[order] = np.arange(len(order)) - np.repeat(start, np.diff(np.r_[start, len(order)]))
        chosen = np.nonzero((small >= t) & (rank < HOG_FULL))[0]
        d = np.full(len(x), -np.inf)
        if len(chosen):
            d[chosen] = self.final_decision(x[chosen], f[chosen])
        return d

    def climb(self, pyramid, window, decision, steps=None):
        """Hill-climb a scan window (x0, y0, S) of final decision ``decision``: move it to
        the best of its 3x3 neighbours one window px apart and its two neighbours 1.1 times
        larger and smaller (same centre) while the small RBF stage scores that better, at
        most ``steps`` times (None: HOG_CLIMB); then the window of the better final
        decision, the start or the end (:meth:`final_decision`).  HOG boxes sit looser on a
        face than Haar boxes, and the SVM needs its window within about a window px.
        Returns (window, decision)."""
        proj, sv, sv_sq, coef, b, gamma, _ = self.rbf_[0]
        steps = HOG_CLIMB if steps is None else steps

        def small(w):
            f = rbf_features(normalise_windows(pyramid.windows(w)))
            return self.rbf_decision(f if proj is None else f @ proj, sv, sv_sq, coef, b, gamma)

        start = cur = tuple(window)
        best = small([cur])[0]
        for _ in range(steps):
            x0, y0, S = cur
            c = WINDOW * S / 2
            cand = [(x0 + i * S, y0 + j * S, S) for i in (-1, 0, 1) for j in (-1, 0, 1)
                    if i or j]
            cand += [(x0 + c - c * f, y0 + c - c * f, S * f) for f in (1 / 1.1, 1.1)]
            d = small(cand)
            k = int(np.argmax(d))
            if not d[k] > best:
                break
            cur, best = cand[k], float(d[k])
        if cur == start:
            return start, decision
        end = float(self.final_decision(normalise_windows(pyramid.windows([cur])))[0])
        return (cur, end) if end > decision else (start, decision)

    def filter_threshold(self, below=0.0):
        """hog_t, less CNN_BELOW when the verifier is on (HOG_CNN), less ``below`` (a
        search's ``DetectionConfig.hog_below``)."""
        return self.hog_t_ - (CNN_BELOW if face_cnn.enabled(HOG_CNN) else 0) - below

    def hog_scales(self, shape, config):
        """The HOG pyramid's scales (original px per level px), smallest first, from the
        smallest face ``config`` searches to the largest the image holds, hog.STEP apart."""
        h, w = shape
        side = hog.template_side(self.hog_template_)
        smallest = max(config.min_face, config.min_face_fraction * min(h, w))
        largest = min(h, w) if config.max_face == 0 else min(config.max_face, min(h, w))
        s, out = self.hog_first_scale(smallest), []
        while side * s <= min(h, w) * hog.CONTEXT and s / hog.CONTEXT * side <= largest * 1.0001:
            out.append(s)
            s *= hog.STEP
        return out

    def hog_first_scale(self, smallest):
        """The first level's scale (original px per level px) of a search from faces of
        ``smallest`` original px: its filter square holds the face with hog.CONTEXT."""
        return smallest * hog.CONTEXT / hog.template_side(self.hog_template_)

    def hog_levels(self, grey, config, pyramid=None):
        """[(s, level image float32)] of :meth:`hog_scales`, resampled from one Pyramid
        (``pyramid``, the image's, made here if not given)."""
        h, w = grey.shape
        pyramid = pyramid or Pyramid(grey)
        cache = getattr(pyramid, "hog_cache", None)
        out = []
        for s in self.hog_scales((h, w), config):
            if cache is not None and ("level", s) in cache:
                out.append((s, cache[("level", s)]))
                continue
            m, base = pyramid.base(s)
            out.append((s, _resample(base, s / m, int(w / s), int(h / s), m)))
            if cache is not None:
                cache[("level", s)] = out[-1][1]
        return out

    def hog_maps(self, level, below=0.0, cache=None, key=None):
        """The best pose filter's response at the anchors of a level (nh, nw) float32 (-inf
        where the cascade does not evaluate it) and the anchors (nh, nw) bool whose 3x3
        neighbourhood it holds (``hog.cascade_responses`` with the first stage passing
        responses from the filter threshold (:meth:`filter_threshold` of ``below``) -
        HOG_FIRST; HOG_FIRST None: every anchor).  ``cache``: a dict (a Pyramid's
        ``hog_cache``) keeping the level's features and first-stage responses under ``key``
        (its scale) for another search of the same level (the second look "hog_below")."""
        entry = None if cache is None else cache.get(("maps", key))
        if entry is not None and entry[0] is self:
            F, coarse = entry[1:]
        else:
            F, coarse = hog.hog_features(level), None
        if HOG_FIRST is None:
            r = hog.responses(F, self.hog_filters_, self.hog_biases_).max(0)
            return r, np.ones(r.shape, bool)
        if coarse is None and all(n > (self.hog_template_ - 1) * (hog.CELL // hog.STRIDE)
                                  for n in F.shape[:2]):
            coarse = hog.coarse_responses(F, self.hog_filters_, self.hog_biases_).max(0)
        if cache is not None:
            cache[("maps", key)] = (self, F, coarse)
        return hog.cascade_responses(F, self.hog_filters_, self.hog_biases_,
                                     self.filter_threshold(below) - HOG_FIRST, coarse)

    def hog_boxes(self, grey, config, pyramid=None):
        """Proposed face boxes (m, 4), original px, their counts of merged filter maxima
        (m,) and their filter responses (m,): the 3x3 local maxima of the best response at or
        above the filter threshold (:meth:`filter_threshold`: hog_t, less ``config.hog_below``)
        on every level, each suppressing the worse ones it overlaps (IoU > HOG_OVERLAP), the
        HOG_MAX best."""
        boxes, scores = [], []
        below = float(getattr(config, "hog_below", 0.0))
        cache = getattr(pyramid, "hog_cache", None)
        for s, level in self.hog_levels(grey, config, pyramid):
            R, complete = self.hog_maps(level, below, cache, s)
            if R.size == 0:
                continue
            iy, ix = hog.local_maxima(R, self.filter_threshold(below), complete)
            if len(iy):
                boxes.append(hog.level_boxes(iy, ix, s, self.hog_template_))
                scores.append(R[iy, ix].astype(np.float64))
        if not boxes:
            return np.zeros((0, 4)), np.zeros(0), np.zeros(0)
        boxes, scores = np.concatenate(boxes), np.concatenate(scores)
        # Greedy, best first: a box suppresses those overlapping it by IoU > HOG_OVERLAP
        # (kept as they are: averaging boxes, or suppressing boxes that one contains,
        # lost calibration faces' proposals; docs/detection.md).
        kept = nms(boxes, scores, HOG_OVERLAP, contain=None)[:HOG_MAX]
        return (np.array([boxes[i] for i, _, _ in kept]),
                np.array([max(len(near), 1) for _, _, near in kept], np.float64),
                np.array([scores[i] for i, _, _ in kept]))


def _outside_better(scored):
    """The scored proposals [(box, ..., probability)] less each whose box has at least
    HOG_INSIDE of its area inside a more probable one's kept (``proposals.outside_better``)."""
    return outside_better(scored, HOG_INSIDE)

