"""A small convolutional face verifier on the HOG path (issue 19, session 21; on by default since
session 21, docs/detection.md: ``core.detection.hog_proposals.HOG_CNN``).

The HOG path's wrong boxes are ears, hair, collars, lettering, logos and foliage that the
paper's SVM (a 19x19 window) and the linear pose filters let through, and the faces it misses
lie just under the filter threshold (docs/detection.md, sessions 18-20).  This network judges
each scored HOG proposal from a larger view than the SVM's: the grey square of MARGIN times
the proposal's reported box side about the box's centre (brow to chin, so the square holds the
ears, the hair and the collar), resampled to SIZE x SIZE (:func:`crops`), normalised per crop
(``core.landmarks.cnn.normalised``: zero mean, over its standard deviation plus 2.55), and
gives one logit, the log-odds of "a face" (:meth:`FaceCnn.logits`).  A proposal whose logit is
below the threshold is left out (:func:`verified`, applied by ``HogScanner.hog_scored`` to each
searched canvas, the image itself or a mirrored or turned copy, where every box is upright);
the proposals kept keep the probability the calibrated sigmoid gave them.

The network (``core.landmarks.cnn.forward``, numpy: each 3x3 convolution an im2col matrix
product): per entry of the file's ``channels`` a 3x3 convolution (padding 1), ReLU and 2x2 max
pooling on the (SIZE, SIZE) crop, then a hidden layer with ReLU and one output.  Weights
core/weights/face_cnn.npz/.json (arrays ``conv{i}_weight`` (Cout, Cin, 3, 3), ``conv{i}_bias``
(Cout,), ``hidden_weight`` (H, Cin (SIZE / 2^k)^2), ``hidden_bias`` (H,), ``out_weight``
(1, H), ``out_bias`` (1,), ``threshold`` () the logit below which a proposal is left out;
float32; format FORMAT_ENSEMBLE: an ensemble, every array but ``threshold`` stacked on a first
axis of M members (the json's ``network`` ``members`` M), the logit the members' mean),
trained off-line in PyTorch by COMMAND on the faces68 training people only (their annotated
faces jittered, the HOG path's own proposals on their photos and face-free crops,
random squares and CBCL's training non-faces; since session 23 half the positives of each batch
given a harder light, an occluder or lettering behind the face, ``core.training.face_cnn.varied``,
and the file's threshold -6, where the former file's was -11).  No OpenCV, no torch at run
time.

Coordinates: original px of the searched picture, x right, y down, origin top-left; a box
(x, y, side, side) spans [x, x + side) x [y, y + side).
"""

from functools import lru_cache

import numpy as np

from ..errors import InvalidModelFile
from ..io.imageops import bilinear_sample
from ..io.storage import WEIGHTS_DIR, load_weights
from ..landmarks.cnn import CnnModel, forward, normalised

__all__ = ["FaceCnn", "crops", "enabled", "verified", "load_face_cnn", "NAME", "FORMAT", "FORMAT_ENSEMBLE",
           "FORMATS", "COMMAND",
           "SIZE", "MARGIN", "DIRECTORY"]

#: The weights' name (core/weights/NAME.npz) and format version.
NAME = "face_cnn"
FORMAT = 1
#: The format of an ensemble's file (FORMATS: the versions read).
FORMAT_ENSEMBLE = 2
FORMATS = frozenset({FORMAT, FORMAT_ENSEMBLE})
#: The command that makes core/weights/face_cnn.npz (PyTorch, training only).
COMMAND = "OMP_NUM_THREADS=1 PYTHONPATH=. /tmp/torchvenv/bin/python -m core.training.face_cnn"
#: The crop's side, samples, and its side as a multiple of the reported box's side.
SIZE = 32
MARGIN = 1.6
#: The directory :func:`verified` reads NAME.npz from (None: core/weights); the evaluation
#: commands' ``--cnn DIR`` sets it to try a file before it is shipped.
DIRECTORY = None


def crops(pyramid, boxes, angles=None, size=SIZE, margin=MARGIN):
    """Raw grey crops (m, size, size) float32 (the picture's grey levels, 0..255) of boxes
    (m, >= 3) (x, y, side, ...), original px of ``pyramid``'s picture
    (``core.detection.proposals.Pyramid``): the square of margin * side about the box's centre,
    turned by ``angles`` (m,) degrees about it when given (the crop's x axis along (cos a,
    sin a), y down), crop pixel (i, j) at centre + R (j + 0.5 - size / 2, i + 0.5 - size / 2)
    s, s = margin * side / size original px; sampled bilinearly from the pyramid's base of
    the largest power of two m <= s (no skipped pixels); outside the picture its border
    repeated."""
    out = np.zeros((len(boxes), size, size), np.float32)
    if not len(boxes):
        return out
    boxes = np.asarray(boxes, np.float64).reshape(len(boxes), -1)
    u = np.arange(size) + 0.5 - size / 2
    du, dv = np.meshgrid(u, u)
    for k, b in enumerate(boxes):
        side = b[2]
        s = margin * side / size
        cx, cy = b[0] + side / 2 - 0.5, b[1] + side / 2 - 0.5    # pixel centres at integers
        a = 0.0 if angles is None else np.radians(float(angles[k]))
        ca, sa = np.cos(a) * s, np.sin(a) * s
        X, Y = cx + ca * du - sa * dv, cy + sa * du + ca * dv
        m, base = pyramid.base(s)
        out[k] = bilinear_sample(base, (X - (m - 1) / 2) / m, (Y - (m - 1) / 2) / m)
    return out


class FaceCnn:
    """The verifier of a weights file's arrays (see the module docstring); ``threshold_`` the
    file's logit threshold, ``size_`` and ``margin_`` the crop's (the file's json
    ``network``)."""

    def __init__(self, arrays, meta=None):
        meta = meta or {}
        net = meta.get("network", {})
        todo = f" Rebuild it with `{COMMAND}`."
        try:
            k = int(net["convs"])
            self.size_ = int(net["size"])
            self.margin_ = float(net["margin"])
            members = net.get("members")
            f = lambda name: np.asarray(arrays[name], np.float32)  # noqa: E731
            names = [n for i in range(k) for n in (f"conv{i}_weight", f"conv{i}_bias")] + \
                ["hidden_weight", "hidden_bias", "out_weight", "out_bias"]
            stacks = [f(n) for n in names]
            if members is None:                 # format 1: one network
                stacks = [a[None] for a in stacks]
            elif int(members) < 1 or any(len(a) != int(members) for a in stacks):
                raise ValueError(f"{members} members but arrays of {[len(a) for a in stacks]}")
            self.threshold_ = float(arrays["threshold"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidModelFile(f"{NAME}.npz lacks an array or setting ({exc}).{todo}")
        self.models_ = tuple(self._network(one, k, meta, todo) for one in zip(*stacks))
        self.meta = meta

    def _network(self, a, k, meta, todo):
        """The CnnModel of one member's arrays ``a`` (conv weights and biases in turn, then the
        hidden and output layers' weights and biases), checked."""
        convs = tuple((a[2 * i], a[2 * i + 1]) for i in range(k))
        hidden, out = (a[2 * k], a[2 * k + 1]), (a[2 * k + 2], a[2 * k + 3])
        cin, side = 1, self.size_
        for w, b in convs:
            if w.ndim != 4 or w.shape[1:] != (cin, 3, 3) or b.shape != (w.shape[0],):
                raise InvalidModelFile(f"{NAME}.npz: a convolution of shape {w.shape} does not "
                                       f"follow {cin} channels (3x3 expected).{todo}")
            cin, side = w.shape[0], side // 2
        if hidden[0].shape != (len(hidden[1]), cin * side * side) or \
                out[0].shape != (1, len(hidden[1])) or out[1].shape != (1,):
            raise InvalidModelFile(f"{NAME}.npz: the dense layers {hidden[0].shape}, "
                                   f"{out[0].shape} do not fit {cin}x{side}x{side}.{todo}")
        if not all(np.isfinite(x).all() for x in a):
            raise InvalidModelFile(f"{NAME}.npz holds non-finite weights.{todo}")
        return CnnModel(convs, hidden, out, 1.0, meta)

    def logits(self, raw):
        """Logits (m,) float64 of raw crops (m, size, size) (:func:`crops`): the mean of the
        members' (one network in a format 1 file)."""
        if not len(raw):
            return np.zeros(0)
        x = normalised(raw)
        return np.mean([forward(m, x)[:, 0].astype(np.float64) for m in self.models_], axis=0)

    def scores(self, pyramid, boxes, angles=None):
        """Logits (m,) float64 of boxes (m, >= 3) of ``pyramid``'s picture."""
        return self.logits(crops(pyramid, boxes, angles, self.size_, self.margin_))


@lru_cache(maxsize=4)
def load_face_cnn(directory=None):
    """The verifier of NAME.npz/.json in ``directory`` (None: core/weights; cached).  Raises
    MissingModelFile, UnsupportedVersion or InvalidModelFile."""
    return FaceCnn(*load_weights(NAME, FORMATS, directory or WEIGHTS_DIR, COMMAND))


def enabled(setting):
    """Whether a ``hog_proposals.HOG_CNN`` setting turns the verifier on (not None, not
    False; a pair (threshold, D) by its threshold)."""
    setting = setting[0] if isinstance(setting, tuple) else setting
    return setting is not None and setting is not False


def verified(scored, pyramid, setting, lowest=0.0, model=None):
    """The scored HOG proposals ``scored`` [(box (4,), final decision, ..., probability)]
    less each judged one whose logit (:meth:`FaceCnn.scores`) is below the threshold
    ``setting`` says: None or False: ``scored`` as it is (off); True: the file's; a number:
    that; a pair (True or a number, D): that threshold, and only proposals of final SVM
    decision below D judged (those the SVM calls faces kept unjudged; D inf: all, as a
    single value judges).  Proposals of probability below ``lowest`` (which the caller's
    threshold drops anyway) are kept unjudged.  ``model``: a :class:`FaceCnn` (None:
    :func:`load_face_cnn` of DIRECTORY)."""
    if not enabled(setting) or not scored:
        return scored
    setting, below = setting if isinstance(setting, tuple) else (setting, np.inf)
    idx = [i for i, row in enumerate(scored) if row[-1] >= lowest and row[1] < below]
    if not idx:
        return scored
    model = model or load_face_cnn(DIRECTORY)
    t = model.threshold_ if setting is True else float(setting)
    s = model.scores(pyramid, [scored[i][0] for i in idx])
    drop = {i for i, v in zip(idx, s) if v < t}
    return [row for i, row in enumerate(scored) if i not in drop]
