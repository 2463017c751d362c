"""How close the reconstructed face surface comes to a real face: renders of a textured 3D
scan whose geometry is known.

    .venv/bin/python bench/shape.py [--yaws 0,20,40] [--size 640] [--backgrounds grey,blue]
        [--methods "51 points (fast),both"] [--set min_cos=0.5 ...] [--fit outline=dynamic ...]
        [--point-vertices measured] [--jaw-edges]

The scan is ``../shared/data/scans/james`` (menpo3d, BSD; mm, y up, z towards the viewer).
For each yaw, a photo is made by the core's rasteriser: the scan, turned about its vertical
axis, textured with its own photo texture (its lighting is baked in) and shaded by one soft
light, on a grey background, the outer eye corners about 160 px apart.  Then, for each
method: the automatic reconstruction (``core.pipeline.reconstruct`` as the add-on runs it),
the same fit to the scan's own seven landmarks projected into the render (no detection or
corner error; the paper's five of them are fitted), the automatic points (found once per
render, ``automatic_points``) fitted five ways, the default preset otherwise: "auto 51
points" the 51 inner points alone, every point of one noise (the default fit before session
14), "auto + outline" with the 17 outline points (the descent's, moved by the outline
network, ``core.landmarks.outline_net``, when it is on) matched as the default fit matches
them dynamically (``LandmarkFitConfig.outline`` "dynamic", the default fit's
``outline_match``, which is the field's default, the contour rule, since the default fit puts
the outline on fixed vertices, and its ``outline_variance``, an eighth of an inner point's
weight, unless ``--fit`` says otherwise), "auto + descent's outline" the same with the
descent's outline as it is (the network off), "auto + outline fixed" the same points on the
model's fixed outline vertices, "auto 51 per-point" the 51 points with their measured
relative noise (``core.fitting.map_fit.measured_variance``) and "auto + outline per-point"
the outline and the measured noise of all 68 (``--fit``: a ``LandmarkFitConfig`` field for
these rows and "automatic"); "automatic synthesis" is "automatic" with the
analysis-by-synthesis on (its settings ``--set``'s over the defaults; run only when
``--methods`` names it); the same with all 68 of its landmarks
given as an iBUG .pts file (the 51 inner ones are fitted, with the expression, as the
automatic points are), and, for reference, the ICT model's mean face (no fit at all) and five random
faces of the model at one standard deviation (what the measure gives for a wrong person).
"automatic" and "given all 68" run the default preset; beside them, from the same 68
points: "51 points (fast)" the point fit alone, "outline only" the analysis-by-synthesis
(``core.fitting.synthesis``, off by default) with the image term off (the 51 points and the
outline), "image term only" with the image term and without the outline, "both" with both
(``--set``: a ``SynthesisConfig`` field for these rows).  ``--backgrounds`` renders on
other colours of ``bench/background.py``.  "automatic measured" is "automatic" with the
found points fitted on the vertices they follow (``ReconstructionConfig.point_vertices``
"measured", ``core/weights/point_vertices.json``); ``--point-vertices`` sets that choice for
"automatic" itself.  ``--jaw-edges``: every automatic row's outline moved onto the render's
colour steps (``core.landmarks.jaw_edges``, its default settings).  ``--correction NAME``:
every automatic row's found points moved by ``CornerConfig.correction`` NAME
(``core.landmarks.correction``; off by default).

Each result is aligned to the scan by a similarity (the seven landmark vertices onto the
scan's seven landmarks, then iterated closest points with scale over the face) and scored
by the distance from every scan vertex of the face (within 75 mm of the landmarks' centroid
in front of the ears) to the nearest vertex of the result's face mesh: mean, median and
90th percentile in mm.  The alignment takes the head's size away: what is left is the
shape.  Also printed: the automatic points' mean distance from the scan's projected
landmarks (px; the outer eye corners are 160 px apart), the fitted yaw (the scan itself
faces about 6 degrees to its left, so a yaw-0 render fits about 5 degrees) and, for the
analysis-by-synthesis rows, the colour term's sigma (linear RGB) and weight the fit used.
"""

import argparse
import itertools
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.model.camera import Pose, euler_from_rotation, rotation_from_euler  # noqa: E402
from core.fitting.map_fit import POINT_NOISE as MEASURED, measured_variance  # noqa: E402
from core.landmarks.points import NAMES  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.landmarks.correction import CORRECTIONS  # noqa: E402
from core.pipeline import ReconstructionConfig, reconstruct  # noqa: E402
from core.texture.rendering import rasterize, sample_texture, shade, vertex_normals  # noqa: E402
from core.training.datasets import data_dir  # noqa: E402

#: The backgrounds the scan is rendered on (RGB): bench/shape.py's grey, and those of
#: bench/background.py.
BACKGROUNDS = {"grey": (128, 128, 128), "blue": (40, 90, 220), "green": (60, 170, 60),
               "white": (245, 245, 245), "black": (12, 12, 12), "orange": (200, 120, 50),
               "beige": (215, 190, 160)}

#: Our seven points among the scan's LJSON landmarks (its README), in NAMES order.
SCAN_SEVEN = [17, 20, 23, 26, 48, 54, 37]
#: The scan's 68 LJSON landmarks (menpo's groups: jaw, right eye, left eye, right brow, nose,
#: left brow, mouth) in iBUG 68 order.
SCAN_IBUG68 = (list(range(17)) + list(range(29, 34)) + list(range(43, 48)) + list(range(34, 43))
               + list(range(17, 29)) + list(range(48, 68)))
#: Scan vertices within this distance (mm) of the landmarks' centroid are "the face".
FACE_RADIUS = 75.0
BACKGROUND = 128.0
#: Rows run only when ``--methods`` names them (the bare command prints as before).
ONLY_NAMED = ("automatic synthesis",)


def load_scan(root=None):
    """vertices (N,3) mm, triangles (T,3), uv (U,2), triangle uvs (T,3), texture (H,W,3)
    uint8 RGB, landmarks (7,3) mm in NAMES order.  ``load_scan_points68`` has all 68."""
    import cv2
    folder = Path(root or data_dir()) / "scans" / "james"
    v, vt, f, ft = [], [], [], []
    for line in open(folder / "james.obj"):
        part = line.split()
        if not part:
            continue
        if part[0] == "v":
            v.append([float(x) for x in part[1:4]])
        elif part[0] == "vt":
            vt.append([float(x) for x in part[1:3]])
        elif part[0] == "f":
            idx = [p.split("/") for p in part[1:4]]
            f.append([int(i[0]) - 1 for i in idx])
            ft.append([int(i[1]) - 1 if len(i) > 1 and i[1] else int(i[0]) - 1 for i in idx])
    texture = cv2.cvtColor(cv2.imread(str(folder / "james.jpg")), cv2.COLOR_BGR2RGB)
    marks = json.loads((folder / "james.ljson").read_text())
    marks = np.array(marks["groups"]["LJSON"]["landmarks"]["points"], float)[SCAN_SEVEN]
    return (np.array(v), np.array(f), np.array(vt), np.array(ft), texture, marks)


def load_scan_points68(root=None):
    """The scan's 68 landmarks (68,3) mm in iBUG order."""
    folder = Path(root or data_dir()) / "scans" / "james"
    marks = json.loads((folder / "james.ljson").read_text())
    return np.array(marks["groups"]["LJSON"]["landmarks"]["points"], float)[SCAN_IBUG68]


def render_pose(scan, yaw, size):
    """The camera of ``render_scan`` (scan mm -> image px): the scan turned by ``yaw``, the
    outer eye corners 160 px apart, the landmarks' centre in the middle."""
    marks = scan[5]
    centre = marks.mean(0)
    R = rotation_from_euler(0.0, yaw, 0.0)
    scale = 160.0 / np.linalg.norm(marks[3] - marks[0])
    rc = R @ centre
    return Pose(R, scale, np.array([size / 2 - scale * rc[0], size / 2 + scale * rc[1]]))


def render_scan(scan, yaw, size, light=None, background=BACKGROUND):
    """(size,size,3) uint8 photo of the scan turned by ``yaw`` degrees, and its seven
    landmarks (7,2) in image px.  ``light``: None for the soft light of this bench (the
    texture's 8-bit values times 0.75 + 0.25 Lambert); or (direction (3,) camera space,
    ambient share, colour (3,) or None): ambient + (1 - ambient) Lambert, applied in linear
    light (sRGB decoded with gamma 2.2) as a camera sees it, times the colour.
    ``background``: grey level or RGB of the rest of the picture."""
    v, f, vt, ft, texture, marks = scan
    pose = render_pose(scan, yaw, size)
    R = pose.rotation
    raster = rasterize(pose.transform(v), f, size, size, cull_backfaces=False)
    m = raster.mask
    t, b = raster.triangle[m], raster.bary[m]
    uv = np.einsum("nk,nkd->nd", b, vt[ft[t]])
    normals = vertex_normals(v, f) @ R.T
    n = np.einsum("nk,nkd->nd", b, normals[f[t]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    out = np.empty((size, size, 3), np.float32)
    out[:] = background
    colour = sample_texture(texture.astype(np.float32), uv)
    if light is None:
        out[m] = colour * (0.75 + 0.25 * shade(n, light=(0.2, 0.3, 1.0), ambient=0.0))[:, None]
    else:
        direction, ambient, tint = light
        s = shade(n, light=direction, ambient=ambient)[:, None] * np.asarray(
            (1.0, 1.0, 1.0) if tint is None else tint)
        out[m] = 255.0 * np.clip((colour / 255.0) ** 2.2 * s, 0, 1) ** (1 / 2.2)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8), pose.project(marks)


def similarity(src, dst):
    """Umeyama: scale s, rotation R, translation t with dst ~ s R src + t."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, sv, vh = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vh))
    S = np.diag([1.0, 1.0, d])
    R = u @ S @ vh
    s = (sv * np.diag(S)).sum() / (a ** 2).sum()
    return s, R, md - s * R @ ms


def align(vertices, landmark_idx, face_idx, scan_face, scan_marks, rounds=30):
    """(s, R, t) with scan ~ s R result + t: the result (vertices (N,3) any unit) aligned to
    the scan by its landmark vertices onto the scan's landmarks, then ``rounds`` of iterated
    closest points with scale between its face mesh ``face_idx`` and the scan's face."""
    s, R, t = similarity(vertices[landmark_idx], scan_marks)
    pts = vertices[face_idx]
    for _ in range(rounds):
        moved = s * pts @ R.T + t
        d, j = cKDTree(moved).query(scan_face)
        near = d < np.percentile(d, 90)          # trim the worst tenth (scan edges)
        # Move the result's matched points onto the scan's points (result -> scan).
        s, R, t = similarity(pts[j[near]], scan_face[near])
    return s, R, t


def surface_error(vertices, landmark_idx, face_idx, scan_face, scan_marks, rounds=30):
    """Distances (n,) mm from the scan's face vertices to the nearest result vertex (face
    mesh ``face_idx``) after aligning the result (vertices (N,3) any unit) to the scan
    (``align``)."""
    s, R, t = align(vertices, landmark_idx, face_idx, scan_face, scan_marks, rounds)
    moved = s * vertices[face_idx] @ R.T + t
    return cKDTree(moved).query(scan_face)[0]


def automatic_points(image, truth, config):
    """The automatic inner (51,2) and outline (17,2) points of a render, px, as
    ``core.pipeline.locate_points`` finds them, and how the face was found: by the detector,
    or (where it finds none: the james renders turned 40 degrees) the corner stages and the
    descent run in the square the scan's own seven projected points define (as
    ``core.training.corner_data.reference_square`` imitates a detection), so that the fit's
    variants are still compared on automatic points."""
    from core.detection.crop import crop_square
    from core.errors import NoFaceFound
    from core.landmarks.locating import locate_in_image
    from core.pipeline import locate_points
    from core.training.corner_data import reference_square
    try:
        found = locate_points(image, config)
        return found.inner, found.outline, "detector"
    except NoFaceFound:
        crop = crop_square(image, *reference_square(truth))
        crop, found = locate_in_image(image, crop, config.corners)
        return (crop.to_original(found.descent.positions),
                crop.to_original(found.descent.outline), "no face found: the scan points' square")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yaws", default="0,20,40", help="degrees the scan is turned (comma list)")
    ap.add_argument("--size", type=int, default=640, help="render size (px)")
    ap.add_argument("--save", default=None, help="directory to write the renders to")
    ap.add_argument("--backgrounds", default="grey",
                    help="comma list of bench/background.py's colours (grey: 128)")
    ap.add_argument("--methods", default=None,
                    help="comma list of the methods to run (default: all)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a SynthesisConfig field (a Python literal) for the analysis-by-"
                         "synthesis rows, repeatable")
    ap.add_argument("--fit", action="append", default=[], metavar="NAME=VALUE",
                    help="a LandmarkFitConfig field (a Python literal, or a bare word for a "
                         "string) for the automatic rows, repeatable")
    ap.add_argument("--outline-net", default=None, metavar="DIR",
                    help="run the outline network (core.landmarks.outline_net) with the "
                         "weights of DIR ('off': not at all; default: as the preset does)")
    ap.add_argument("--jaw-edges", action="store_true",
                    help="the automatic rows' outline moved onto the colour steps "
                         "(core.landmarks.jaw_edges)")
    ap.add_argument("--point-vertices", choices=("model", "measured"), default=None,
                    help="ReconstructionConfig.point_vertices of the 'automatic' row "
                         "(default: the config's default)")
    ap.add_argument("--correction", default="none", choices=tuple(CORRECTIONS),
                    help="CornerConfig.correction of the automatic rows' points (core.landmarks."
                         "correction; default none)")
    ap.add_argument("--decimals", type=int, default=2,
                    help="decimals of the method rows' mean mm (default 2)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "bench"))
    from settings import literals
    overrides, fit_overrides = literals(args.set), literals(args.fit)
    scan = load_scan()
    marks68 = load_scan_points68()
    v, f, _, _, _, marks = scan
    model = load_model()
    face_idx = model.region_vertices("face")          # the M_Face mesh's vertices
    lm_idx = [model.landmark_vertices[n] for n in NAMES]
    centre = marks.mean(0)
    scan_face = v[np.linalg.norm(v - centre, axis=1) < FACE_RADIUS]
    mean_err = surface_error(model.mean.astype(np.float64), lm_idx, face_idx, scan_face, marks)

    print(f"scan james: {len(scan_face)} face vertices within {FACE_RADIUS:.0f} mm; distance "
          "(mm) from each to the aligned result's face surface\n")
    print(f"{'yaw':>4s} {'method':24s} {'mean mm':>8s} {'median':>7s} {'p90':>6s} "
          f"{'points px':>9s} {'fitted yaw':>10s} {'s':>5s}")
    print(f"{'-':>4s} {'ICT mean face':24s} {mean_err.mean():8.2f} {np.median(mean_err):7.2f} "
          f"{np.percentile(mean_err, 90):6.2f}")
    rng = np.random.default_rng(0)
    random = [surface_error(model.shape(rng.normal(0, 1, model.n_identity)).astype(np.float64),
                            lm_idx, face_idx, scan_face, marks) for _ in range(5)]
    means = [e.mean() for e in random]
    print(f"{'-':>4s} {'random faces (1 sd)':24s} {np.median(means):8.2f} "
          f"{'':7s} {'':6s}   (means {min(means):.2f} .. {max(means):.2f})")
    default = ReconstructionConfig()
    if args.outline_net:
        from core.landmarks.outline_net import OutlineNetConfig
        net = (OutlineNetConfig(enabled=False) if args.outline_net == "off"
               else OutlineNetConfig(enabled=True, weights_dir=args.outline_net))
        default = replace(default, corners=replace(default.corners, outline_net=net))
    if args.jaw_edges:
        from core.landmarks.jaw_edges import JawEdgeConfig
        default = replace(default, corners=replace(default.corners,
                                                   jaw_edges=JawEdgeConfig(enabled=True)))
    if args.correction != "none":
        print(f"the found points moved by the correction {args.correction!r}")
        default = replace(default, corners=replace(default.corners, correction=args.correction))
    synthesis = replace(default.synthesis, **overrides)
    if overrides:
        print(f"analysis-by-synthesis settings: {overrides}")
    if fit_overrides:
        print(f"point fit settings of the automatic rows: {fit_overrides}")
    auto = replace(default.fit, **fit_overrides)
    measured = measured_variance() if MEASURED.is_file() else ((), ())
    configs = {
        "automatic": replace(default, fit=auto, **(
            {"point_vertices": args.point_vertices} if args.point_vertices else {})),
        "automatic measured": replace(default, fit=auto, point_vertices="measured"),
        "auto 51 points": replace(default, fit=replace(
            auto, outline="off", point_variance=(), outline_variance=())),
        "auto + outline": replace(default, fit=replace(auto, outline="dynamic")),
        "auto + outline fixed": replace(default, fit=replace(auto, outline="fixed")),
        "auto + descent's outline": replace(default, fit=replace(auto, outline="dynamic")),
        "auto 51 per-point": replace(default, fit=replace(
            auto, outline="off", point_variance=measured[0])),
        "auto + outline per-point": replace(default, fit=replace(
            auto, outline="dynamic", point_variance=measured[0],
            outline_variance=measured[1])),
        "51 points (fast)": replace(default, synthesis=replace(synthesis, enabled=False)),
        "outline only": replace(default, synthesis=replace(synthesis, enabled=True,
                                                           image=False)),
        "image term only": replace(default, synthesis=replace(synthesis, enabled=True,
                                                              outline=False)),
        "both": replace(default, synthesis=replace(synthesis, enabled=True)),
        # The default path (found points, the point fit as "automatic") with the stage on.
        "automatic synthesis": replace(default, fit=auto,
                                       synthesis=replace(synthesis, enabled=True)),
    }
    for bg, yaw in itertools.product(args.backgrounds.split(","),
                                     [float(y) for y in args.yaws.split(",")]):
        image, truth = render_scan(scan, yaw, args.size, background=BACKGROUNDS[bg])
        if bg != "grey":
            print(f"{'':4s} background {bg}")
        if args.save:
            import cv2
            Path(args.save).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(Path(args.save) / f"james_yaw{yaw:+.0f}_{bg}.png"), image[..., ::-1])
        given = {n: [float(x), float(y)] for n, (x, y) in zip(NAMES, truth)}
        pts = Path(tempfile.mkdtemp()) / f"james_yaw{yaw:+.0f}.pts"
        p68 = render_pose(scan, yaw, args.size).project(marks68)
        pts.write_text("version: 1\nn_points: 68\n{\n"
                       + "".join(f"{x:.3f} {y:.3f}\n" for x, y in p68) + "}\n")
        found = plain = None
        names = args.methods.split(",") if args.methods else [
            n for n in configs if n not in ONLY_NAMED]
        if any(n.startswith("auto ") for n in names):
            found = automatic_points(image, truth, default)
            print(f"{yaw:4.0f} automatic points: {found[2]}")
        if "auto + descent's outline" in names:      # the outline network off
            corners = replace(default.corners, outline_net=replace(
                default.corners.outline_net, enabled=False))
            plain = automatic_points(image, truth, replace(default, corners=corners))
        methods = (("automatic", None), ("automatic synthesis", None),
                   ("automatic measured", None), ("auto 51 points", found),
                   ("auto + outline", found), ("auto + descent's outline", plain),
                   ("auto + outline fixed", found),
                   ("auto 51 per-point", found),
                   ("auto + outline per-point", found), ("given scan landmarks", given),
                   ("given all 68 (.pts)", pts), ("51 points (fast)", pts),
                   ("outline only", pts), ("image term only", pts), ("both", pts))
        for name, marks_in in methods:
            if name not in names:
                continue
            t = time.perf_counter()
            outline = None
            if name.startswith("auto "):
                marks_in, outline = marks_in[:2]
            try:
                r = reconstruct(image, marks_in, configs.get(name), model=model, outline=outline)
            except Exception as exc:           # a bench reports, it does not stop
                print(f"{yaw:4.0f} {name:24s} failed: {exc}")
                continue
            secs = time.perf_counter() - t
            err = surface_error(r.vertices.astype(np.float64) * 100, lm_idx, face_idx,
                                scan_face, marks)
            automatic = marks_in is None or name.startswith("auto ")
            px = "-" if not automatic else "{:.2f}".format(np.mean(
                [np.linalg.norm(np.subtract(r.landmarks[n], given[n])) for n in r.landmarks]))
            fyaw = euler_from_rotation(r.pose.rotation)[1]
            mean = f"{err.mean():.{args.decimals}f}"
            fit = r.synthesis
            scale = ("" if fit is None or fit.image_sigma is None else
                     f"  colour term sigma {fit.image_sigma:.4f} weight {fit.image_weight:.0f}")
            print(f"{yaw:4.0f} {name:24s} {mean:>8s} {np.median(err):7.2f} "
                  f"{np.percentile(err, 90):6.2f} {px:>9s} {fyaw:10.1f} {secs:5.1f}{scale}")


if __name__ == "__main__":
    main()
