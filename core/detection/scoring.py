"""The detector's trained arrays and its numpy decisions (paper, Section 2.1; STYLE.md, habit 5).

Every window the detector scores is a 19x19 grey patch (the CBCL size) framed by the eye and
mouth centres, normalised to zero mean and unit std (:func:`normalise_windows`).  The RBF
stages see the window minus its best-fit brightness plane with the corners masked
(:func:`rbf_features`); an RBF SVM's decision is ``exp(-gamma |x - sv|^2) @ dual_coef +
intercept`` (:func:`rbf_decision`), the last stage's averaged with its mirror image near the
boundary.  The final decision is mapped to a probability by Platt's sigmoid
(:func:`platt_probability`), fitted on people kept out of SVM training, so that scores
compare across images and video frames.  Training is ``core.training.detector``.
"""

import numpy as np

__all__ = ["Scorer", "WINDOW", "FORMAT_VERSION", "READ_VERSIONS", "REMAKE", "MIRROR_FROM", "FEATURE_MASK",
           "normalise_windows", "rbf_features", "rbf_decision", "platt_probability"]

#: Side of the classifier's window in pyramid pixels (the CBCL patch size).
WINDOW = 19
#: The version of core/weights/detector.npz this code writes (2: version 1 and the HOG
#: proposal stage's arrays; 3: platt_hog gains D, on the HOG box's filter response; 4: HOG
#: filters of any side, read from their shape: 8x8 or 10x10 cells; 5: optionally the HOG
#: re-scorer, hog_rescore_w and hog_rescore_b, and platt_hog's E on its score; 6: optionally
#: platt_hog_high and hog_platt_split, the sigmoid without the re-scorer at and above a
#: decision, and hog_inner_sides/_dx/_dy, the inner search's grid).
FORMAT_VERSION = 6
#: The versions it reads (a version 1 file has no HOG stage).
READ_VERSIONS = (1, 2, 3, 4, 5, 6)
#: The command that rebuilds the detector weights.
REMAKE = "python -m core.training.detector"
#: Final decisions above this are averaged with the mirrored window's (see score_windows).
MIRROR_FROM = -1.0


def normalise_windows(w):
    """(n,19,19) or (n,361) windows -> (n,361) float32, zero mean, unit std (floor 2)."""
    w = np.asarray(w, np.float64).reshape(len(w), -1)
    m = w.mean(1, keepdims=True)
    s = np.maximum(w.std(1, keepdims=True), 2.0)
    return ((w - m) / s).astype(np.float32)


def _plane_basis():
    u = np.arange(WINDOW, dtype=np.float64) - (WINDOW - 1) / 2
    X, Y = np.meshgrid(u, u)
    A = np.stack([np.ones(WINDOW * WINDOW), X.ravel(), Y.ravel()], 1)      # (361, 3)
    # An oval mask that drops the corners (background more often than face).
    mask = ((X / 9.5) ** 2 + (Y / 10.5) ** 2).ravel() <= 1.15
    return A, np.linalg.pinv(A), mask


_PLANE, _PLANE_PINV, FEATURE_MASK = _plane_basis()


def rbf_features(windows):
    """The RBF stages' input (after Sung & Poggio / Osuna et al.): the normalised window
    (n, 361) minus its best-fit brightness plane (lighting correction), the corners cut by
    an oval mask, renormalised to zero mean and unit std: (n, 329) float32."""
    x = np.asarray(windows, np.float32)
    x = x - (x @ _PLANE_PINV.T.astype(np.float32)) @ _PLANE.T.astype(np.float32)
    x = x[:, FEATURE_MASK]
    x = x - x.mean(1, keepdims=True)
    return x / np.maximum(x.std(1, keepdims=True), 1e-3)


def rbf_decision(x, sv, sv_sq, coef, intercept, gamma):
    """RBF SVM decision for rows x (n,d): exp(-gamma |x - sv|^2) @ coef + intercept, with
    sv (m,d) support vectors, sv_sq (m,) their squared norms, coef (m,) dual coefficients.
    Equal to scikit-learn's SVC.decision_function (tests/core/detection)."""
    x = np.asarray(x, np.float32)
    d2 = np.einsum("ij,ij->i", x, x)[:, None] + sv_sq[None, :] - 2.0 * (x @ sv.T)
    np.maximum(d2, 0, out=d2)
    return np.exp(-gamma * d2) @ coef + intercept


def platt_probability(coefficients, decision, count=1):
    """Platt's sigmoid of a face's final decision value d and its evidence count n:
    1 / (1 + exp(A d + C log n + B)) with coefficients (A, B, C) (Platt 1999, extended by
    the count of overlapping detections, the evidence Rowley et al. and Viola & Jones
    threshold on).  n is the number of windows merged into the face (numpy cascade) or the
    Haar box's raw neighbour count (Haar proposals); each has its own coefficients."""
    a, b, c = coefficients
    z = a * np.asarray(decision, np.float64) + c * np.log(np.asarray(count, np.float64)) + b
    return 1.0 / (1.0 + np.exp(np.clip(z, -50, 50)))


class Scorer:
    """The trained detector's arrays and its decisions (numpy prediction only).

    Arrays (all float32 unless said): ``linear_w`` (L,19,19), ``linear_b`` (L,),
    ``linear_t`` (L,) thresholds of the L linear stages (on the normalised window); for each
    RBF stage k = 0..K-1 (on rbf_features, 329 values): optional ``rbf{k}_proj`` (329, q)
    PCA projection, ``rbf{k}_sv`` (n_k, q or 329) support vectors (float16 when large),
    ``rbf{k}_coef`` (n_k,) dual coefficients, ``rbf{k}_b`` () intercept, ``rbf{k}_gamma``
    (), ``rbf{k}_t`` () threshold (unused for the last); ``platt`` (3,) = (A, B, C) for the
    numpy cascade, C on the log of the number of merged windows;
    ``box_rule`` (3,) = (dx, dy, scale) mapping a scan window to the reported box;
    ``crop_rule`` (3,) = (cx, cy, side) mapping a box to the 200x200 crop (see crop_face);
    ``haar_rule`` (3,) = (r, ox, oy): a Haar box (x, y, s, s) proposes the scan window of
    side r s centred at (x + (0.5 + ox) s, y + (0.5 + oy) s); ``platt_haar`` (3,) = Platt's
    (A, B, C) for Haar proposals, C on the log of the Haar box's raw neighbour count.
    Format 2 adds the HOG proposals (``core.detection.hog``): ``hog_w`` (P, 6, 6, 9) pose
    filters, ``hog_b`` (P,) biases, ``hog_mirror`` (P,) uint8 (1: also run mirrored),
    ``hog_t`` () response threshold, ``hog_rule`` (3,) as haar_rule for a HOG box, and
    ``platt_hog`` (3,), C on the log of the number of filter maxima merged into the box;
    format 3: ``platt_hog`` (4,), D on the box's filter response (read by
    ``core.detection.hog_proposals.HogScanner``, whose ``hog_probability`` uses all four);
    format 4: ``hog_w`` (P, T, T, 9), T > 6 (10 shipped; the side is read from the shape),
    and optionally ``hog_floor`` () float32, the SVM decision below which a HOG proposal's
    probability is 0 (read by ``HogScanner``; none when absent); format 5: optionally
    ``hog_rescore_w`` (2, T, T, 9) and ``hog_rescore_b`` (), a linear re-scorer of the HOG
    boxes' features, with ``platt_hog`` (5,), E on its score (``HogScanner.hog_rescores``);
    format 6: optionally ``platt_hog_high`` (4,), Platt's (A, B, C, D) fitted without the
    re-scorer, and ``hog_platt_split`` (), the SVM decision at and above which it gives the
    HOG proposals' probability (``HogScanner.hog_probability``), and ``hog_inner_sides``,
    ``hog_inner_dx``, ``hog_inner_dy`` (float32), the grid of the HOG boxes' inner search
    the file was calibrated with (``HogScanner.inner_search``; off without them).

    The scanning (``core.detection.proposals.Scanner``) and the search
    (``core.detection.detection.Detector``) build on this class.
    """

    rbf_decision = staticmethod(rbf_decision)

    def __init__(self, arrays, meta=None):
        self.arrays = {k: np.asarray(v) for k, v in arrays.items()}
        self.meta = meta or {}
        a = self.arrays
        #: (L,19,19) linear filters, intercepts and thresholds, applied in sequence.
        self.linear_w_ = a["linear_w"].astype(np.float64).reshape(-1, WINDOW, WINDOW)
        self.linear_b_ = np.atleast_1d(a["linear_b"]).astype(np.float64)
        self.linear_t_ = np.atleast_1d(a["linear_t"]).astype(np.float64)
        #: The linear filters' FFT spectra per padded level size (filled by linear_maps).
        self._spectra = {}
        self.rbf_ = []
        k = 0
        while f"rbf{k}_sv" in a:
            sv = a[f"rbf{k}_sv"].astype(np.float32)
            proj = a.get(f"rbf{k}_proj")
            self.rbf_.append((None if proj is None else proj.astype(np.float32), sv,
                              np.einsum("ij,ij->i", sv, sv), a[f"rbf{k}_coef"]
                              .astype(np.float32), float(a[f"rbf{k}_b"]),
                              float(a[f"rbf{k}_gamma"]), float(a[f"rbf{k}_t"])))
            k += 1
        self.platt_ = tuple(float(v) for v in a["platt"])
        self.box_rule_ = tuple(float(v) for v in a["box_rule"])
        self.crop_rule_ = tuple(float(v) for v in a["crop_rule"])
        self.haar_rule_ = tuple(float(v) for v in a["haar_rule"]) if "haar_rule" in a else None
        self.platt_haar_ = tuple(float(v) for v in a["platt_haar"]) if "platt_haar" in a \
            else self.platt_
        #: HOG proposals (format 2; None in a version 1 file): the pose filters with the
        #: mirrored copies of the turned ones, their biases, threshold, rule and Platt.
        self.hog_rule_ = tuple(float(v) for v in a["hog_rule"]) if "hog_rule" in a else None
        if self.hog_rule_ is not None:
            w = a["hog_w"].astype(np.float32)
            b = a["hog_b"].astype(np.float32)
            turned = np.nonzero(a["hog_mirror"])[0]
            self.hog_filters_ = np.concatenate([w, w[turned][:, :, ::-1, ::-1]])
            self.hog_biases_ = np.concatenate([b, b[turned]])
            self.hog_t_ = float(a["hog_t"])
            self.platt_hog_ = tuple(float(v) for v in a["platt_hog"])

    def probability(self, decision, count=1, haar=False, hog=False):
        """The calibrated probability (0..1, float64) of final decisions and their evidence
        counts: :func:`platt_probability` with the numpy cascade's coefficients, or with
        ``haar`` the Haar proposals', with ``hog`` the HOG proposals'."""
        coefficients = self.platt_hog_ if hog else self.platt_haar_ if haar else self.platt_
        return platt_probability(coefficients, decision, count)

    def score_windows(self, windows):
        """Final decision for normalised windows (n, 361) that passed the linear stages;
        -inf where an earlier RBF stage rejects.  Returns (n,) float64.

        The RBF stages see :func:`rbf_features` of the window; the last one's decision d is,
        where d > MIRROR_FROM, averaged with that of the mirrored window (faces are
        symmetric and the SVM was trained on both; far below the boundary it cannot matter).
        """
        out = np.full(len(windows), -np.inf)
        alive = np.arange(len(windows))
        x = rbf_features(windows)
        for i, (proj, sv, sv_sq, coef, b, gamma, t) in enumerate(self.rbf_):
            if not len(alive):
                break
            if i == len(self.rbf_) - 1:
                out[alive] = self.final_decision(windows[alive], x)
            else:
                d = rbf_decision(x if proj is None else x @ proj, sv, sv_sq, coef, b, gamma)
                keep = d >= t
                alive, x = alive[keep], x[keep]
        return out

    def final_decision(self, windows, features=None):
        """The last RBF stage on normalised windows (n, 361), averaged with the mirrored
        window's decision where it exceeds MIRROR_FROM.  Returns (n,) float64."""
        proj, sv, sv_sq, coef, b, gamma, _ = self.rbf_[-1]
        x = rbf_features(windows) if features is None else features
        d = rbf_decision(x if proj is None else x @ proj, sv, sv_sq, coef, b, gamma)
        near = np.nonzero(d > MIRROR_FROM)[0]
        if len(near):
            w = windows[near].reshape(-1, WINDOW, WINDOW)[:, :, ::-1].reshape(len(near), -1)
            m = rbf_features(w)
            d[near] = (d[near] + rbf_decision(m if proj is None else m @ proj, sv, sv_sq,
                                              coef, b, gamma)) / 2
        return d.astype(np.float64)

    def report_box(self, windows):
        """Scan windows (n,4) -> reported face boxes (n,4): scaled by box_rule about the
        window centre shifted by (dx, dy) window sides."""
        dx, dy, k = self.box_rule_
        side = windows[:, 2]
        cx = windows[:, 0] + side * (0.5 + dx)
        cy = windows[:, 1] + side * (0.5 + dy)
        return np.stack([cx - k * side / 2, cy - k * side / 2, k * side, k * side], 1)
