"""Analysis-by-synthesis on synthetic photos whose shape is known.

    .venv/bin/python bench/synthesis.py [--faces 10] [--seed 0] [--preset balanced] [--points-only]
        [--from-truth] [--set name=value ...]
    .venv/bin/python bench/synthesis.py --photos 40 [--people validation|calibration|smoke]
        [--weights 0,300,1000,3000] [--weight-field image_weight] [--set name=value ...]
        [--found-points]
    .venv/bin/python bench/synthesis.py --photos 40 --automatic [--people calibration] [--outline-net DIR|off]
        [--jaw-edges]
        [--fit outline_variance=... ...] [--rows "+ outline,+ outline edge"]
    .venv/bin/python bench/synthesis.py --photos 0 [--set name=value ...]    # the stage's time
    .venv/bin/python bench/synthesis.py --photos 40 --photometric [--people calibration]
        [--occlusion off,ambient,transfer,relative] [--set name=value ...]

(``--photos``: real photos with the jaw held out, see ``photos``; ``--people calibration``
the faces68 training people kept out of the colour model's fit, to choose settings on;
``--people smoke`` the smoke photos with 68 points, larger faces;
``--set`` a SynthesisConfig field over the balanced preset's, e.g. ``--set samples=500``;
``--weight-field`` the field ``--weights`` sweeps, e.g. ``ratio_weight`` (the "ratio" term's
factor: ``image_weight`` weighs only the colour term, which "ratio" runs in its appearance
iterations alone);
``--photometric``: what each light model explains, ``photometric``;
``--found-points``: the weights' sweep on the points found in the photo, inner and outline, as
the default path runs them (``photos``' ``found``);
``--automatic``: the point fit's variants on the automatic points, ``jaw_photos``; ``--fit``
a ``LandmarkFitConfig`` field for its outline rows, ``--rows`` which of them to run.)

Faces are drawn by ``core.fitting.synthetic.synthetic_face``: identity from the ICT model's
space (c ~ N(0, 1), all modes), an albedo from the colour model (its mean and modes,
b ~ N(0, 1); the stand-in's skin tone when none is installed), three observable ARKit
shapes at weights up to 0.5, a yaw up to 30 degrees (pitch 10, roll 8), a random light
(ambient gains, a directed part, a mild second order; coloured), rendered at 640x480 with
Gaussian noise (2 levels of 255), and the 68 points projected with 1.5 px of noise (the
outline's on the occluding contour).  For each face: the model's mean face, the landmark
fit (the preset's ``fit``: the 51 inner points, with the observable expressions) with the
outline off and every point of one noise ("landmark fit, 51 points"), with the 17 outline
points at full weight matched by the preset's rule ("+ outline", ``LandmarkFitConfig.outline``
"dynamic"; ``outline_match``: the preset's, the field's default contour rule since the
default fit is on fixed vertices; "+ outline edge" the edge rule) or on fixed vertices
("+ outline fixed"), the 51 points with their measured
relative noise ("51 per-point", ``core.fitting.map_fit.measured_variance``; the synthetic
points' noise is the same for all, so this measures the cost of weights a real photo needs),
with the outline too ("+ outline per-pt"), the preset's own point fit ("landmark fit
(preset)"), and the analysis-by-synthesis fit of the preset from the preset's point fit,
with the 17 outline points and without (``--points-only``: not those).
Printed: the shape error (mm: distance of each face-region vertex from the truth after the
similarity that aligns them best; the median over the face, then the median and 90th
percentile over the faces), the photometric residual (RMS linear RGB over the sampled
skin), the cost before and after, and the time per stage (median over the faces).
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

from core.fitting import fit_landmarks  # noqa: E402
from core.fitting.map_fit import measured_variance  # noqa: E402
from core.fitting.synthesis import colour_model_or_standin, fit_synthesis  # noqa: E402
from core.fitting.synthetic import similarity_error_mm, synthetic_face  # noqa: E402
from core.landmarks import points as lm  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.presets import load_preset  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="balanced", help="whose synthesis settings to use")
    ap.add_argument("--points-only", action="store_true",
                    help="the point fits only (no analysis-by-synthesis rows)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a SynthesisConfig field (a Python literal), repeatable")
    ap.add_argument("--from-truth", action="store_true",
                    help="start the analysis-by-synthesis rows at the face's true identity, "
                         "expression and pose (colour and light from the fit's appearance "
                         "iterations): where the cost's minimum lies, not how the fit gets there")
    ap.add_argument("--fit", action="append", default=[], metavar="NAME=VALUE",
                    help="with --automatic: a LandmarkFitConfig field (a Python literal, or a "
                         "bare word for a string) for the outline rows, repeatable")
    ap.add_argument("--rows", default=None,
                    help="with --automatic: comma list of the rows to run (default: all)")
    ap.add_argument("--point-vertices", choices=("model", "measured"), default="model",
                    help="with --automatic: the vertices the found points are fitted on "
                         "(core.landmarks.vertices)")
    ap.add_argument("--occluded-faces", action="store_true",
                    help="render the faces with the head's occlusion of its light "
                         "(synthetic_face(occlusion=True); the same faces otherwise)")
    args = ap.parse_args()
    config, _ = load_preset(args.preset)
    synthesis = replace(config.synthesis, enabled=True, **literals(args.set))
    model = load_model()
    colour = colour_model_or_standin(model)
    region = model.region_vertices("face")
    inner = list(lm.POINTS)
    ids = model.landmarks68[inner]
    rng = np.random.default_rng(args.seed)
    plain = replace(config.fit, outline="off", point_variance=(), outline_variance=())
    v_in, v_out = measured_variance()
    point_fits = {"landmark fit, 51 points": plain,
                  "landmark fit + outline": replace(plain, outline="dynamic"),
                  "landmark fit + outline fixed": replace(plain, outline="fixed"),
                  "landmark fit, 51 per-point": replace(plain, point_variance=v_in),
                  "landmark fit + outline per-pt": replace(plain, outline="dynamic",
                                                           point_variance=v_in,
                                                           outline_variance=v_out),
                  "landmark fit (preset)": config.fit}
    synth = () if args.points_only else ("synthesis, no outline", "synthesis + outline")
    rows = {k: [] for k in ("mean face",) + tuple(point_fits) + synth}
    rms = {k: [] for k in synth}
    times, costs = {k: [] for k in tuple(point_fits) + synth}, []
    print(f"colour model: {type(colour).__name__} ({colour.n_modes} modes); preset "
          f"{args.preset}; {args.faces} faces, seed {args.seed}"
          + ("; the synthesis rows start at the truth" if args.from_truth else "")
          + ("; faces rendered with occlusion" if args.occluded_faces else "")
          + (f"; {literals(args.set)}" if args.set else ""))
    for k in range(args.faces):
        face = synthetic_face(model, colour, rng, occlusion=args.occluded_faces)
        q = face.points68[inner]

        def err(identity, expression):
            return np.median(similarity_error_mm(model.shape(identity, expression),
                                                 face.vertices, region))

        rows["mean face"].append(err(None, None))
        line = [f"face {k:2d}: mean {rows['mean face'][-1]:.2f}"]
        for name, cfg in point_fits.items():
            t = time.perf_counter()
            fit = fit_landmarks(q, ids, model, cfg, outline=face.points68[:17])
            times[name].append(time.perf_counter() - t)
            rows[name].append(err(fit.identity, fit.expression))
            line.append(f"{name.replace('landmark fit', 'fit')} {rows[name][-1]:.2f}")
            if name == "landmark fit (preset)":
                start = fit
        if args.from_truth:
            from core.fitting import LandmarkFit
            start = LandmarkFit(face.identity, face.pose, 0.0, 0.0, 0, q, face.expression)
        for name, outline in (("synthesis, no outline", None),
                              ("synthesis + outline", face.points68[:17]))[:len(synth)]:
            t = time.perf_counter()
            fit = fit_synthesis(face.image, start, q, ids, model, synthesis, outline=outline,
                                expressions=config.fit.expressions, colour=colour)
            times[name].append(time.perf_counter() - t)
            rows[name].append(err(fit.identity, fit.expression))
            rms[name].append(fit.photometric_rms)
            if outline is not None:
                costs.append((fit.cost_start, fit.cost))
            line.append(f"{name} {rows[name][-1]:.2f}")
        print("  " + ", ".join(line), flush=True)
    print(f"\n{'method':30s} {'median mm':>9s} {'p90 mm':>7s} {'photometric':>11s} "
          f"{'s (median)':>10s}")
    for name, errs in rows.items():
        ph = f"{np.median(rms[name]):.4f}" if name in rms else "-"
        ts = f"{np.median(times[name]):.2f}" if name in times else "-"
        print(f"{name:30s} {np.median(errs):9.2f} {np.percentile(errs, 90):7.2f} {ph:>11s} "
              f"{ts:>10s}")
    base = np.median(rows["landmark fit, 51 points"])
    for name in [n for n in rows if n not in ("mean face", "landmark fit, 51 points")]:
        print(f"{name}: {100 * (1 - np.median(rows[name]) / base):.0f}% under the 51-point "
              "fit (medians)")
    if costs:
        c = np.array(costs)
        print(f"total cost never above the start: {bool((c[:, 1] <= c[:, 0]).all())}")


def _one_photo_a_person(people, count):
    """The first ``count`` records, one photo a person, of faces68's "validation" or
    "calibration" people, or of the smoke sets' 68-point faces ("smoke": each its own)."""
    from core.training.datasets import faces68, person_split, smoke_faces
    train, val = person_split(faces68())
    if people == "calibration":
        val = person_split(train, validation_fraction=0.15, salt="likeness-calibration")[1]
    elif people == "smoke":
        val = [replace(r, person=f"{r.image}:{k}")       # every face its own person
               for k, r in enumerate(smoke_faces()) if r.points68 is not None]
    seen, records = set(), []
    for r in val:
        if r.person not in seen:
            seen.add(r.person)
            records.append(r)
    return records[:count]


def photos(count, weights, people="validation", field="image_weight", colour_dir=None,
           found=False, **overrides):
    """Real photos, the jaw held out: faces68 validation people (or, ``people=
    "calibration"``, the training people the colour model's fit kept out; one photo each,
    first ``count`` of them; or ``"smoke"``, the larger photos of ``../shared/data/smoke``
    with 68 points, dlib's predictor's on its examples), the point fit to the 51 inner
    points and the analysis-by-synthesis without the outline at each image weight; scored
    by the 17 annotated jaw-line points' distance from the fitted head's outline (each
    matched to its nearest occluding-contour vertex, ``core.fitting.outline``), in units of
    the outer-eye-corner distance, and the inner points' RMS error (px); beside each, the
    share of photos whose jaw beats the point fit's and the median change.  ``field``: the
    SynthesisConfig field the weights set (0: the point fit); ``overrides``: other fields;
    ``colour_dir``: a colour model's directory (None: the installed one).  ``found``: as the
    default path runs it instead: the 51 inner and 17 outline points found in the photo
    (``core.pipeline.locate_points``; a photo without a confident face is left out and
    counted), the preset's point fit to both (the outline on its fixed vertices) as the start,
    the analysis-by-synthesis given the found outline, and the annotation (moved to the
    model's convention, as ``jaw_photos``) the truth the jaw and the inner points are scored
    against; the annotated jaw is still used by nothing but the score."""
    from core.fitting.outline import outline_vertices
    from core.io.images import read_image
    from core.texture.rendering import vertex_normals
    config, _ = load_preset("balanced")
    model = load_model()
    colour = _colour(colour_dir) or colour_model_or_standin(model)
    records = _one_photo_a_person(people, count)
    inner = list(lm.POINTS)
    ids = model.landmarks68[inner]
    scores = {w: [] for w in [0] + [w for w in weights if w != 0]}
    scale = {w: [] for w in scores}                # the colour term's sigma and weight used
    missed = 0
    for r in records:
        image = read_image(r.image)
        p68 = np.asarray(r.points68, np.float64)
        outline = None
        if found:
            from core.errors import NoFaceFound
            from core.pipeline import locate_points
            from core.training.convention import to_model_convention
            from core.training.corner_data import FACES68_OFFSET
            try:
                points = locate_points(image, config)
            except NoFaceFound:
                missed += 1
                continue
            p68 = to_model_convention(p68 + FACES68_OFFSET)
            q, outline = points.inner, points.outline
        else:
            q = p68[inner]
        eyes = np.linalg.norm(p68[36] - p68[45])
        start = fit_landmarks(q, ids, model, config.fit, outline=outline)
        for w in scores:
            if w == 0:
                identity, expression, pose = start.identity, start.expression, start.pose
            else:
                fit = fit_synthesis(image, start, q, ids, model,
                                    replace(config.synthesis, **{field: float(w)},
                                            **overrides), outline=outline,
                                    expressions=config.fit.expressions, colour=colour)
                identity, expression, pose = fit.identity, fit.expression, fit.pose
                scale[w].append((fit.image_sigma, fit.image_weight))
            X = model.shape(identity, expression).astype(np.float64)
            normals = vertex_normals(X, model.triangles)
            jaw = outline_vertices(p68[:17], X, normals, pose, model)
            d = np.linalg.norm(pose.project(X[jaw]) - p68[:17], axis=1) / eyes
            px = np.sqrt(((pose.project(X[ids]) - p68[inner]) ** 2).sum(1).mean())
            scores[w].append((np.mean(d), px, np.linalg.norm(identity)))
        print(f"  {Path(r.image).name[:24]:24s} " + ", ".join(
            f"{w:g}: jaw {scores[w][-1][0]:.4f} px {scores[w][-1][1]:.2f} ||c|| "
            f"{scores[w][-1][2]:.2f}" for w in scores), flush=True)
    what = "smoke photos, 68 points" if people == "smoke" else f"faces68 {people}"
    print(f"{what}, {len(records)} {'faces' if people == 'smoke' else 'people (one photo each)'}"
          "; jaw points held out"
          + (f"; the points found, the outline given ({missed} without a confident face)"
             if found else "") + (f"; {overrides}" if overrides else ""))
    print(f"{field:>12s} {'jaw / eyes':>10s} {'p90':>6s} {'inner px':>8s} "
          f"{'jaw better':>10s} {'jaw change':>10s} {'||c||':>6s}")
    base = np.array(scores[0])
    for w in scores:
        a = np.array(scores[w])
        label = "fast" if w == 0 else f"{w:g}"
        change = a[:, 0] - base[:, 0]
        print(f"{label:>12} {np.median(a[:, 0]):10.3f} {np.percentile(a[:, 0], 90):6.3f} "
              f"{np.median(a[:, 1]):8.2f} {np.mean(change < 0):10.2f} {np.median(change):+10.4f} "
              f"{np.median(a[:, 2]):6.2f}")
    for w in scores:
        if w != 0:
            a = np.array(scores[w])
            print(f"{w:g}: inner px median {np.median(a[:, 1]):.3f} against the point fit's "
                  f"{np.median(base[:, 1]):.3f} ({np.median(a[:, 1]) - np.median(base[:, 1]):+.3f}; "
                  f"paired median {np.median(a[:, 1] - base[:, 1]):+.3f}); jaw median "
                  f"{np.median(a[:, 0]):.4f} against {np.median(base[:, 0]):.4f}")
    for w in scale:
        if scale[w]:
            sw = np.array(scale[w], np.float64)
            print(f"{w:g}: the colour term's sigma median {np.median(sw[:, 0]):.4f} (10-90% "
                  f"{np.percentile(sw[:, 0], 10):.4f}-{np.percentile(sw[:, 0], 90):.4f}), "
                  f"weight median {np.median(sw[:, 1]):.0f} (10-90% "
                  f"{np.percentile(sw[:, 1], 10):.0f}-{np.percentile(sw[:, 1], 90):.0f})")
    print("jaw better: the share of photos whose jaw lies nearer than the point fit's; jaw "
          "change: the median of that difference (eye distances); ||c||: the identity's "
          "Mahalanobis norm, median")


def jaw_photos(count, people="validation", fits=None, outline_net=None, overrides=None,
               rows=None, point_vertices="model", jaw_edges=False, against=None):
    """Real photos, the point fit to the AUTOMATIC points: faces68 validation people (or
    ``people="calibration"``, to choose on), one photo each, the first ``count``; each
    searched as ``python -m core reconstruct`` searches it (``core.pipeline.locate_points``:
    the 51 inner and 17 outline points; a photo without a confident face is left out and
    counted), then the preset's point fit in six variants (the 51 points alone, every point
    of one noise; with the outline on the occluding contour; with it on the face's edge,
    ``LandmarkFitConfig.outline_match`` "edge"; on fixed vertices; the 51 with their measured
    noise; the outline and the measured noise, ``measured_variance``).
    Scored against the annotation (moved to the model's convention as the descent learned
    it): the 17 annotated jaw points' mean distance from the fitted head's outline (each
    matched to its nearest occluding-contour vertex; "jaw edge": to its vertex by the "edge"
    rule, ``core.fitting.outline``) in outer-eye-corner distances, and the fitted inner
    vertices' RMS distance from the annotated inner points (px); beside each, the share of
    photos whose jaw lies nearer than the 51-point fit's, and the median change.
    ``fits``: {name: LandmarkFitConfig} to run instead (the first is the reference).
    ``outline_net``: the outline network's weights directory ("off": not run; None: as the
    preset runs it, ``core.landmarks.outline_net``).  ``overrides``: ``LandmarkFitConfig``
    fields for the outline rows (not "51 points", the reference: the preset's 51-point fit);
    ``rows``: the names of the rows to run (None: all); ``point_vertices``: the vertices the
    found points are fitted on ("model" or "measured", ``core.landmarks.vertices``);
    ``jaw_edges``: the outline moved onto the photo's colour steps (``core.landmarks.
    jaw_edges``, its default settings) before every fit; ``against``: a row's name (None:
    none) the others are also compared with photo by photo (the jaw's median change and the
    share of photos nearer than that row's, by both scores)."""
    from core.errors import NoFaceFound
    from core.fitting.map_fit import measured_variance
    from core.fitting.outline import outline_vertices
    from core.io.images import read_image
    from core.pipeline import locate_points
    from core.texture.rendering import vertex_normals
    from core.training.convention import to_model_convention
    from core.training.corner_data import FACES68_OFFSET
    config, _ = load_preset("balanced")
    if outline_net:
        from core.landmarks.outline_net import OutlineNetConfig
        net = OutlineNetConfig(enabled=outline_net != "off",
                               weights_dir=None if outline_net == "off" else outline_net)
        config = replace(config, corners=replace(config.corners, outline_net=net))
    if jaw_edges:
        from core.landmarks.jaw_edges import JawEdgeConfig
        config = replace(config, corners=replace(config.corners,
                                                 jaw_edges=JawEdgeConfig(enabled=True)))
    model = load_model()
    records = _one_photo_a_person(people, count)
    inner = list(lm.POINTS)
    from core.landmarks.vertices import inner_vertices
    ids = inner_vertices(model, point_vertices)       # the found points' vertices
    v_in, v_out = measured_variance()
    plain = replace(config.fit, outline="off", point_variance=(), outline_variance=())
    auto = replace(plain, **(overrides or {}))
    fits = {"51 points": plain, "+ outline": replace(auto, outline="dynamic"),
            "+ outline edge": replace(auto, outline="dynamic", outline_match="edge"),
            "+ outline fixed": replace(auto, outline="fixed"),
            "51 per-point": replace(plain, point_variance=v_in),
            "+ outline per-point": replace(auto, outline="dynamic", point_variance=v_in,
                                           outline_variance=v_out),
            "preset": config.fit} if fits is None else fits
    if rows:
        fits = {k: v for k, v in fits.items() if k == "51 points" or k in rows}
    scores = {k: [] for k in fits}
    missed = 0
    for r in records:
        image = read_image(r.image)
        try:
            found = locate_points(image, config)
        except NoFaceFound:
            missed += 1
            continue
        truth = to_model_convention(np.asarray(r.points68, np.float64) + FACES68_OFFSET)
        eyes = np.linalg.norm(truth[36] - truth[45])
        for name, cfg in fits.items():
            fit = fit_landmarks(found.inner, ids, model, cfg, outline=found.outline)
            X = model.shape(fit.identity, fit.expression).astype(np.float64)
            normals = vertex_normals(X, model.triangles)
            d = []
            for mode in ("contour", "edge"):
                jaw = outline_vertices(truth[:17], X, normals, fit.pose, model, mode=mode)
                d.append(np.linalg.norm(fit.pose.project(X[jaw]) - truth[:17], axis=1) / eyes)
            px = np.sqrt(((fit.pose.project(X[ids]) - truth[inner]) ** 2).sum(1).mean())
            scores[name].append((np.mean(d[0]), px, np.linalg.norm(fit.identity),
                                 np.mean(d[1])))
    print(f"faces68 {people}, {len(records)} people (one photo each), {missed} without a "
          "confident face; the AUTOMATIC points fitted, scored against the annotation")
    if overrides:
        print(f"point fit settings of the outline rows: {overrides}")
    print(f"{'point fit':>20s} {'jaw / eyes':>10s} {'p90':>6s} {'inner px':>8s} "
          f"{'jaw better':>10s} {'jaw change':>10s} {'||c||':>6s} {'jaw edge':>8s} {'p90':>6s} "
          f"{'better':>6s}")
    base = np.array(scores[next(iter(fits))])
    for name in fits:
        a = np.array(scores[name])
        change = a[:, 0] - base[:, 0]
        print(f"{name:>20s} {np.median(a[:, 0]):10.4f} {np.percentile(a[:, 0], 90):6.3f} "
              f"{np.median(a[:, 1]):8.2f} {np.mean(change < 0):10.2f} {np.median(change):+10.4f} "
              f"{np.median(a[:, 2]):6.2f} {np.median(a[:, 3]):8.4f} "
              f"{np.percentile(a[:, 3], 90):6.3f} {np.mean(a[:, 3] < base[:, 3]):6.2f}")
    if against in scores:
        ref = np.array(scores[against])
        print(f"against {against}, photo by photo: jaw change (median), share nearer; jaw edge "
              "the same; photos whose jaw changed")
        for name in fits:
            if name != against:
                a = np.array(scores[name])
                print(f"{name:>20s} {np.median(a[:, 0] - ref[:, 0]):+10.4f} "
                      f"{np.mean(a[:, 0] < ref[:, 0]):6.2f} "
                      f"{np.median(a[:, 3] - ref[:, 3]):+10.4f} {np.mean(a[:, 3] < ref[:, 3]):6.2f} "
                      f"{int(np.sum(a[:, 0] != ref[:, 0])):4d}")


def time_stage(runs=3, **overrides):
    """The stage's time on make demo's 1280x1024 photo (smoke eos_lfpw image_0010, its .pts):
    the point fit (balanced preset) then ``fit_synthesis`` with ``overrides``; wall, process
    CPU and thread CPU seconds, median of ``runs``."""
    from core.io.images import read_image
    smoke = ROOT.parent / "shared" / "data" / "smoke" / "eos_lfpw"
    config, _ = load_preset("balanced")
    model = load_model()
    colour = colour_model_or_standin(model)
    image = read_image(smoke / "image_0010.png")
    p68 = np.asarray(lm.read_pts(smoke / "image_0010.pts"), np.float64)
    inner = list(lm.POINTS)
    ids = model.landmarks68[inner]
    start = fit_landmarks(p68[inner], ids, model, config.fit)
    cfg = replace(config.synthesis, enabled=True, outline=False, **overrides)
    times = []
    for _ in range(runs):
        t = (time.perf_counter(), time.process_time(), time.thread_time())
        fit = fit_synthesis(image, start, p68[inner], ids, model, cfg,
                            expressions=config.fit.expressions, colour=colour)
        times.append([b - a for a, b in zip(t, (time.perf_counter(), time.process_time(),
                                                time.thread_time()))])
    wall, cpu, thread = np.median(times, 0)
    print(f"{image.shape[1]}x{image.shape[0]}, {overrides or 'the preset'}: wall {wall:.2f} s, "
          f"process CPU {cpu:.2f} s, thread CPU {thread:.2f} s (median of {runs}); "
          f"{fit.iterations} iterations, cost {fit.cost_start:.1f} -> {fit.cost:.1f}")


#: The regions of ``photometric``'s split, each a rule on the mean face's vertices.
REGIONS = ("eye sockets", "nasolabial", "cheeks", "forehead", "nose", "mouth and chin",
           "other")


def face_regions(model, vertices):
    """(n,) str: the region of each vertex id (``REGIONS``), from the model's landmarks on
    the mean face: eye sockets within 1.6 cm of an eye point (36-47); nasolabial within
    0.7 cm of the segment from a nostril's outer point (31, 35) to its mouth corner (48,
    54), both moved 0.8 cm outwards (the fold beside the nose wing and the mouth); forehead above the brows' highest point (17-26) plus 0.5 cm; the nose within 1 cm
    of the bridge and the nose's points (27-35); mouth and chin below the nostrils' base
    (33) less 0.5 cm inside the mouth corners' width plus 1 cm; cheeks the rest between the
    brows and the mouth corners' height; in that order of precedence."""
    X = model.mean[np.asarray(vertices)].astype(np.float64)
    L = model.mean[model.landmarks68].astype(np.float64)

    def near(ids, r):
        return np.min([np.linalg.norm(X - L[j], axis=1) for j in ids], 0) < r

    def seg(a, b, r):
        out = np.array([0.8 * np.sign(L[a, 0]), 0.0, 0.0])
        p, q = L[a] + out, L[b] + out
        t = np.clip((X - p) @ (q - p) / ((q - p) @ (q - p)), 0, 1)
        return np.linalg.norm(X - (p + t[:, None] * (q - p)), axis=1) < r

    out = np.full(len(X), "other", object)
    half = abs(L[54, 0] - L[48, 0]) / 2 + 1.0
    rules = [("eye sockets", near(range(36, 48), 1.6)),
             ("nasolabial", seg(31, 48, 0.7) | seg(35, 54, 0.7)),
             ("forehead", X[:, 1] > L[17:27, 1].max() + 0.5),
             ("nose", near(range(27, 36), 1.0)),
             ("mouth and chin", (X[:, 1] < L[33, 1] - 0.5) & (np.abs(X[:, 0] - L[51, 0]) < half)),
             ("cheeks", (X[:, 1] < L[17:27, 1].max() + 0.5) & (X[:, 1] > L[48, 1] - 1.0))]
    taken = np.zeros(len(X), bool)
    for name, rule in rules:
        out[rule & ~taken] = name
        taken |= rule
    return out


def robust_rms(residuals):
    """The residuals' (n,3) robust RMS per channel: 1.4826 times the median absolute
    residual of each channel (the RMS of a Gaussian), averaged over the channels."""
    r = np.asarray(residuals, np.float64)
    return float(np.mean(1.4826 * np.median(np.abs(r), 0))) if len(r) >= 10 else float("nan")


def _colour(directory):
    """The colour model of ``directory`` (a colour.npz/.json there), or the installed one."""
    if directory:
        from core.model.colour import load_colour_model
        return load_colour_model(Path(directory))
    return None


def photometric(count, people="calibration", modes=("off", "ambient", "transfer", "relative"),
                colour_dir=None, **overrides):
    """What each light model explains of real photos: faces68 people (one photo each, the
    first ``count``; or the smoke photos with 68 points), the point fit to the 51 inner
    points (the balanced preset's), then the colour coefficients and the light alone fitted
    at that shape and pose (``SynthesisConfig(enabled=True, shape=False)``) with each
    ``SynthesisConfig.occlusion`` mode of ``modes`` ("mode" or "mode@DIR": with the colour
    model of DIR); the same sampled skin for all (the samples depend on the shape and pose
    only).  Printed per mode: the photometric residual's robust RMS per channel (linear
    RGB, ``robust_rms``) over the samples, median over the photos; the paired median change
    against the first mode and the share of photos it lowers; and the same split by region
    of the face (``face_regions``).  ``colour_dir``: the colour model's directory of the
    modes without their own (None: the installed one)."""
    from core.io.images import read_image
    config, _ = load_preset("balanced")
    model = load_model()
    default = _colour(colour_dir) or colour_model_or_standin(model)
    runs = []
    for entry in modes:
        mode, _, where = entry.partition("@")
        runs.append((entry, mode, _colour(where) if where else default))
    records = _one_photo_a_person(people, count)
    inner = list(lm.POINTS)
    ids = model.landmarks68[inner]
    names = ("all",) + REGIONS
    table = {e: {k: [] for k in names} for e in modes}
    for r in records:
        image = read_image(r.image)
        q = np.asarray(r.points68, np.float64)[inner]
        start = fit_landmarks(q, ids, model, config.fit)
        line = []
        for entry, mode, colour in runs:
            cfg = replace(config.synthesis, enabled=True, shape=False, outline=False,
                          occlusion=mode, **overrides)
            fit = fit_synthesis(image, start, q, ids, model, cfg,
                                expressions=config.fit.expressions, colour=colour)
            where = face_regions(model, fit.samples)
            table[entry]["all"].append(robust_rms(fit.residuals))
            for k in REGIONS:
                table[entry][k].append(robust_rms(fit.residuals[where == k]))
            line.append(f"{mode} {table[entry]['all'][-1]:.4f}")
        print(f"  {Path(r.image).name[:28]:28s} " + ", ".join(line), flush=True)
    what = "smoke photos, 68 points" if people == "smoke" else f"faces68 {people}"
    print(f"{what}, {len(records)} photos; the light and colour fitted at the point fit's shape"
          + (f"; {overrides}" if overrides else "") + (f"; colour {colour_dir}" if colour_dir else ""))
    print("robust RMS per channel (linear RGB), median over photos; [paired median change "
          f"against {modes[0]}, share of photos lower]")
    print(f"{'region':16s} " + " ".join(f"{e[-26:]:>26s}" for e in modes))
    for k in names:
        base = np.array(table[modes[0]][k])
        cells = []
        for e in modes:
            a = np.array(table[e][k])
            ok = np.isfinite(a) & np.isfinite(base)
            d = a[ok] - base[ok]
            cells.append(f"{np.nanmedian(a):.4f} [{np.median(d):+.4f} {np.mean(d < 0):.2f}]"
                         if ok.any() else "-")
        print(f"{k:16s} " + " ".join(f"{c:>26s}" for c in cells))


def photos_main():
    ap = argparse.ArgumentParser(description=photos.__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, required=True)
    ap.add_argument("--people", choices=("validation", "calibration", "smoke"),
                    default="validation")
    ap.add_argument("--automatic", action="store_true",
                    help="the point fits to the automatic points (jaw_photos), not the "
                         "analysis-by-synthesis weights")
    ap.add_argument("--outline-net", default=None, metavar="DIR",
                    help="with --automatic: the outline network's weights directory ('off': "
                         "not run; default: as the preset runs it)")
    ap.add_argument("--weights", default="0,300,1000,3000",
                    help="image weights, comma separated (0: the point fit alone)")
    ap.add_argument("--weight-field", default="image_weight",
                    help="the SynthesisConfig field --weights sets (e.g. ratio_weight)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a SynthesisConfig field (a Python literal), repeatable")
    ap.add_argument("--fit", action="append", default=[], metavar="NAME=VALUE",
                    help="with --automatic: a LandmarkFitConfig field (a Python literal, or a "
                         "bare word for a string) for the outline rows, repeatable")
    ap.add_argument("--rows", default=None,
                    help="with --automatic: comma list of the rows to run (default: all)")
    ap.add_argument("--point-vertices", choices=("model", "measured"), default="model",
                    help="with --automatic: the vertices the found points are fitted on "
                         "(core.landmarks.vertices)")
    ap.add_argument("--found-points", action="store_true",
                    help="with the weights: the points found in the photo (inner and outline) "
                         "start and feed the fits, as the default path runs them; the "
                         "annotation only scores (photos' found)")
    ap.add_argument("--photometric", action="store_true",
                    help="what each light model explains (photometric): the residual of the "
                         "light and colour fitted at the point fit's shape")
    ap.add_argument("--colour", default=None, metavar="DIR",
                    help="with --photometric or the weights: a colour model's directory "
                         "(colour.npz/.json; default: the installed one)")
    ap.add_argument("--occlusion", default="off,ambient,transfer,relative",
                    help="with --photometric: the SynthesisConfig.occlusion modes, comma list; "
                         "mode@DIR: that mode with the colour model of DIR")
    ap.add_argument("--jaw-edges", action="store_true",
                    help="with --automatic: move the outline onto the photo's colour steps "
                         "(core.landmarks.jaw_edges) before the fits")
    ap.add_argument("--against", default=None, metavar="ROW",
                    help="with --automatic: also compare every row with this one photo by "
                         "photo (e.g. preset)")
    args = ap.parse_args()
    if args.photos == 0:
        return time_stage(**literals(args.set))
    if args.photometric:
        return photometric(args.photos, args.people, tuple(args.occlusion.split(",")),
                           args.colour, **literals(args.set))
    if args.automatic:
        if args.people == "smoke":
            ap.error("--automatic runs on faces68's validation or calibration people")
        return jaw_photos(args.photos, args.people, outline_net=args.outline_net,
                          overrides=literals(args.fit),
                          rows=args.rows.split(",") if args.rows else None,
                          point_vertices=args.point_vertices, jaw_edges=args.jaw_edges,
                          against=args.against)
    if args.found_points and args.people == "smoke":
        ap.error("--found-points runs on faces68's validation or calibration people")
    overrides = literals(args.set)
    photos(args.photos, [float(w) for w in args.weights.split(",")], args.people,
           args.weight_field, args.colour, args.found_points, **overrides)


if __name__ == "__main__":
    if "--photos" in sys.argv:
        photos_main()
    else:
        main()
