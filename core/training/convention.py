"""Which convention the landmarks follow, and faces68's annotation moved to it: ``python -m core.training.convention``.

The fit (``core.fitting.map_fit``) matches located points to the ICT model's landmark
vertices, which were placed on the iBUG / 300-W 68-point convention (the same one LFPW,
menpo and AFLW2000-3D follow, and dlib's shape predictor learned).  faces68's annotators
placed some points elsewhere (the inner eye corners further out towards the ears, among
others); a model trained on faces68 as it is learns their habit and the fit then reads
eyes set wider apart than they are.  This module measures that habit per point and moves
faces68's annotation to the model's convention before training (``to_model_convention``).

Measurement: a common reference predicts the points on faces68's validation people and on
the iBUG-convention smoke sets (LFPW, menpo, AFLW2000-3D's 68 points of ``pt3d_68``, and the
dlib examples, whose points dlib's own model made); the reference's mean residual
``annotation - reference`` on each set, in the eye frame (below), differs between the sets
only by their annotation conventions (where the reference behaves alike on both).  The
offset of faces68 from the iBUG convention at each point is the faces68 mean residual
minus the iBUG sets' mean residual.  Two references: the shipped pipeline's own 51 inner
points (``core.landmarks.locating.locate_in_image``, as the reconstruction runs it), and
dlib's 68-point predictor (all 68 points; where dlib is installed).  faces68 points are
taken with ``core.training.corner_data.FACES68_OFFSET`` added, as training takes them, so
the offsets are what remains after that fixed shift.

Eye frame: origin anywhere, x along the line from the outer corner of the subject's right
eye (iBUG 36, image left) to that of the left eye (45), y perpendicular to it pointing down
the face (image y when the face is upright), both in units of that outer-eye-corner
distance.  An offset (dx, dy) of a point moves it by dx * d * u + dy * d * v in image px
(u the unit eye axis, v = (-u_y, u_x), d the eye distance).

The offsets are made mirror-symmetric (a point's and its mirror partner's, x negated,
averaged): the descent trains on mirrored copies as well, so it can learn only the
symmetric part, and averaging halves the noise.  The measured table is ``MEASURED_OFFSETS``
(68, 2), from the run recorded in ``MEASURED``; what is applied, ``FACES68_FROM_IBUG``, is
its inner eye corners only (``APPLIED`` says why): the rest did not pay on faces the
measurement never saw.  The shipped descent applies it at run time to the points its steps
find (``core.landmarks.descent.to_convention``; ``python -m core.training.descent
--keep-inner``); a full retraining moves the training annotation by it instead.

Against dlib on the fit people (``--against-dlib``): dlib's 68-point predictor (trained on
iBUG 300-W) as the reference on faces68's fit people alone (the people the weights learn on;
never the validation people or the smoke sets): per face ``annotation + FACES68_OFFSET -
dlib`` in the eye frame, faces whose dlib detector missed them or whose prediction failed
left out, made mirror-symmetric, its standard error by resampling people
(``person_bootstrap``); the table is ``core.landmarks.correction.FACES68_MINUS_DLIB``, which
the run-time correction (``CornerConfig.correction``, off by default) uses, and which training
can take by name (``CONVENTIONS``, ``to_model_convention(points, name)``).  Beside it, for
information only, dlib's own mean offset from the human annotation of AFLW2000-3D, menpo and
LFPW: how far dlib's convention lies from those annotators'.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..landmarks.correction import CONVENTION_NAMES, CORRECTIONS, FACES68_MINUS_DLIB
from ..landmarks.descent import to_convention
from ..landmarks.points import IBUG68_MIRROR, POINTS

__all__ = ["CONVENTION", "CONVENTIONS", "FACES68_FROM_IBUG", "FACES68_MINUS_DLIB", "MEASURED_OFFSETS", "APPLIED", "to_convention", "eye_frame", "to_eye_frame", "from_eye_frame",
           "symmetrise", "to_model_convention", "measure"]

COMMAND = "python -m core.training.convention"

#: The name of the convention the shipped landmarks follow (recorded in weights' metadata).
CONVENTION = "ibug68-300w"

#: Outer eye corners of the subject's right (image left) and left eye, iBUG 0-based.
RIGHT_OUTER, LEFT_OUTER = 36, 45


def eye_frame(points68):
    """(..., 68, 2) image px -> unit eye axis u (..., 2), its normal v (..., 2) (pointing
    down the face) and the outer-eye-corner distance d (...,) px."""
    p = np.asarray(points68, np.float64)
    axis = p[..., LEFT_OUTER, :] - p[..., RIGHT_OUTER, :]
    d = np.linalg.norm(axis, axis=-1)
    u = axis / d[..., None]
    v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    return u, v, d


def to_eye_frame(delta, points68):
    """Displacements (..., K, 2) image px of faces with points (..., 68, 2) -> (..., K, 2)
    in eye-distance units of the eye frame (x along the eye axis, y down the face)."""
    u, v, d = eye_frame(points68)
    delta = np.asarray(delta, np.float64)
    return np.stack([(delta * u[..., None, :]).sum(-1),
                     (delta * v[..., None, :]).sum(-1)], axis=-1) / d[..., None, None]


def from_eye_frame(offsets, points68):
    """Offsets (K, 2) or (..., K, 2) eye-frame units -> image px displacements (..., K, 2)
    for faces with points (..., 68, 2)."""
    u, v, d = eye_frame(points68)
    o = np.asarray(offsets, np.float64)
    return d[..., None, None] * (o[..., :1] * u[..., None, :] + o[..., 1:] * v[..., None, :])


def symmetrise(offsets, mirror=IBUG68_MIRROR):
    """(68, 2) eye-frame offsets -> their mirror-symmetric part: each point's offset and its
    mirror partner's with x negated, averaged (NaN where either is NaN)."""
    o = np.asarray(offsets, np.float64)
    m = o[list(mirror)] * [-1.0, 1.0]
    return (o + m) / 2


#: faces68's annotation (with FACES68_OFFSET added) minus the iBUG convention as measured, per
#: iBUG point (68, 2) in iBUG order, eye-frame units: the mean of the two references' offsets (the
#: pipeline's own points and dlib's), made symmetric (``symmetrise``), each component kept
#: only where it is at least twice its standard error; the jaw line (0..16) is zero: only
#: dlib gives it, on 18 faces whose jaw conventions differ (AFLW2000-3D's is the 3D model's
#: contour), and its standard error (2-5%) is as large as the offsets.  From the run of
#: ``MEASURED``.
MEASURED_OFFSETS = np.array([
    (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000),
    (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000),
    (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000),
    (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000), (+0.0000, +0.0000),
    (+0.0000, +0.0000), (-0.0292, -0.0398), (-0.0155, -0.0281), (-0.0142, -0.0232),
    (-0.0208, -0.0194), (-0.0344, -0.0299), (+0.0344, -0.0299), (+0.0208, -0.0194),
    (+0.0142, -0.0232), (+0.0155, -0.0281), (+0.0292, -0.0398), (+0.0000, +0.0287),
    (+0.0000, +0.0463), (+0.0000, +0.0527), (+0.0000, +0.0360), (+0.0170, +0.0277),
    (+0.0000, +0.0232), (+0.0000, +0.0196), (+0.0000, +0.0232), (-0.0170, +0.0277),
    (-0.0235, -0.0125), (-0.0182, +0.0000), (-0.0121, +0.0000), (-0.0080, +0.0000),
    (-0.0085, +0.0000), (-0.0143, +0.0000), (+0.0080, +0.0000), (+0.0121, +0.0000),
    (+0.0182, +0.0000), (+0.0235, -0.0125), (+0.0143, +0.0000), (+0.0085, +0.0000),
    (+0.0000, +0.0188), (+0.0000, +0.0247), (+0.0105, +0.0164), (+0.0000, +0.0139),
    (-0.0105, +0.0164), (+0.0000, +0.0247), (+0.0000, +0.0188), (-0.0107, +0.0142),
    (+0.0000, +0.0222), (+0.0000, +0.0228), (+0.0000, +0.0222), (+0.0107, +0.0142),
    (-0.0085, +0.0130), (+0.0000, +0.0221), (+0.0000, +0.0170), (+0.0000, +0.0221),
    (+0.0085, +0.0130), (+0.0000, +0.0099), (+0.0000, +0.0080), (+0.0000, +0.0099)])

#: The points whose measured offset is applied (``FACES68_FROM_IBUG``): the inner eye corners
#: only, the issue's point (both references agree there: 0.86% and 0.73% of the eye distance
#: further out).  The whole table was tried on faces the measurement did not use (the four
#: hand-annotated smoke faces, six renders of the james scan whose landmarks are exact) and
#: did not pay for the six corners and the nose tip (six-corner NME 0.0486 -> 0.0513 and
#: 0.0329 -> 0.0334, nose tip 6.4 -> 8.2 and 1.5 -> 3.7 px; the 51 points' NME did improve,
#: 0.0498 -> 0.0489 and 0.0487 -> 0.0468); moving the outer corners in (2.4%) made them
#: worse on both (0.0513, 0.0363); the inner corners alone: 0.0483 and 0.0316.
APPLIED = (39, 42)

#: The offsets applied (68, 2): MEASURED_OFFSETS at APPLIED, zero elsewhere.
FACES68_FROM_IBUG = np.zeros((68, 2))
FACES68_FROM_IBUG[list(APPLIED)] = MEASURED_OFFSETS[list(APPLIED)]

#: The measurement the table above comes from.
MEASURED = {
    "command": COMMAND + " --every 5",
    "faces": {"faces68 validation people (every 5th)": 118, "dlib_examples": 43, "aflw2000": 16,
              "menpo": 4, "lfpw": 1},
    "pooled iBUG faces": {"pipeline reference": 61, "dlib reference (not the dlib-made set)": 18},
    "references": "the shipped pipeline (version-2 descent, faces68's convention) and dlib 20.0 "
                  "(face_recognition_models' 68-point predictor)",
    "standard error": "0.3-0.6% of the eye distance per component (inner points)",
    "applied": "the inner eye corners (iBUG 39, 42) only; the whole measured table is "
               "MEASURED_OFFSETS (see APPLIED for why)",
}


#: The conventions training can move faces68's annotation to, by name (the name a trainer
#: records in its weights' metadata): name -> offsets (68, 2), faces68 (with FACES68_OFFSET)
#: minus that convention, eye-frame units.  "ibug68-300w" (``CONVENTION``): what the shipped
#: weights learned; "ibug68-dlib": dlib's points on faces68's fit people
#: (``core.landmarks.correction.FACES68_MINUS_DLIB``; the jaw line too); "ibug68-dlib-seven",
#: "-corners", "-inner": that table at the points of ``core.landmarks.correction.CORRECTIONS``
#: and ``FACES68_FROM_IBUG`` elsewhere, what the run-time correction of that name gives.
CONVENTIONS = {CONVENTION: FACES68_FROM_IBUG, "ibug68-dlib": FACES68_MINUS_DLIB}
for _name, _points in CORRECTIONS.items():
    if _points:
        CONVENTIONS[CONVENTION_NAMES[_name]] = FACES68_FROM_IBUG.copy()
        CONVENTIONS[CONVENTION_NAMES[_name]][list(_points)] = FACES68_MINUS_DLIB[list(_points)]


def to_model_convention(points68, offsets=None):
    """faces68 points (..., 68, 2) image px -> the same faces' points in the model's (iBUG)
    convention: each point moved by minus its offset (``FACES68_FROM_IBUG``, eye-frame units;
    or ``offsets`` (68, 2), or the name of one of ``CONVENTIONS``) in the face's own eye
    frame.  Any similarity transform of the input commutes with this."""
    if isinstance(offsets, str):
        offsets = CONVENTIONS[offsets]
    offsets = FACES68_FROM_IBUG if offsets is None else np.asarray(offsets, np.float64)
    p = np.asarray(points68, np.float64)
    return p - from_eye_frame(offsets, p)


# --- the measurement -------------------------------------------------------------------------

def aflw2000_68(root=None):
    """AFLW2000-3D's smoke faces with their 68 ``pt3d_68`` points (x, y): FaceRecords."""
    from scipy.io import loadmat
    from .datasets import FaceRecord, data_dir
    from ..landmarks.points import from_ibug68
    out = []
    for mat in sorted((Path(root or data_dir()) / "smoke" / "prnet_aflw2000").glob("*.mat")):
        p = loadmat(mat)["pt3d_68"][:2].T.astype(np.float64)
        out.append(FaceRecord(mat.with_suffix(".jpg"), from_ibug68(p), p, mat.stem, "aflw2000"))
    return out


def ibug_sets():
    """The iBUG-convention smoke faces with 68 points: FaceRecords (source names the set)."""
    from .datasets import smoke_faces
    return [r for r in smoke_faces() if r.points68 is not None] + aflw2000_68()


def reference_points(records, use_dlib=True, log=None):
    """Per record: the annotation (68, 2), the pipeline's 51 inner points (51, 2) in POINTS
    order and dlib's 68 (68, 2) (NaN without dlib), all original px."""
    from ..detection.crop import crop_square
    from ..detection.detection import crop_face, detect_faces
    from ..io.images import read_image
    from ..landmarks.locating import CornerConfig, load_corner_models, locate_in_image
    from .corner_data import reference_square
    from .face_boxes import matching_detection
    models = load_corner_models()
    dl = None
    if use_dlib:
        try:
            dl = load_dlib()
        except ImportError:
            dl = None
    ann, ours, theirs = [], [], []
    t = time.time()
    for k, rec in enumerate(records):
        truth = np.asarray(rec.points68, np.float64)
        image = read_image(rec.image)
        six = truth[[36, 39, 42, 45, 48, 54]]
        det = matching_detection(detect_faces(image), six)
        crop = crop_face(image, det) if det is not None else crop_square(image, *reference_square(six))
        again, found = locate_in_image(image, crop, CornerConfig(), models)
        ann.append(truth)
        ours.append(again.to_original(found.descent.positions))
        if dl is not None:
            theirs.append(_dlib68(dl, image, truth))
        else:
            theirs.append(np.full((68, 2), np.nan))
        if log and (k + 1) % 100 == 0:
            log(f"  {k + 1}/{len(records)} ({time.time() - t:.0f} s)")
    return np.array(ann), np.array(ours), np.array(theirs)


def _dlib68(dl, image, truth, found=None):
    """dlib's 68 points (68, 2) original px on its detector's box nearest the annotated face
    (upsampled once); without one, a box from the annotation (as bench/corners.py does).
    ``found``: a list that receives whether dlib's detector found the face."""
    from .corner_data import reference_square
    dlib, detector, predictor = dl
    centre = truth[[36, 39, 42, 45, 48, 54]].mean(axis=0)
    dets = [b for b in detector(image, 1)
            if b.left() <= centre[0] <= b.right() and b.top() <= centre[1] <= b.bottom()]
    if found is not None:
        found.append(bool(dets))
    if dets:
        box = min(dets, key=lambda b: (b.center().x - centre[0]) ** 2 + (b.center().y - centre[1]) ** 2)
    else:
        c, side = reference_square(truth[[36, 39, 42, 45, 48, 54]])
        side = side / 2.4 * 2.0
        c = centre + [0, 0.2 * side / 2.0]
        box = dlib.rectangle(int(c[0] - side / 2), int(c[1] - side / 2),
                             int(c[0] + side / 2), int(c[1] + side / 2))
    shape = predictor(image, box)
    return np.array([[shape.part(i).x, shape.part(i).y] for i in range(68)], float)


#: A face whose reference misses by more than this (median over the points, eye-distance
#: units) is left out of the means: a failed detection, not a convention.
FAILED = 0.10


def face_residuals(ann, ref, idx):
    """(annotation - reference) at iBUG points ``idx`` in eye-frame units (m, K, 2), for the
    faces where the reference is finite and did not fail (``FAILED``)."""
    r = to_eye_frame(ann[:, idx] - ref, ann)
    return r[kept_faces(r)]


def residuals(ann, ref, idx):
    """Mean and standard error of (annotation - reference) at iBUG points ``idx`` in eye-frame
    units: ref (n, len(idx), 2) at those points; returns ((K, 2), (K, 2))."""
    r = face_residuals(ann, ref, idx)
    return r.mean(axis=0), r.std(axis=0) / np.sqrt(max(len(r), 1))


def collect(every=2, use_dlib=True, which=("faces68", "ibug"), raw_dir=None, log=print):
    """The annotation and both references per set ({name: (ann, ours, theirs)}, original
    px; faces68's annotation with FACES68_OFFSET added); saved per set to ``raw_dir``."""
    from .corner_data import FACES68_OFFSET
    from .datasets import faces68, person_split
    sets = {}
    if "faces68" in which:
        _, val = person_split(faces68())
        sets["faces68"] = val[::every]
    if "ibug" in which:
        for r in ibug_sets():
            sets.setdefault(r.source, []).append(r)
    out = {}
    for name, records in sets.items():
        log(f"{name}: {len(records)} faces")
        ann, ours, theirs = reference_points(records, use_dlib, log)
        if name == "faces68":
            ann = ann + FACES68_OFFSET
        out[name] = (ann, ours, theirs)
        if raw_dir:
            Path(raw_dir).mkdir(parents=True, exist_ok=True)
            np.savez(Path(raw_dir) / f"{name}.npz", ann=ann, ours=ours, theirs=theirs)
    return out


def load_raw(raw_dir):
    """What ``collect`` saved: {name: (ann, ours, theirs)}."""
    out = {}
    for f in sorted(Path(raw_dir).glob("*.npz")):
        with np.load(f) as d:
            out[f.stem] = (d["ann"], d["ours"], d["theirs"])
    return out


def measure(raw):
    """Per-point residual means (68, 2) per set and reference, and faces68's offsets from the
    iBUG sets (pooled, the dlib-made set excluded for the dlib reference); a dict.  ``raw``:
    what ``collect`` returns."""
    out = {"sets": {}, "counts": {}}
    pooled = {"ours": [], "dlib": []}
    for name, (ann, ours, theirs) in raw.items():
        out["counts"][name] = len(ann)
        res = {}
        for ref, pts, idx in (("ours", ours, list(POINTS)), ("dlib", theirs, list(range(68)))):
            m, se = residuals(ann, pts, idx)
            full = np.full((68, 2), np.nan)
            full_se = np.full((68, 2), np.nan)
            full[idx], full_se[idx] = m, se
            res[ref] = (full, full_se)
            if name != "faces68":
                if ref == "dlib" and name == "dlib_examples":
                    continue
                r = face_residuals(ann, pts, idx)
                big = np.full((len(r), 68, 2), np.nan)
                big[:, idx] = r
                pooled[ref].append(big)
        out["sets"][name] = res
    out["offsets"] = {}
    for ref in ("ours", "dlib"):
        if not pooled[ref]:
            continue
        ib = np.concatenate(pooled[ref])
        if not len(ib):
            continue
        f68 = out["sets"]["faces68"][ref][0]
        out["offsets"][ref] = f68 - ib.mean(axis=0)
        out["offsets"][ref + "_se"] = np.hypot(out["sets"]["faces68"][ref][1],
                                               ib.std(axis=0) / np.sqrt(len(ib)))
        out["counts"]["ibug_" + ref] = len(ib)
    return out


# --- against dlib on the fit people (session 21) ----------------------------------------------

def load_dlib():
    """(dlib, its frontal face detector, its 68-point shape predictor): the benchmark-only
    dependency (``pip install dlib-bin face-recognition-models``); ImportError without it."""
    import dlib
    import face_recognition_models as frm
    return (dlib, dlib.get_frontal_face_detector(),
            dlib.shape_predictor(frm.pose_predictor_model_location()))


def dlib_points(records, dl=None, log=None):
    """Per record: the annotation (68, 2) and dlib's 68 points (68, 2), original px, and
    whether dlib's own detector found the face (n,) bool (where not, its box came from the
    annotation)."""
    from ..io.images import read_image
    dl = dl or load_dlib()
    ann, theirs, found = [], [], []
    t = time.time()
    for k, rec in enumerate(records):
        truth = np.asarray(rec.points68, np.float64)
        ann.append(truth)
        theirs.append(_dlib68(dl, read_image(rec.image), truth, found))
        if log and (k + 1) % 500 == 0:
            log(f"  {k + 1}/{len(records)} ({time.time() - t:.0f} s)")
    return np.array(ann), np.array(theirs), np.array(found, bool)


def kept_faces(residual):
    """(n, 68, 2) eye-frame residuals -> (n,) bool: finite, and the median point within
    ``FAILED`` (a failed prediction, not a convention)."""
    ok = np.isfinite(residual).all(axis=(1, 2))
    med = np.full(len(residual), np.inf)
    med[ok] = np.median(np.linalg.norm(residual[ok], axis=-1), axis=1)
    return ok & (med < FAILED)


def person_bootstrap(residual, persons, rounds=2000, seed=0):
    """Mirror-symmetric mean (68, 2) of per-face residuals (n, 68, 2) and its standard error
    (68, 2) by resampling whole people (``persons`` (n,) names; a person's frames are near
    duplicates, so faces are not independent), ``rounds`` resamples, seeded."""
    persons = np.asarray(persons)
    names, inverse = np.unique(persons, return_inverse=True)
    sums = np.zeros((len(names), 68, 2))
    np.add.at(sums, inverse, residual)
    counts = np.bincount(inverse, minlength=len(names)).astype(np.float64)
    rng = np.random.default_rng(seed)
    boot = np.empty((rounds, 68, 2))
    for b in range(rounds):
        w = np.bincount(rng.integers(0, len(names), len(names)), minlength=len(names))
        boot[b] = symmetrise((w[:, None, None] * sums).sum(0) / (w * counts).sum())
    return symmetrise(residual.mean(axis=0)), boot.std(axis=0, ddof=1)


def against_dlib(every=1, raw=None, log=print):
    """faces68's annotation (``FACES68_OFFSET`` added, as training takes it) minus dlib's
    points on faces68's fit people (``core.training.cnn.fit_records``: the training people less
    the calibration people; every ``every``-th face), and dlib's points minus the human
    annotation of the smoke sets AFLW2000-3D (``pt3d_68``), menpo and LFPW (not the
    dlib-made set); per face in eye-frame units.  Returns {set: (residual (n, 68, 2), persons
    (n,), found (n,))}; saved to ``raw`` (an .npz) when given, read from it when it exists."""
    from .corner_data import FACES68_OFFSET
    from .cnn import fit_records
    from .datasets import smoke_faces
    if raw and Path(raw).is_file():
        with np.load(raw) as d:
            return {k[:-9]: (d[k], d[k[:-9] + "/persons"], d[k[:-9] + "/found"])
                    for k in d.files if k.endswith("/residual")}
    dl = load_dlib()
    sets = {"faces68 fit people": fit_records()[::every]}
    for r in smoke_faces() + aflw2000_68():
        if r.points68 is not None and r.source in ("menpo", "lfpw", "aflw2000"):
            sets.setdefault(r.source, []).append(r)
    out = {}
    for name, records in sets.items():
        log(f"{name}: {len(records)} faces")
        ann, theirs, found = dlib_points(records, dl, log)
        if name.startswith("faces68"):
            res = to_eye_frame(ann + FACES68_OFFSET - theirs, ann)
        else:
            res = to_eye_frame(theirs - ann, ann)
        out[name] = (res, np.array([r.person for r in records]), found)
    if raw:
        np.savez(raw, **{f"{k}/{w}": v for k, (a, b, c) in out.items()
                         for w, v in (("residual", a), ("persons", b), ("found", c))})
    return out


def print_against_dlib(sets, log=print):
    """The tables of ``against_dlib``'s sets: faces68 minus dlib per point (mirror-symmetric,
    person-bootstrap se) beside ``MEASURED_OFFSETS``, and dlib minus each smoke set."""
    res, persons, found = sets["faces68 fit people"]
    keep = kept_faces(res) & found
    mean, se = person_bootstrap(res[keep], persons[keep])
    log(f"faces68 fit people: {len(res)} faces, {len(set(persons))} people; kept {keep.sum()} "
        f"(dlib's detector missed {np.sum(~found)}, failed {np.sum(found & ~kept_faces(res))})")
    smoke = [k for k in sets if not k.startswith("faces68")]
    log("eye-distance units x 100; faces68 + FACES68_OFFSET minus dlib (symmetric, se by "
        "people), MEASURED_OFFSETS (session 9), dlib minus annotation per smoke set (raw "
        "mean, n) and pooled (symmetric, se by faces)")
    pooled = np.concatenate([sets[k][0][kept_faces(sets[k][0])] for k in smoke])
    pm = symmetrise(pooled.mean(axis=0))
    pse = pooled.std(axis=0, ddof=1) / np.sqrt(len(pooled))
    head = "".join(f" {k[:8]:>8s}({kept_faces(sets[k][0]).sum():2d})      " for k in smoke)
    log(f"  pt  {'faces68-dlib':>13s} {'(se)':>11s}  {'session 9':>13s} |{head} {'pooled':>13s} {'(se)':>11s}")
    for i in range(17, 68):
        cells = "".join(
            f" {100 * m[0]:+6.2f} {100 * m[1]:+6.2f}  "
            for m in (np.nanmean(sets[k][0][kept_faces(sets[k][0])][:, i], axis=0)
                      for k in smoke))
        log(f"  {i:2d}  {100 * mean[i, 0]:+6.2f} {100 * mean[i, 1]:+6.2f} "
            f"({100 * se[i, 0]:4.2f} {100 * se[i, 1]:4.2f})  "
            f"{100 * MEASURED_OFFSETS[i, 0]:+6.2f} {100 * MEASURED_OFFSETS[i, 1]:+6.2f} |{cells}"
            f" {100 * pm[i, 0]:+6.2f} {100 * pm[i, 1]:+6.2f} ({100 * pse[i, 0]:4.2f} "
            f"{100 * pse[i, 1]:4.2f})")
    return mean, se


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=2, help="every n-th faces68 validation face")
    ap.add_argument("--no-dlib", action="store_true")
    ap.add_argument("--out", default="/tmp/likeness_convention.npz")
    ap.add_argument("--sets", default="faces68,ibug", help="faces68, ibug (the smoke sets)")
    ap.add_argument("--raw", default="/tmp/likeness_convention_raw",
                    help="folder of the per-set predictions (made, or read with --measure-only)")
    ap.add_argument("--measure-only", action="store_true",
                    help="only combine the per-set predictions already in --raw")
    ap.add_argument("--against-dlib", action="store_true",
                    help="faces68's fit people against dlib's points, and dlib against the "
                         "smoke sets' annotation (its own table; --every, --raw FILE.npz)")
    args = ap.parse_args(argv)
    if args.against_dlib:
        raw = args.raw if args.raw.endswith(".npz") else None
        print_against_dlib(against_dlib(args.every, raw, lambda s: print(s, flush=True)),
                           lambda s: print(s, flush=True))
        return
    if not args.measure_only:
        collect(args.every, not args.no_dlib, args.sets.split(","), args.raw,
                lambda s: print(s, flush=True))
        if args.sets != "faces68,ibug":
            return
    res = measure(load_raw(args.raw))
    flat = {}
    for name, refs in res["sets"].items():
        for ref, (m, se) in refs.items():
            flat[f"{name}/{ref}"] = m
            flat[f"{name}/{ref}_se"] = se
    for k, v in res["offsets"].items():
        flat[f"offset/{k}"] = v
    np.savez(args.out, **flat, counts=json.dumps(res["counts"]))
    print(json.dumps(res["counts"]))
    for ref in ("ours", "dlib"):
        if ref not in res["offsets"]:
            continue
        o, se = res["offsets"][ref], res["offsets"][ref + "_se"]
        s = symmetrise(o)
        print(f"\nfaces68 minus iBUG, reference {ref} (eye-distance units x100): "
              "point  dx  dy  (se)  symmetric dx dy")
        for i in range(68):
            if np.isfinite(o[i]).all():
                print(f"  {i:2d} {100 * o[i, 0]:6.2f} {100 * o[i, 1]:6.2f}  "
                      f"({100 * se[i, 0]:4.2f} {100 * se[i, 1]:4.2f})  "
                      f"{100 * s[i, 0]:6.2f} {100 * s[i, 1]:6.2f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
