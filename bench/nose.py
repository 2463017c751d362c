"""The nose tip: the conditional mean, the learned descent and the model's measures.

    OMP_NUM_THREADS=1 .venv/bin/python bench/nose.py [--every 3]
    OMP_NUM_THREADS=1 .venv/bin/python bench/nose.py --timing 20   # ~100 candidates a face

On the faces68 validation people (``person_split``; never trained on), every ``--every``-th
face.  Crops as ``bench/corners.py`` makes them (our detector's box holding the face, else
``reference_square`` of the annotation), the corner stages run as the reconstruction runs
them (``locate_in_image``: again in the square of the corners found); errors in the first
crop's pixels and as NME (over the true outer-eye-corner distance).  Nose tips:

- conditional mean: the conditional Gaussian's mean given the six corners;
- descent: the learned descent's nose tip (today's default);
- shape / paper / residual: ``core.landmarks.nose.choose_nose`` among the candidates (the
  3-px grid within Mahalanobis 1.1, and the descent's estimate) by ||c_shape||^2, by
  ||c_shape||^2 + ||c_colour||^2 (the paper's), or by that plus the colour residual, the
  colour fitted on the nose region; ", centre": on the nose, cheeks and upper lip;
- oracle: the candidate nearest the truth (what any choice among them can reach).

Each from the corners found automatically and from the annotated ones (then the descent is
run from the annotated corners; the candidates are those of the annotated corners).  With the
automatic corners also: the yaw of the pipeline's fit (the 51 descent points with that nose
tip, eta 0.36, expressions) against the same fit to the 51 annotated points
(``bench/pose.py``), and the time to score all candidates of a face (shape term, colour
term; medians).  ``--timing N``: only the time, on N faces, with the candidates of a
wider ellipse (Mahalanobis 2.5: about 100 a face, the paper's count; ours at 1.1 are fewer,
the conditional spread in our crops being smaller).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.detection.crop import crop_square  # noqa: E402
from core.detection.detection import crop_face, detect_faces  # noqa: E402
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.io.imageops import to_grey  # noqa: E402
from core.landmarks.descent import POINTS  # noqa: E402
from core.landmarks.locating import CornerConfig, load_corner_models, locate_in_image  # noqa: E402
from core.landmarks.nose import (NoseChoiceConfig, NoseConfig, choose_nose,  # noqa: E402
                                 nose_candidates)
from core.landmarks.points import NAMES  # noqa: E402
from core.model.camera import euler_from_rotation  # noqa: E402
from core.model.colour import load_colour_model  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.training.corner_data import reference_square  # noqa: E402
from core.training.datasets import faces68, person_split  # noqa: E402
from core.training.face_boxes import matching_detection  # noqa: E402

METHODS = ("conditional mean", "descent", "shape", "paper", "residual", "paper, centre",
           "residual, centre", "oracle")


def yaw(points, ids, model):
    fit = fit_landmarks(points, ids, model,
                        LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS))
    return euler_from_rotation(fit.pose.rotation)[1]


def noses(image_crop, corners, descent_nose, mean, candidates, truth, model, cm):
    """Per method the nose tip (2,) in image_crop's px, and the choice's seconds."""
    ch = choose_nose(image_crop, corners, descent_nose, candidates, NoseChoiceConfig(),
                     model, cm)
    wide = choose_nose(image_crop, corners, descent_nose, candidates,
                       NoseChoiceConfig(region="centre"), model, cm)
    out = {"conditional mean": mean, "descent": np.asarray(descent_nose)}
    for m in ("shape", "paper", "residual"):
        out[m] = ch.candidates[int(np.argmin(ch.scores(m)))]
    for m in ("paper", "residual"):
        out[m + ", centre"] = wide.candidates[int(np.argmin(wide.scores(m)))]
    out["oracle"] = ch.candidates[int(np.argmin(np.linalg.norm(ch.candidates - truth, axis=1)))]
    return out, ch.seconds + wide.seconds[1:], len(ch.candidates)


def timing(recs, model, cm, models):
    """Median seconds of the shape and colour terms for about 100 candidates a face."""
    secs, counts = [], []
    for rec in recs:
        truth = np.array([rec.points[n] for n in NAMES], float)
        image = read_image(rec.image)
        used, found = locate_in_image(image, crop_square(image, *reference_square(truth[:6])),
                                      CornerConfig(), models)
        nc = nose_candidates(found.points[:6], models.nose, NoseConfig(threshold=2.5))
        for cfg in (NoseChoiceConfig(), NoseChoiceConfig(region="centre")):
            ch = choose_nose(used.image, found.points[:6], found.points[6], nc.candidates, cfg,
                             model, cm)
            secs.append(ch.seconds)
        counts.append(len(ch.candidates))
    secs = np.array(secs).reshape(len(recs), 2, 2)
    print(f"{len(recs)} faces, candidates a face: median {int(np.median(counts))}; shape term "
          f"{1000 * np.median(secs[:, 0, 0]):.1f} ms, colour term {1000 * np.median(secs[:, 0, 1]):.1f} ms "
          f"(nose region), {1000 * np.median(secs[:, 1, 1]):.1f} ms (centre); medians")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=3)
    ap.add_argument("--timing", type=int, default=0, help="only time N faces, ~100 candidates each")
    args = ap.parse_args()
    model = load_model()
    cm = load_colour_model()
    models = load_corner_models()
    _, val = person_split(faces68())
    if args.timing:
        return timing(val[::args.every][:args.timing], model, cm, models)
    recs = val[::args.every]
    inner_ids = model.landmarks68[list(POINTS)]
    err = {k: {m: [] for m in METHODS} for k in ("auto", "annotated")}
    yaw_err = {m: [] for m in METHODS}
    corner_nme, iods, secs, counts = [], [], [], []
    t_all = time.time()
    for i, rec in enumerate(recs):
        truth = np.array([rec.points[n] for n in NAMES], float)
        image = read_image(rec.image)
        det = matching_detection(detect_faces(image), truth[:6])
        first = crop_face(image, det) if det is not None else crop_square(image, *reference_square(truth[:6]))
        used, found = locate_in_image(image, first, CornerConfig(), models)
        # Scored in the first crop's pixels (as bench/corners.py scores).
        to_first = lambda p: first.from_original(used.to_original(np.asarray(p).reshape(-1, 2)))
        t_first = first.from_original(truth)
        iod = np.linalg.norm(t_first[3] - t_first[0])
        iods.append(iod)
        corner_nme.append(np.linalg.norm(to_first(found.points[:6]) - t_first[:6], axis=1).mean() / iod)
        t_used = used.from_original(truth)
        got, s, n = noses(used.image, found.points[:6], found.points[6], found.nose.mean,
                          found.nose.candidates, t_used[6], model, cm)
        secs.append(s), counts.append(n)
        ref_yaw = yaw(np.asarray(rec.points68)[list(POINTS)], inner_ids, model)
        for m, p in got.items():
            err["auto"][m].append(np.linalg.norm(to_first(p)[0] - t_first[6]))
            pts = found.descent.positions.copy()
            pts[6] = p
            yaw_err[m].append(abs(yaw(used.to_original(pts), inner_ids, model) - ref_yaw))
        # From the annotated corners: the descent run from them, their candidates.
        d = models.descent.run(to_grey(used.image), t_used[:6], CornerConfig().descent)
        nc = nose_candidates(t_used[:6], models.nose)
        got, _, _ = noses(used.image, t_used[:6], d.positions[6], nc.mean, nc.candidates,
                          t_used[6], model, cm)
        for m, p in got.items():
            err["annotated"][m].append(np.linalg.norm(to_first(p)[0] - t_first[6]))
        if (i + 1) % 25 == 0:
            print(f"  {i + 1}/{len(recs)} faces, {time.time() - t_all:.0f} s", flush=True)
    iods = np.array(iods)
    print(f"\nfaces68 validation people, every {args.every}-th face: {len(recs)} faces; "
          f"six corners (automatic) NME {np.mean(corner_nme):.4f} for every method "
          f"(the nose choice does not move them); candidates per face: median "
          f"{int(np.median(counts))} (with the descent's)")
    print(f"{'nose tip':18s} {'auto px':>8s} {'auto med':>9s} {'auto NME':>9s} "
          f"{'annot px':>9s} {'annot NME':>10s} {'|dyaw| deg':>10s} {'dyaw>10':>8s}")
    for m in METHODS:
        a, b = np.array(err["auto"][m]), np.array(err["annotated"][m])
        y = np.array(yaw_err[m])
        print(f"{m:18s} {a.mean():8.2f} {np.median(a):9.2f} {np.mean(a / iods):9.4f} "
              f"{b.mean():9.2f} {np.mean(b / iods):10.4f} {y.mean():10.2f} {np.mean(y > 10):8.1%}")
    secs = np.array(secs)
    print(f"\ntime for all candidates of a face (median): shape term {1000 * np.median(secs[:, 0]):.1f} ms, "
          f"colour term {1000 * np.median(secs[:, 1]):.1f} ms (nose region), "
          f"{1000 * np.median(secs[:, 2]):.1f} ms (centre)")


if __name__ == "__main__":
    main()
