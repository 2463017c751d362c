"""Which rule the annotated nose follows: a fixed model vertex or a view-dependent point.

    OMP_NUM_THREADS=1 .venv/bin/python bench/nose_rules.py [--every 2] [--control 400]

Three measurements, no training (docs/accuracy.md, "Session 18"):

1. faces68's fit people (the training people less the calibration people, as
   ``core.training.point_vertices`` uses them; every ``--every``-th face), the annotation in
   the model's convention (``annotation_points``).  Each face is fitted as
   ``point_vertices`` fits it (``core.pipeline.INNER_FIT``, the table's vertices, the
   annotated jaw as the outline) but without the nose's nine points (iBUG 27-35), so that no
   rule is favoured by the fit having pulled its vertex onto the annotation.  On the fitted
   face (identity, expression, pose) each rule gives an image point for the tip (iBUG 30):
   (a) the table's vertex (``core/weights/point_vertices.json``), (a') the model's own
   (``MorphableModel.landmarks68``); (b) view-dependent: the vertex within ``radius`` cm of
   the mean face's tip (face region) of greatest depth towards the camera after the pose,
   the view axis tilted by ``tilt`` degrees towards the camera's down (negative tilt: the
   lowest forward point), and (b') its soft version (a softmax of that depth, temperature
   tau cm, over the same vertices); and blends of (a) and (b).  Printed: mean / median px of
   the point from the annotation, signed offsets, paired against (a) (se), and binned by the
   fitted pitch and |yaw| (signed y, x in % of the outer-eye distance).  The same for the
   bridge and nostrils (27-29, 31-35): the table's vertex against the model's.
2. The fit's own pitch artefact (``--control`` model faces): faces of the model whose nose
   tip *is* the table's vertex (identity N(0, 1), three observable expressions, pitch
   N(2, 11), yaw N(0, 14), roll N(0, 5) degrees, the fit people's spread), their 51 table
   vertices projected with Gaussian noise of 1 and 2 px per coordinate (outer-eye distance
   about 43 px, as faces68's), fitted as in 1: a fixed vertex's residual binned by the
   *fitted* pitch, what the pitch error alone makes of the bins.
3. The james scan (``bench/shape.py``'s ``load_scan``, ``align``): the model's mean face
   aligned onto the scan as ``bench/shape.py`` aligns a result; per nose point, the table's
   and the model's vertex moved to the scan's surface (nearest scan vertex) against the
   scan's 3D landmark (mm, its up component); and on ``render_pose``'s renders (yaw -30..40)
   the scan's own most forward point near the tip against its landmark tip (px, eye distance
   160 px).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.landmarks.points import POINTS  # noqa: E402

TIP = POINTS.index(30)
NOSE = [POINTS.index(i) for i in range(27, 36)]


def fit_faces(records, model, ids, leave_out=NOSE, radius=3.5):
    """Fit every face without the points ``leave_out`` (POINTS positions): per face the
    transformed vertices (F, H, 3) (x px, y px, depth cm, nearer larger) of the face-region
    vertices ``hood`` (H,) within ``radius`` cm of the mean face's tip, the poses' (pitch,
    yaw, roll) (F, 3) degrees, scale (F,) and translation (F, 2), and the annotation."""
    from core.fitting import fit_landmarks
    from core.model.camera import euler_from_rotation
    from core.pipeline import INNER_FIT
    from core.training.point_vertices import _shape, annotation_points
    points, outlines = annotation_points(records)
    keep = np.ones(len(POINTS), bool)
    keep[list(leave_out)] = False
    X0 = model.mean.astype(np.float64)
    lo, hi = model.regions["face"]
    hood = lo + np.flatnonzero(np.linalg.norm(X0[lo:hi] - X0[model.landmarks68[30]], axis=1)
                               < radius)
    T = np.zeros((len(points), len(hood), 3))
    euler, scale, shift = np.zeros((len(points), 3)), np.zeros(len(points)), np.zeros(
        (len(points), 2))
    for f, q in enumerate(points):
        fit = fit_landmarks(q[keep], ids[keep], model, INNER_FIT, outline=outlines[f])
        T[f] = fit.pose.transform(_shape(fit, model)[hood])
        euler[f] = euler_from_rotation(fit.pose.rotation)
        scale[f], shift[f] = fit.pose.scale, fit.pose.translation
    return dict(T=T, hood=hood, euler=euler, scale=scale, shift=shift, points=points,
                eyes=np.linalg.norm(points[:, 3] - points[:, 0], axis=1))


def fixed_point(d, vertex):
    """(F, 2) px: the fitted faces' vertex ``vertex`` (one of ``d["hood"]``)."""
    return d["T"][:, int(np.flatnonzero(d["hood"] == vertex)[0]), :2]


def view_point(d, model, radius=2.5, tilt=0.0, tau=0.0):
    """(F, 2) px: the view-dependent tip, the vertex within ``radius`` cm of the mean face's
    tip maximising cos(tilt) depth + sin(tilt) up (camera up, cm); ``tau`` > 0: the softmax
    of that score (temperature ``tau`` cm) over them, its mean image position."""
    X0 = model.mean.astype(np.float64)
    T, hood = d["T"], d["hood"]
    sub = np.flatnonzero(np.linalg.norm(X0[hood] - X0[model.landmarks68[30]], axis=1) < radius)
    up = -(T[:, sub, 1] - d["shift"][:, 1:2]) / d["scale"][:, None]
    a = np.radians(tilt)
    score = np.cos(a) * T[:, sub, 2] + np.sin(a) * up
    if tau <= 0:
        return T[np.arange(len(T)), sub[np.argmax(score, axis=1)], :2]
    w = np.exp((score - score.max(1, keepdims=True)) / tau)
    w /= w.sum(1, keepdims=True)
    return np.einsum("fh,fhc->fc", w, T[:, sub, :2])


def row(name, pred, target, eyes, base=None):
    e = pred - target
    n = np.linalg.norm(e, axis=1)
    paired = ""
    if base is not None:
        dd = n - base
        paired = f"  paired {dd.mean():+.3f} ({dd.std() / np.sqrt(len(dd)):.3f})"
    print(f"  {name:44s} {n.mean():5.2f} / {np.median(n):5.2f} px, NME {np.mean(n / eyes):.4f}, "
          f"signed x {np.mean(e[:, 0] / eyes) * 100:+5.2f}% y {np.mean(e[:, 1] / eyes) * 100:+5.2f}%"
          + paired)
    return n, e


def bins(name, e, n, eyes, pitch, yaw):
    for label, v, edges in (("fitted pitch", pitch, [-90, -10, -5, 0, 5, 10, 90]),
                            ("fitted yaw", yaw, [-90, -20, -10, 0, 10, 20, 90])):
        parts = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (v >= lo) & (v < hi)
            if m.sum() >= 5:
                parts.append(f"[{lo},{hi}) {m.sum()}: {n[m].mean():.2f} px, "
                             f"x {np.mean(e[m, 0] / eyes[m]) * 100:+.2f}% "
                             f"y {np.mean(e[m, 1] / eyes[m]) * 100:+.2f}%")
        print(f"    {name}, by {label}: " + "; ".join(parts))


def faces68_rules(model, ids, every):
    from core.training.datasets import calibration_split
    fit_people, _ = calibration_split()
    records = fit_people[::every]
    d = fit_faces(records, model, ids)
    eyes, pts = d["eyes"], d["points"]
    pitch, yaw = d["euler"][:, 0], d["euler"][:, 1]
    print(f"\n1. faces68 fit people, every {every}-th face: {len(records)} faces, the nose "
          f"(iBUG 27-35) out of the fit; outer-eye distance median {np.median(eyes):.1f} px, "
          f"fitted pitch median {np.median(pitch):.1f} (sd {pitch.std():.1f}), |yaw| median "
          f"{np.median(np.abs(yaw)):.1f} deg.  Tip (iBUG 30): mean / median px, NME, signed "
          "offset (rule - annotation; y down), paired against the table's vertex")
    target = pts[:, TIP]
    fixed = fixed_point(d, ids[TIP])
    base, e_fixed = row(f"(a) the table's vertex {ids[TIP]}", fixed, target, eyes)
    n_model, e_model = row(f"(a') the model's vertex {model.landmarks68[30]}",
                           fixed_point(d, model.landmarks68[30]), target, eyes, base)
    shown = {}
    for radius in (1.5, 2.5):
        for tilt in (0, -10, -20, -30):
            p = view_point(d, model, radius, tilt)
            shown[(radius, tilt)] = row(f"(b) most forward, r {radius} cm, tilt {tilt}", p,
                                        target, eyes, base)
    for tau in (0.02, 0.05, 0.1):
        for tilt in (0, -20):
            row(f"(b') soft, tau {tau} cm, tilt {tilt}", view_point(d, model, 2.5, tilt, tau),
                target, eyes, base)
    for tilt in (0, -20):
        v = view_point(d, model, 2.5, tilt)
        for w in (0.2, 0.35, 0.5):
            row(f"(1 - {w}) (a) + {w} (b, r 2.5, tilt {tilt})", (1 - w) * fixed + w * v,
                target, eyes, base)
    bins("(a) the table's vertex", e_fixed, base, eyes, pitch, yaw)
    bins("(a') the model's vertex", e_model, n_model, eyes, pitch, yaw)
    for key in ((2.5, 0), (2.5, -20)):
        n, e = shown[key]
        bins(f"(b) most forward, r {key[0]}, tilt {key[1]}", e, n, eyes, pitch, yaw)
    print("  the bridge and nostrils, the table's vertex against the model's (mean px, signed "
          "y % of the eye distance; paired model - table):")
    for i in (27, 28, 29, 31, 32, 33, 34, 35):
        k = POINTS.index(i)
        a, b = ids[k], model.landmarks68[i]
        if a not in d["hood"] or b not in d["hood"]:
            continue
        pa, pb = fixed_point(d, a), fixed_point(d, b)
        na, nb = (np.linalg.norm(p - pts[:, k], axis=1) for p in (pa, pb))
        dd = nb - na
        print(f"    iBUG {i}: table {a} {na.mean():.2f} px (y {np.mean((pa - pts[:, k])[:, 1] / eyes) * 100:+.2f}%), "
              f"model {b} {nb.mean():.2f} px (y {np.mean((pb - pts[:, k])[:, 1] / eyes) * 100:+.2f}%), "
              f"paired {dd.mean():+.3f} ({dd.std() / np.sqrt(len(dd)):.3f})")


def control(model, ids, faces, noises=(1.0, 2.0), seed=5):
    from core.fitting import fit_landmarks
    from core.fitting.map_fit import OBSERVABLE_EXPRESSIONS
    from core.model.camera import Pose, euler_from_rotation, rotation_from_euler
    from core.pipeline import INNER_FIT
    from core.training.point_vertices import _shape
    keep = np.ones(len(POINTS), bool)
    keep[NOSE] = False
    names = list(model.expression_names)
    eyes = 4.5 * 9.5
    print(f"\n2. the fit's own pitch artefact: {faces} model faces whose tip is the table's "
          "vertex, fitted without the nose; the tip's signed y residual (% of the eye "
          "distance) by fitted pitch, and the pitch error there")
    for noise in noises:
        rng = np.random.default_rng(seed)
        rows = []
        for _ in range(faces):
            c = rng.normal(0, 1, model.n_identity)
            e = np.zeros(len(names))
            for n in rng.choice(list(OBSERVABLE_EXPRESSIONS), 3, replace=False):
                e[names.index(n)] = rng.uniform(0, 0.5)
            X = model.shape(c, e).astype(np.float64)
            true_pitch = rng.normal(2, 11)
            pose = Pose(rotation_from_euler(true_pitch, rng.normal(0, 14), rng.normal(0, 5)),
                        4.5, np.array([320.0, 240.0]))
            q = pose.project(X[ids]) + rng.normal(0, noise, (len(POINTS), 2))
            jaw = pose.project(X[model.landmarks68[:17]]) + rng.normal(0, 2 * noise, (17, 2))
            fit = fit_landmarks(q[keep], ids[keep], model, INNER_FIT, outline=jaw)
            r = (fit.pose.project(_shape(fit, model)[ids[[TIP]]])[0]
                 - pose.project(X[ids[[TIP]]])[0])
            rows.append([euler_from_rotation(fit.pose.rotation)[0], true_pitch, r[1]])
        a = np.array(rows)
        parts = []
        for lo, hi in zip([-90, -10, -5, 0, 5, 10], [-10, -5, 0, 5, 10, 90]):
            m = (a[:, 0] >= lo) & (a[:, 0] < hi)
            parts.append(f"[{lo},{hi}) {m.sum()}: y {np.mean(a[m, 2]) / eyes * 100:+.2f}% "
                         f"(pitch error {np.mean(a[m, 0] - a[m, 1]):+.1f})")
        print(f"  noise {noise} px (pitch error sd {np.std(a[:, 0] - a[:, 1]):.2f} deg): "
              + "; ".join(parts))


def james(model, ids):
    sys.path.insert(0, str(ROOT / "bench"))
    from scipy.spatial import cKDTree
    from core.landmarks.points import NAMES
    from shape import FACE_RADIUS, align, load_scan, load_scan_points68, render_pose
    scan = load_scan()
    v, marks, m68 = scan[0], scan[5], load_scan_points68()
    scan_face = v[np.linalg.norm(v - marks.mean(0), axis=1) < FACE_RADIUS]
    X0 = model.mean.astype(np.float64)
    s, R, t = align(X0, [model.landmark_vertices[n] for n in NAMES],
                    model.region_vertices("face"), scan_face, marks, 30)
    M = s * X0 @ R.T + t
    tree = cKDTree(v)
    up = R[:, 1]
    print("\n3. james: the mean face aligned onto the scan (bench/shape.py's align); each "
          "vertex moved to the nearest scan vertex, against the scan's 3D landmark: mm "
          "(its up component)")
    for i in (27, 28, 29, 30, 31, 32, 33, 34, 35):
        k = POINTS.index(i)
        parts = []
        for name, vid in (("table", ids[k]), ("model", model.landmarks68[i])):
            dd = v[tree.query(M[vid])[1]] - m68[i]
            parts.append(f"{name} {vid} {np.linalg.norm(dd):.1f} mm (up {dd @ up:+.1f})")
        print(f"  iBUG {i}: " + ", ".join(parts))
    near = v[np.linalg.norm(v - m68[30], axis=1) < 25]
    tip_table = v[tree.query(M[ids[TIP]])[1]]
    print("  the renders (outer eyes 160 px apart): the scan's most forward point near the "
          "tip, and the table's tip vertex on the scan, minus the landmark tip, px")
    for yaw in (-30, -20, -10, 0, 10, 20, 30, 40):
        pose = render_pose(scan, yaw, 640)
        T = pose.transform(near)
        p = pose.project(m68[[30]])[0]
        e = T[np.argmax(T[:, 2]), :2] - p
        f = pose.project(tip_table[None])[0] - p
        print(f"    yaw {yaw:+3d}: most forward ({e[0]:+5.1f}, {e[1]:+5.1f}) "
              f"= {np.linalg.norm(e) / 1.6:.1f}% of the eye distance; table's vertex "
              f"({f[0]:+5.1f}, {f[1]:+5.1f})")


def main():
    from core.landmarks.vertices import measured_vertices
    from core.model.morphable_model import load_model
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=2, help="every n-th fit person's face")
    ap.add_argument("--control", type=int, default=400, help="model faces of the control (0: off)")
    ap.add_argument("--no-james", action="store_true")
    args = ap.parse_args()
    model = load_model()
    ids = measured_vertices(model)
    faces68_rules(model, ids, args.every)
    if args.control:
        control(model, ids, args.control)
    if not args.no_james:
        james(model, ids)


if __name__ == "__main__":
    main()
