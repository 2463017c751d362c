"""What the face's outline does to the shape of turned heads, where the truth is known.

    OMP_NUM_THREADS=1 .venv/bin/python bench/outline_yaw.py [--seed 2000] [--per-bin 15]
        [--bins 0,15,25,35,45] [--weights DIR] [--points FILE.npz] [--rows ...]
        [--fit NAME=VALUE ...] [--base "51 + outline"] [--save FILE.npz]

Synthetic faces of the model (``core.training.synthetic_crops.render_face``, its default
config but for ``max_yaw`` 45 degrees: random identity, expressions, pose, light, eyes,
mouth, photo or noise background; face i from ``default_rng([seed, i])``; the trainings use
seed 0, ``bench/corners.py``'s held-out renders 1000), taken in order of i, ``--per-bin``
faces in each bin of the true |yaw| (``--bins``, degrees; a face's pose is read first with
``face_geometry``, the same draws without the pictures, so a face outside a full bin is never
rendered).  Each goes through the pipeline's own points: the detector's crop (the
``reference_square`` of the true points where it misses), the corner stages, descent and
outline network (``locate_in_image``, the shipped weights or ``--weights``), then the point
fit of ``core.pipeline.INNER_FIT`` to the 51 inner points on the model's landmark vertices,
with the outline's 17 as each row says.  The found points are saved (``--points``: found
once, the fits re-run on them).

The rows: "51 points" (the outline off), "51 + outline" (``INNER_FIT``, the default), and the
outline with one group of its points left out (variance 1e8): "no near side", "no chin" (7-9),
"no far side" (the far half of ``core.fitting.outline.FAR_HALVES`` by the sign of the
51-point fit's yaw, the near half the other), and "option" (``INNER_FIT`` with ``--fit``'s
fields).  The shape error of a fit: the median over the face region's vertices of the
distance (mm) from the drawn face after the similarity that best aligns them
(``core.fitting.synthetic.similarity_error_mm``, as ``bench/synthesis.py``); with ``--jaw``
also the jaw's: the mean distance over the outline points' stretches of the face region
(within 4.5 cm of a fixed outline vertex), aligned over the face region.  Printed per bin
of true |yaw| and overall: per row the mean, median and 90th percentile over faces, and the
paired difference from ``--base`` (mean, its standard error, share of faces nearer); faces
whose found inner points are lost (mean error above ``--lost`` of the true outer eye corners'
distance: the detector or the descent on something else) are counted and left out.
Time (2026-12-25, two shared cores): finding the points of 240 faces (``--per-bin 60``) took
4.5-7 minutes, the fits on saved points 17 s for two rows and about 70 s for six with
``--jaw``.  docs/accuracy.md, "Session 19: the outline on turned heads", has its tables.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from settings import literals  # noqa: E402

from core.detection.crop import crop_square  # noqa: E402
from core.detection.detection import crop_face, detect_faces  # noqa: E402
from core.fitting import fit_landmarks  # noqa: E402
from core.fitting.outline import FAR_HALVES, outline_candidates  # noqa: E402
from core.fitting.synthetic import similarity_error_mm  # noqa: E402
from core.landmarks.locating import CornerConfig, load_corner_models, locate_in_image  # noqa: E402
from core.landmarks.points import IBUG68, NAMES, POINTS  # noqa: E402
from core.model.camera import euler_from_rotation  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.pipeline import INNER_FIT  # noqa: E402
from core.training.corner_data import reference_square  # noqa: E402
from core.training.face_boxes import matching_detection  # noqa: E402
from core.training.synthetic_crops import SyntheticCropConfig, face_geometry, render_face  # noqa: E402

#: The outline's groups (indices into its 17 points) for the leave-one-out rows; "near" and
#: "far" by the sign of the 51-point fit's yaw (``FAR_HALVES``).
CHIN = (7, 8, 9)
LEFT_OUT = 1e8
ROWS = ("51 points", "51 + outline", "no near side", "no chin", "no far side", "option")


def find_faces(seed, per_bin, bins, weights=None, max_yaw=45.0, log=print):
    """Per face (``per_bin`` in each bin of true |yaw|): dict of arrays: index i, the true
    (pitch, yaw, roll) degrees, inner (51, 2) and outline (17, 2) found px, whether the
    detector found the face, the seconds it took."""
    from core.fitting.synthesis import colour_model_or_standin
    from core.training.cnn import fit_records
    from core.training.synthetic_crops import background_photos
    model = load_model()
    colour = colour_model_or_standin(model)
    photos = background_photos(fit_records(), seed=seed)
    config = SyntheticCropConfig(max_yaw=max_yaw)
    corner_models = load_corner_models(weights)
    counts = np.zeros(len(bins) - 1, int)
    out = {k: [] for k in ("index", "angles", "inner", "outline", "detected", "seconds")}
    i = 0
    while (counts < per_bin).any():
        _, pose = face_geometry(model, np.random.default_rng([seed, i]), config)
        angles = np.array(euler_from_rotation(pose.rotation))
        b = np.searchsorted(bins, abs(angles[1]), side="right") - 1
        if 0 <= b < len(counts) and counts[b] < per_bin:
            t = time.perf_counter()
            r = render_face(model, colour, np.random.default_rng([seed, i]), config, photos)
            truth = r.points68[[IBUG68[n] for n in NAMES]]         # the six corners first
            det = matching_detection(detect_faces(r.image), truth)
            crop = (crop_face(r.image, det) if det is not None
                    else crop_square(r.image, *reference_square(truth)))
            used, found = locate_in_image(r.image, crop, CornerConfig(), corner_models)
            out["index"].append(i)
            out["angles"].append(angles)
            out["inner"].append(used.to_original(found.descent.positions))
            out["outline"].append(used.to_original(found.descent.outline))
            out["detected"].append(det is not None)
            out["seconds"].append(time.perf_counter() - t)
            counts[b] += 1
            log(f"face {i:4d} yaw {angles[1]:+6.1f} bin {b} ({counts.sum()}/"
                f"{per_bin * len(counts)}) {out['seconds'][-1]:.1f} s")
        i += 1
    return {k: np.array(v) for k, v in out.items()}


def row_configs(option=None):
    """{row: (LandmarkFitConfig, outline group left out or None)} (``ROWS``; "option" with
    ``INNER_FIT`` replaced by the fields ``option`` (a dict) when given)."""
    rows = {"51 points": (replace(INNER_FIT, outline="off"), None),
            "51 + outline": (INNER_FIT, None),
            "no near side": (INNER_FIT, "near"), "no chin": (INNER_FIT, "chin"),
            "no far side": (INNER_FIT, "far")}
    if option:
        rows["option"] = (replace(INNER_FIT, **option), None)
    return rows


def left_out_variance(config, group, yaw):
    """The outline's variances (17,) with ``group`` ("near", "chin", "far") at ``LEFT_OUT``;
    near and far by the sign of ``yaw`` (degrees)."""
    v = np.array(config.outline_variance or (1.0,) * 17, np.float64)
    far = FAR_HALVES[1 if yaw > 0 else -1]
    near = FAR_HALVES[-1 if yaw > 0 else 1]
    v[list({"near": near, "chin": CHIN, "far": far}[group])] = LEFT_OUT
    return tuple(float(x) for x in v)


def jaw_error_mm(vertices, truth, face, jaw):
    """(mm) the mean distance at the ``jaw`` vertices of vertices (N,3) cm from truth (N,3)
    cm after the similarity that best aligns them over ``face`` (Umeyama, as
    ``similarity_error_mm``)."""
    a, b = np.asarray(vertices, np.float64), np.asarray(truth, np.float64)
    ma, mb = a[face].mean(0), b[face].mean(0)
    u, sv, vh = np.linalg.svd((b[face] - mb).T @ (a[face] - ma))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vh))])
    R = u @ S @ vh
    s = (sv * np.diag(S)).sum() / ((a[face] - ma) ** 2).sum()
    return float(10.0 * np.linalg.norm(s * (a[jaw] - ma) @ R.T + mb - b[jaw], axis=1).mean())


def shape_errors(found, seed, rows, max_yaw=45.0):
    """{row: (n,) mm} the shape error of each row's fit per face, and {row: (n,) mm} the jaw's
    (``jaw_error_mm`` over the outline points' stretches, ``outline_candidates``: the face
    region within 4.5 cm of a fixed outline vertex on the mean face); the 51-point fit's yaw
    (n,) degrees; the found inner points' error (n,): mean distance from the true ones (the
    landmark vertices projected) over the true outer eye corners' distance (iBUG 36, 45)."""
    model = load_model()
    config = SyntheticCropConfig(max_yaw=max_yaw)
    region = model.region_vertices("face")
    ids = model.landmarks68[list(POINTS)]
    errors, jaws = {r: [] for r in rows}, {r: [] for r in rows}
    jaw = np.unique(np.concatenate(outline_candidates(model)))
    fitted_yaw, nme = [], []
    for k, i in enumerate(found["index"]):
        X, pose = face_geometry(model, np.random.default_rng([seed, int(i)]), config)
        inner, outline = found["inner"][k], found["outline"][k]
        true = pose.project(X[model.landmarks68])
        nme.append(np.linalg.norm(inner - true[list(POINTS)], axis=1).mean()
                   / np.linalg.norm(true[36] - true[45]))
        plain = fit_landmarks(inner, ids, model, rows["51 points"][0])
        yaw = euler_from_rotation(plain.pose.rotation)[1]
        fitted_yaw.append(yaw)
        for name, (cfg, group) in rows.items():
            if name == "51 points":
                fit = plain
            else:
                if group is not None:
                    cfg = replace(cfg, outline_variance=left_out_variance(cfg, group, yaw))
                fit = fit_landmarks(inner, ids, model, cfg, outline=outline)
            shape = model.shape(fit.identity, fit.expression)
            errors[name].append(float(np.median(similarity_error_mm(shape, X, region))))
            jaws[name].append(jaw_error_mm(shape, X, region, jaw))
    return ({r: np.array(v) for r, v in errors.items()},
            {r: np.array(v) for r, v in jaws.items()}, np.array(fitted_yaw), np.array(nme))


def report(errors, true_yaw, bins, base, what="shape error mm (face region, similarity-"
           "aligned)"):
    """Print the tables (module docstring)."""
    a = np.abs(true_yaw)
    groups = [(f"|yaw| {lo:g}-{hi:g}", (a >= lo) & (a < hi)) for lo, hi in zip(bins[:-1],
                                                                              bins[1:])]
    groups.append(("all", np.ones(len(a), bool)))
    for label, m in groups:
        print(f"\n{label}: {m.sum()} faces; {what}; paired difference from {base!r}")
        print(f"{'row':16s} {'mean':>7s} {'median':>7s} {'p90':>7s} {'d mean':>8s} "
              f"{'se':>7s} {'nearer':>7s}")
        for name, e in errors.items():
            d = e[m] - errors[base][m]
            se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else np.nan
            print(f"{name:16s} {e[m].mean():7.4f} {np.median(e[m]):7.4f} "
                  f"{np.percentile(e[m], 90):7.4f} {d.mean():+8.4f} {se:7.4f} "
                  f"{np.mean(d < 0):7.0%}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2000)
    ap.add_argument("--per-bin", type=int, default=15)
    ap.add_argument("--bins", default="0,15,25,35,45", help="true |yaw| bin edges, degrees")
    ap.add_argument("--weights", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--points", default=None, metavar="FILE.npz",
                    help="the found points: read from FILE when it exists, else found and "
                         "written there")
    ap.add_argument("--rows", default=None, help="comma list of rows (default: all)")
    ap.add_argument("--fit", action="append", default=[], metavar="NAME=VALUE",
                    help="a LandmarkFitConfig field for the 'option' row, repeatable")
    ap.add_argument("--base", default="51 + outline", help="the row differences are from")
    ap.add_argument("--lost", type=float, default=0.25,
                    help="faces whose found inner points' error (over the outer eye corners' "
                         "distance) exceeds this are left out of the tables (counted)")
    ap.add_argument("--jaw", action="store_true",
                    help="also the tables of the jaw's error (jaw_error_mm)")
    ap.add_argument("--save", default=None, metavar="FILE.npz",
                    help="save the per-face errors (row names as keys, and true_yaw)")
    args = ap.parse_args()
    bins = np.array([float(x) for x in args.bins.split(",")])
    option = literals(args.fit)
    t = time.perf_counter()
    if args.points and Path(args.points).exists():
        found = dict(np.load(args.points))
        print(f"found points from {args.points}")
    else:
        found = find_faces(args.seed, args.per_bin, bins, args.weights)
        if args.points:
            np.savez(args.points, **found)
        print(f"found the points of {len(found['index'])} faces in "
              f"{time.perf_counter() - t:.0f} s (median {np.median(found['seconds']):.1f} s a "
              f"face; detector found {found['detected'].mean():.0%})")
    rows = row_configs(option)
    if args.rows:
        rows = {r: rows[r] for r in args.rows.split(",")}
    rows.setdefault("51 points", row_configs()["51 points"])
    t = time.perf_counter()
    errors, jaws, fitted_yaw, nme = shape_errors(found, args.seed, rows)
    lost = nme > args.lost
    print(f"found inner points' error (over the outer eye corners' distance): median "
          f"{np.median(nme):.3f}; {lost.sum()} faces above {args.lost} (lost: "
          f"{np.round(found['angles'][lost, 1], 1).tolist()} degrees yaw) left out of the "
          "tables")
    print(f"seed {args.seed}, {len(found['index'])} faces; fits in "
          f"{time.perf_counter() - t:.0f} s; option: {option or '-'}; |51-point fit yaw - "
          f"true| mean {np.mean(np.abs(fitted_yaw - found['angles'][:, 1])):.2f} degrees")
    report({r: e[~lost] for r, e in errors.items()}, found["angles"][~lost, 1], bins,
           args.base)
    if args.jaw:
        report({r: e[~lost] for r, e in jaws.items()}, found["angles"][~lost, 1], bins,
               args.base, "the jaw's mean error mm (aligned over the face region)")
    if args.save:
        np.savez(args.save, true_yaw=found["angles"][:, 1], fitted_yaw=fitted_yaw, nme=nme,
                 **errors, **{f"jaw/{r}": e for r, e in jaws.items()})


if __name__ == "__main__":
    main()
