"""Which model vertex each found point means: ``python -m core.training.point_vertices``.

The fit (``core.fitting.map_fit.fit_landmarks``) puts each of the 51 inner points on one
model vertex.  The model's own list (``MorphableModel.landmarks68``) places the iBUG 68
points as the ICT model's authors did; the corner stages and the descent learned faces68's
annotation in the model's convention (``core.training.convention.to_model_convention`` of
``points68 + FACES68_OFFSET``), which puts some points elsewhere on the face (the nose tip
lower, among others).  This module measures, per point, the vertex whose image position
those points follow on average, and writes the table the pipeline reads
(``core/weights/point_vertices.json``, ``core.landmarks.vertices``).

The estimate, one round: fit every face (``core.pipeline.INNER_FIT``: the 51 points on the
current vertices, the outline on the face's visible edge) and take each point's image
residual r (px); move it onto the fitted surface in the tangent plane at the point's vertex
(``surface_shift``: the 3D displacement d, cm, model coordinates, perpendicular to the
vertex normal, whose projection is r; parallel to the image where that plane is seen nearly
edge-on);
carry d to the mean face at the same vertex (the shapes share the model's frame); take a
trimmed mean over the faces (``robust_mean``), make it mirror-symmetric (the mesh is), and
pick the face-region vertex nearest to the vertex's mean-face position plus that shift
(``nearest_vertices``).  The next round refits on the new vertices; the part of an offset
the fit absorbed (identity, expression or pose explaining it) shows again in the next
round's residuals, so the rounds add up to the whole offset until the vertices settle.
``leave_one_out`` measures that absorption directly.

Two sources of points (``--source``): the annotation of faces68's fit people (the
convention the networks learned; default) or the pipeline's own automatic points on the
calibration people (the networks' output, collected once into ``--cache``).  Vertex ids are
0-based ICT Face Model Light vertices; shifts in the json are mm in the mean face's
coordinates (x to the subject's left, y up, z towards the viewer).
"""

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..landmarks.points import IBUG68_MIRROR, POINTS

__all__ = ["COMMAND", "FORMAT", "FORMAT_VERSION", "CONVENTION", "surface_shift",
           "face_shifts", "robust_mean", "mirror_vertices", "symmetrise_shift",
           "nearest_vertices", "estimate", "leave_one_out", "annotation_points",
           "automatic_points", "table_json", "write_table"]

COMMAND = "python -m core.training.point_vertices"
FORMAT, FORMAT_VERSION = "point_vertices", 1
#: The convention the table maps from: the points the shipped networks find.
CONVENTION = ("faces68 annotation in the model's convention (ibug68-300w; "
              "core.training.convention.to_model_convention of points68 + FACES68_OFFSET)")
#: Where the table goes.
OUT = Path(__file__).resolve().parent.parent / "weights" / "point_vertices.json"

#: A point whose vertex normal faces the camera less than this (|cos|) is moved parallel to
#: the image plane instead of in its tangent plane, which is then seen nearly edge-on (the
#: lids' and inner lips' margins face up or down).
MIN_FACING = 0.5
#: A point moves to another vertex only when that one lies this much nearer (cm) to its
#: target than its current vertex (the face mesh's vertices lie 1-2.6 mm apart there).
KEEP = 0.05
#: The points ``--loo`` leaves out one at a time (positions in POINTS: the seven named).
LOO_POINTS = tuple(range(7))
#: The share of faces left out at each end of each component's distribution (trimmed mean).
TRIM = 0.1


def surface_shift(fit, points, vertex_ids, model, min_facing=MIN_FACING):
    """Per point the 3D displacement (n, 3) cm, model coordinates, that moves its vertex on
    the fitted face (identity and expression of ``fit``, a ``LandmarkFit``) so that its
    projection moves by the image residual ``points - projected`` (px): within the vertex's
    tangent plane where its normal faces the camera by at least ``min_facing`` (|cos|),
    else (a lid's or an inner lip's margin, seen edge-on) parallel to the image plane."""
    from ..texture.rendering import vertex_normals
    X = _shape(fit, model)
    ids = np.asarray(vertex_ids, np.int64)
    normals = _normals_at(X, ids, model, vertex_normals)
    R, s = fit.pose.rotation, fit.pose.scale
    A = s * np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]) @ R            # model cm -> image px
    r = np.asarray(points, np.float64) - fit.pose.project(X[ids])
    out = np.empty((len(ids), 3))
    for k, n in enumerate(normals):
        plane = n if abs((R @ n)[2]) >= min_facing else R[2]
        out[k] = np.linalg.solve(np.vstack([A, plane]), np.r_[r[k], 0.0])
    return out


def _normals_at(X, ids, model, vertex_normals):
    """Unit vertex normals (n, 3) of the face mesh at ``ids`` (the face region's triangles:
    the eyeballs and lashes beside a lid corner do not tilt it)."""
    return vertex_normals(X, model.region_triangles("face"))[ids]


def face_shifts(points, outlines, vertex_ids, model, config, log=None):
    """``surface_shift`` of every face: points (F, 51, 2) px in POINTS order, outlines
    (F, 17, 2) px or None, fitted with ``config`` on ``vertex_ids`` (51,) -> (F, 51, 3) cm."""
    from ..fitting import fit_landmarks
    out = np.full((len(points), len(vertex_ids), 3), np.nan)
    t = time.time()
    for f, q in enumerate(points):
        outline = None if outlines is None else outlines[f]
        fit = fit_landmarks(q, vertex_ids, model, config, outline=outline)
        out[f] = surface_shift(fit, q, vertex_ids, model)
        if log and (f + 1) % 200 == 0:
            log(f"  {f + 1}/{len(points)} faces ({time.time() - t:.0f} s)")
    return out


def robust_mean(shifts, trim=TRIM):
    """Per point the trimmed mean (K, 3) of shifts (F, K, 3) over the faces (each component
    without its ``trim`` share at each end; NaN faces left out), its standard error (K, 3)
    (the trimmed values' spread over the root of their count) and the counts (K,)."""
    s = np.asarray(shifts, np.float64)
    mean = np.full(s.shape[1:], np.nan)
    se = np.full(s.shape[1:], np.nan)
    counts = np.zeros(s.shape[1], int)
    for k in range(s.shape[1]):
        ok = np.isfinite(s[:, k]).all(axis=1)
        counts[k] = ok.sum()
        if not counts[k]:
            continue
        v = np.sort(s[ok, k], axis=0)
        cut = int(trim * len(v))
        kept = v[cut:len(v) - cut] if len(v) - 2 * cut > 0 else v
        mean[k] = kept.mean(axis=0)
        se[k] = kept.std(axis=0) / np.sqrt(len(kept))
    return mean, se, counts


def mirror_vertices(model, region="face"):
    """Each vertex's mirror partner (N,) int64 (the vertex nearest its x-mirrored position,
    within ``region``; -1 outside it): the ICT mesh is mirror-symmetric."""
    from scipy.spatial import cKDTree
    lo, hi = model.regions[region]
    X = model.mean[lo:hi].astype(np.float64)
    out = np.full(len(model.mean), -1, np.int64)
    out[lo:hi] = lo + cKDTree(X).query(X * [-1.0, 1.0, 1.0])[1]
    return out


def symmetrise_shift(shift, points=POINTS):
    """Shifts (K, 3) cm of the points ``points`` (iBUG indices) -> their mirror-symmetric
    part: each point's shift and its mirror partner's with x negated, averaged."""
    s = np.asarray(shift, np.float64)
    partner = [list(points).index(IBUG68_MIRROR[i]) for i in points]
    return (s + s[partner] * [-1.0, 1.0, 1.0]) / 2


def nearest_vertices(targets, model, current=None, region="face", keep=None):
    """The vertex (K,) int64 of the mean face's ``region`` nearest to each target (K, 3) cm;
    with ``current`` (K,) ids, a point keeps its vertex unless another lies nearer its
    target by more than ``keep`` cm (default ``KEEP``; coincident seam vertices and shifts
    below the mesh's spacing do not move it), and where its target is NaN."""
    from scipy.spatial import cKDTree
    lo, hi = model.regions[region]
    X = model.mean.astype(np.float64)
    targets = np.asarray(targets, np.float64)
    finite = np.isfinite(targets).all(axis=1)
    out = np.full(len(targets), -1, np.int64)
    out[finite] = lo + cKDTree(X[lo:hi]).query(targets[finite])[1]
    if current is None:
        return out
    current = np.asarray(current, np.int64)
    keep = KEEP if keep is None else keep
    gain = np.full(len(targets), -np.inf)
    gain[finite] = (np.linalg.norm(targets[finite] - X[current[finite]], axis=1)
                    - np.linalg.norm(targets[finite] - X[out[finite]], axis=1))
    return np.where(gain > keep, out, current)


def estimate(points, outlines, model, config, rounds=4, start=None, log=print):
    """The rounds of the estimate (module docstring): points (F, 51, 2), outlines (F, 17, 2)
    or None, px; ``start`` (51,) vertex ids (default the model's list).  Returns a list of
    rounds, each {"vertices": the ids fitted on, "shift": trimmed mean (51, 3) cm, "se",
    "counts", "next": the ids picked}; stops early when the ids no longer change."""
    ids = np.asarray(model.landmarks68[list(POINTS)] if start is None else start, np.int64)
    out = []
    for k in range(rounds):
        shifts = face_shifts(points, outlines, ids, model, config, log)
        mean, se, counts = robust_mean(shifts)
        sym = symmetrise_shift(mean)
        new = nearest_vertices(model.mean[ids].astype(np.float64) + sym, model, ids)
        out.append({"vertices": ids, "shift": mean, "symmetric": sym, "se": se,
                    "counts": counts, "next": new})
        moved = int((new != ids).sum())
        if log:
            log(f"round {k + 1}: mean |shift| {10 * np.linalg.norm(sym, axis=1).mean():.2f} mm, "
                f"{moved} of {len(ids)} points change vertex")
        if not moved:
            break
        ids = new
    return out


def leave_one_out(points, outlines, vertex_ids, model, config, which):
    """How much of a point's offset the fit absorbs: for each point ``which`` (positions in
    POINTS order), per face, the image residual (px) of that point with it in the fit and
    when the fit is made without it (its vertex then projected from the others' fit).
    Returns (in_fit (F, W, 2), left_out (F, W, 2)) px."""
    from ..fitting import fit_landmarks
    ids = np.asarray(vertex_ids, np.int64)
    which = list(which)
    inside = np.zeros((len(points), len(which), 2))
    outside = np.zeros_like(inside)
    for f, q in enumerate(points):
        outline = None if outlines is None else outlines[f]
        full = fit_landmarks(q, ids, model, config, outline=outline)
        X = _shape(full, model)
        inside[f] = q[which] - full.pose.project(X[ids[which]])
        for w, j in enumerate(which):
            keep = np.arange(len(ids)) != j
            fit = fit_landmarks(q[keep], ids[keep], model, config, outline=outline)
            outside[f, w] = q[j] - fit.pose.project(_shape(fit, model)[ids[[j]]])[0]
    return inside, outside


def _shape(fit, model):
    c = np.asarray(fit.identity, np.float64)
    return model.shape(np.r_[c, np.zeros(model.n_identity - len(c))],
                       np.asarray(fit.expression, np.float64)).astype(np.float64)


# --- the points -----------------------------------------------------------------------------

def annotation_points(records, convention=None):
    """faces68 records -> (points (F, 51, 2), outlines (F, 17, 2)) px in the model's
    convention, as the networks were trained on them (or in ``convention``, a name of
    ``core.training.convention.CONVENTIONS``)."""
    from .convention import to_model_convention
    from .corner_data import FACES68_OFFSET
    p = np.array([to_model_convention(np.asarray(r.points68, np.float64) + FACES68_OFFSET,
                                      convention)
                  for r in records])
    return p[:, list(POINTS)], p[:, :17]


def automatic_points(records, cache, log=print):
    """The shipped pipeline's automatic inner (F, 51, 2) and outline (F, 17, 2) points, px,
    on ``records`` (our detector's crop, the annotation's ``reference_square`` where it
    misses), as ``core.landmarks.locating.locate_in_image`` finds them with the default
    ``CornerConfig``; read from / saved to ``cache`` (an npz)."""
    cache = Path(cache)
    if cache.is_file():
        with np.load(cache) as d:
            if len(d["inner"]) == len(records):
                return d["inner"], d["outline"]
    from ..detection.crop import crop_square
    from ..detection.detection import crop_face, detect_faces
    from ..io.images import read_image
    from ..landmarks.locating import CornerConfig, load_corner_models, locate_in_image
    from .corner_data import reference_square
    from .face_boxes import matching_detection
    models, inner, outline = load_corner_models(), [], []
    t = time.time()
    for k, rec in enumerate(records):
        image = read_image(rec.image)
        six = np.asarray(rec.points68, np.float64)[[36, 39, 42, 45, 48, 54]]
        det = matching_detection(detect_faces(image), six)
        crop = (crop_face(image, det) if det is not None
                else crop_square(image, *reference_square(six)))
        again, found = locate_in_image(image, crop, CornerConfig(), models)
        inner.append(again.to_original(found.descent.positions))
        outline.append(again.to_original(found.descent.outline))
        if log and (k + 1) % 50 == 0:
            log(f"  automatic points {k + 1}/{len(records)} ({time.time() - t:.0f} s)")
    inner, outline = np.array(inner), np.array(outline)
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(cache, inner=inner, outline=outline)
    return inner, outline


# --- the table ------------------------------------------------------------------------------

def table_json(model, rounds, data, command, absorption=None, convention=CONVENTION):
    """The shipped table as a JSON-ready dict: the chosen vertices (51, POINTS order), the
    model's own, and per point what moved (mm in the mean face's coordinates); ``convention``
    the convention the table maps from (recorded)."""
    from ..landmarks.points import NAMES, IBUG68
    last = rounds[-1]
    chosen = [int(v) for v in last["next"]]
    own = [int(v) for v in model.landmarks68[list(POINTS)]]
    X = model.mean.astype(np.float64)
    named = {i: n for n, i in IBUG68.items()}
    per_point = []
    for k, i in enumerate(POINTS):
        moved = 10 * (X[chosen[k]] - X[own[k]])
        row = {"ibug": int(i), "name": named.get(i, ""), "model_vertex": own[k],
               "vertex": chosen[k], "moved_mm": [round(float(v), 2) for v in moved],
               "moved_mm_length": round(float(np.linalg.norm(moved)), 2),
               "last_round_shift_mm": [round(10 * float(v), 2) for v in last["symmetric"][k]],
               "last_round_se_mm": [round(10 * float(v), 2) for v in last["se"][k]],
               "faces": int(last["counts"][k])}
        if absorption is not None and k in absorption:
            row["leave_one_out"] = absorption[k]
        per_point.append(row)
    body = {"vertices": chosen, "model_vertices": own, "n_vertices": int(len(X))}
    digest = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "convention": convention,
            "points": "core.landmarks.points.POINTS (51 iBUG indices: the seven named, then "
                      "17..67 without them), 0-based ICT Face Model Light vertex ids",
            "data": data, "command": command, **body,
            "rounds": [{"moved": int((r["next"] != r["vertices"]).sum()),
                        "mean_shift_mm": round(10 * float(np.linalg.norm(r["symmetric"], axis=1)
                                                          .mean()), 3)} for r in rounds],
            "per_point": per_point, "sha256": digest}


def write_table(table, path=OUT):
    """Write ``table_json``'s dict to ``path``."""
    Path(path).write_text(json.dumps(table, indent=1) + "\n")
    return Path(path)


def main(argv=None):
    from ..model.morphable_model import load_model
    from ..pipeline import INNER_FIT
    from .datasets import calibration_split
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--source", choices=("annotation", "automatic"), default="annotation",
                    help="faces68 fit people's annotation, or the pipeline's automatic points "
                         "on the calibration people")
    ap.add_argument("--every", type=int, default=4, help="every n-th face")
    ap.add_argument("--rounds", type=int, default=10, help="at most this many rounds (stops when the vertices settle)")
    ap.add_argument("--cache", default="/tmp/likeness_point_vertices_auto.npz",
                    help="the automatic points (made once, then read)")
    ap.add_argument("--loo", type=int, default=8,
                    help="leave-one-out on every n-th face for the seven named points (0: off)")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--convention", default=None, metavar="NAME",
                    help="--source annotation: the annotation moved to this convention of "
                         "core.training.convention.CONVENTIONS (default: the shipped one)")
    args = ap.parse_args(argv)
    fit_people, cal = calibration_split()
    model = load_model()
    if args.source == "annotation":
        records = fit_people[::args.every]
        points, outlines = annotation_points(records, args.convention)
        data = (f"faces68 fit people (the training people of person_split less the calibration "
                f"people), every {args.every}-th face: {len(records)} faces, annotation in the "
                f"{'model' if args.convention is None else args.convention}'s convention "
                "(research use)")
    else:
        records = cal[::args.every]
        points, outlines = automatic_points(records, args.cache)
        data = (f"faces68 calibration people, every {args.every}-th face: {len(records)} faces, "
                "the shipped pipeline's automatic points (research use)")
    print(f"{data}", flush=True)
    eyes = np.linalg.norm(points[:, 3] - points[:, 0], axis=1)     # outer eye corners, px
    rounds = estimate(points, outlines, model, INNER_FIT, args.rounds,
                      log=lambda s: print(s, flush=True))
    absorption = None
    if args.loo:
        absorption = {}
        for label, ids in (("model", rounds[0]["vertices"]), ("measured", rounds[-1]["next"])):
            inside, outside = leave_one_out(points[::args.loo], outlines[::args.loo], ids,
                                            model, INNER_FIT, LOO_POINTS)
            for w, j in enumerate(LOO_POINTS):
                a, b = inside[:, w].mean(0), outside[:, w].mean(0)
                absorption.setdefault(j, {})[label] = {
                    "in_fit_px": [round(float(v), 3) for v in a],
                    "left_out_px": [round(float(v), 3) for v in b],
                    "eyes_px": round(float(np.median(eyes[::args.loo])), 1),
                    "faces": len(inside)}
                print(f"  {label} vertices, point {POINTS[j]:2d}: mean residual in the fit "
                      f"{a.round(2)} px, left out {b.round(2)} px", flush=True)
    command = f"{COMMAND} --source {args.source} --every {args.every} --rounds {args.rounds}" + (
        f" --loo {args.loo}" if args.loo else "") + (
        f" --convention {args.convention}" if args.convention else "")
    convention = CONVENTION if args.convention is None else (
        f"faces68 annotation in the convention {args.convention} "
        "(core.training.convention.CONVENTIONS)")
    table = table_json(model, rounds, data, command, absorption, convention)
    path = write_table(table, args.out)
    for row in table["per_point"]:
        if row["vertex"] != row["model_vertex"]:
            print(f"  iBUG {row['ibug']:2d} {row['name']:16s} {row['model_vertex']:5d} -> "
                  f"{row['vertex']:5d}  moved {row['moved_mm']} mm ({row['moved_mm_length']})")
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
