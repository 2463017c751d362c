"""Six-corner accuracy and speed of the corner stages, with dlib's 68-point model for reference.

    OMP_NUM_THREADS=1 .venv/bin/python bench/corners.py [--every 1] [--sets faces68,smoke]

On the validation people of faces68 (``person_split``; never trained on) and on the
annotated ``smoke`` faces.  Crops: the pipeline's own, ``core.detection.crop_face`` of our
detector's box that holds the annotated face (where our detector misses it,
``reference_square`` of the annotated points stands in, with the same mean geometry; the
count is printed).  Errors: mean Euclidean distance of the six corners
in pixels of the 200x200 crop, and as a share of the true outer-eye-corner distance (NME);
beside them the mean nose-tip error in crop pixels (where the nose is annotated).
Methods: regression alone (Sec. 2.2), classification alone (SVMs searched in 61x61 around
the mean training position + Eq. 1: footnote 3), regression + refinement + configuration
("full", the paper's three stages), the same followed by the supervised descent steps
("descent", core/descent.py: the shipped default, run as the reconstruction runs it,
``core.landmarks.locating.locate_in_image``: once more in the square of the corners found, turned
upright by their roll; scored in the first crop's pixels), and
dlib's 68-point shape predictor on its own detector's box (the box nearest the annotated
face; upsampled once; when dlib finds no face, a box from the annotated points scaled like
dlib's median box).  Time: seconds per face, median, all stages together
(dlib: detection + prediction; the models are loaded once and not counted).

dlib is a benchmark-only dependency:  .venv/bin/pip install dlib-bin face-recognition-models
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.landmarks.locating import (CornerConfig, load_corner_models, locate_corners,  # noqa: E402
                          locate_in_image)
from core.landmarks.descent import DescentConfig  # noqa: E402
from core.detection.crop import crop_square  # noqa: E402
from core.detection.detection import crop_face, detect_faces  # noqa: E402
from core.training.face_boxes import matching_detection  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.landmarks.points import NAMES  # noqa: E402
from core.training.corner_data import FACES68_OFFSET, reference_square  # noqa: E402
from core.training.datasets import faces68, person_split, smoke_faces  # noqa: E402

IBUG_SEVEN = [36, 39, 42, 45, 48, 54, 30]      # the six corners, then the nose tip
METHODS = ("regression", "classification", "full", "descent", "dlib")


def load_dlib():
    try:
        import dlib
        import face_recognition_models as frm
    except ImportError as exc:
        return None, f"dlib row skipped: {exc}. Install the benchmark-only dependency with " \
                     "`.venv/bin/pip install dlib-bin face-recognition-models`."
    return (dlib, dlib.get_frontal_face_detector(),
            dlib.shape_predictor(frm.pose_predictor_model_location())), ""


def dlib_corners(dl, image, truth):
    """Six corners and the nose tip (7, 2) original px by dlib, and whether its detector
    found the face."""
    dlib, detector, predictor = dl
    dets = list(detector(image, 1))
    centre = truth.mean(axis=0)
    found = bool(dets)
    if dets:
        box = min(dets, key=lambda b: (b.center().x - centre[0]) ** 2 + (b.center().y - centre[1]) ** 2)
        inside = box.left() <= centre[0] <= box.right() and box.top() <= centre[1] <= box.bottom()
        found = inside
    if not found:
        # dlib's box is about 2.0 face extents wide, centred 0.2 extents below the corners'
        # mean (measured on faces68 detections); 'extent' as in reference_square.
        c, side = reference_square(truth)
        side = side / 2.4 * 2.0
        c = truth.mean(axis=0) + [0, 0.2 * side / 2.0]
        box = dlib.rectangle(int(c[0] - side / 2), int(c[1] - side / 2),
                             int(c[0] + side / 2), int(c[1] + side / 2))
    shape = predictor(image, box)
    return np.array([[shape.part(i).x, shape.part(i).y] for i in IBUG_SEVEN], float), found


def evaluate(records, methods, dl, models, rng=None):
    """Per method: estimates (n, 6, 2) crop px and seconds (n,); plus the true corners
    (n, 6, 2) crop px, the crops' zoom (n,) and how often dlib's detector missed."""
    est = {m: [] for m in methods}
    secs = {m: [] for m in methods}
    truths, zooms, misses, ours_missed = [], [], 0, 0
    off = DescentConfig(steps=0)
    configs = {"regression": CornerConfig(stages="regression", descent=off),
               "classification": CornerConfig(stages="classification", descent=off),
               "full": CornerConfig(stages="full", descent=off),
               "descent": CornerConfig(stages="full")}
    for rec in records:
        truth = np.array([rec.points.get(n, (np.nan, np.nan)) for n in NAMES], float)
        image = read_image(rec.image)
        det = matching_detection(detect_faces(image), truth[:6])
        if det is None or rng is not None:
            ours_missed += det is None
            crop = crop_square(image, *reference_square(truth[:6], rng))
        else:
            crop = crop_face(image, det)
        truths.append(crop.from_original(truth))
        zooms.append(crop.zoom)
        for m in methods:
            t = time.perf_counter()
            if m == "dlib":
                e, found = dlib_corners(dl, image, truth[:6])
                misses += not found
                e = crop.from_original(e)
            elif m == "descent":           # as the reconstruction runs it (upright re-crop)
                e = crop.from_original(locate_in_image(image, crop, configs[m],
                                                       models)[1].points_original)
            else:
                e = locate_corners(crop, configs[m], models).points
            secs[m].append(time.perf_counter() - t)
            est[m].append(e)
    if ours_missed:
        print(f"(our detector missed {ours_missed} of {len(records)} faces: reference squares)")
    return ({m: (np.array(est[m]), np.array(secs[m])) for m in methods}, np.array(truths),
            np.array(zooms), misses)


def table(name, results, truth, misses=0, select=None):
    select = np.ones(len(truth), bool) if select is None else np.asarray(select)
    truth = truth[select]
    iod = np.linalg.norm(truth[:, 3] - truth[:, 0], axis=1)
    print(f"\n{name}: {len(truth)} faces" + (f" (dlib's detector missed {misses}; those use "
                                            "a box from the annotated points)" if misses else ""))
    print(f"{'method':16s} {'mean px':>8s} {'median px':>9s} {'mean NME':>9s} "
          f"{'median NME':>10s} {'NME>0.10':>9s} {'nose px':>8s} {'s/face':>7s}")
    for m, (est, secs) in results.items():
        err = np.linalg.norm(est[select, :6] - truth[:, :6], axis=2).mean(axis=1)
        nme = err / iod
        nose = np.linalg.norm(est[select, 6] - truth[:, 6], axis=1)
        nose = np.nanmean(nose) if np.isfinite(nose).any() else np.nan
        print(f"{m:16s} {err.mean():8.2f} {np.median(err):9.2f} {nme.mean():9.4f} "
              f"{np.median(nme):10.4f} {np.mean(nme > 0.10):9.1%} {nose:8.2f} "
              f"{statistics.median(secs[select]):7.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=1, help="use every n-th face (faster)")
    ap.add_argument("--sets", default="faces68,smoke")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--jitter", type=int, default=None, metavar="SEED",
                    help="jitter the crops like training (+-5%% position, +-10%% scale) to "
                         "imitate a detector's variation")
    ap.add_argument("--weights", default=None, help="directory of corners.npz (default: core/weights)")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    dl = None
    if "dlib" in methods:
        dl, why = load_dlib()
        if dl is None:
            print(why)
            methods.remove("dlib")
    models = load_corner_models(args.weights)
    print(f"corner weights: {models.meta.get('command')}; data: {models.meta.get('data')[:60]}...")
    sets = args.sets.split(",")
    rng = None if args.jitter is None else np.random.default_rng(args.jitter)
    if rng is not None:
        print(f"crops jittered (seed {args.jitter}): +-5% position, +-10% scale")
    if "faces68" in sets:
        _, val = person_split(faces68())
        val = val[::args.every]
        res, truth, zoom, misses = evaluate(val, methods, dl, models, rng)
        table("faces68 validation people (truth: the faces68 annotation as is)", res, truth,
              misses)
        # The same estimates against the annotation moved by the README's bias (crop px).
        table("faces68 validation people (truth moved by the annotation bias "
              f"{FACES68_OFFSET.tolist()} original px)", res,
              truth + FACES68_OFFSET * zoom[:, None, None])
    if "smoke" in sets:
        smoke = [r for r in smoke_faces() if all(n in r.points for n in NAMES[:6])]
        smoke = smoke[::args.every]
        res, truth, _, misses = evaluate(smoke, methods, dl, models, rng)
        table("smoke (all annotated faces with six corners)", res, truth, misses)
        sources = np.array([r.source for r in smoke])
        for source in sorted(set(sources)):
            note = " (points made by dlib's own predictor)" if source == "dlib_examples" else ""
            table(f"  smoke / {source}{note}", res, truth, select=sources == source)


if __name__ == "__main__":
    main()
