"""What a preset's corner settings cost: six-corner accuracy and time of the points as the
reconstruction finds them, per preset (or per named change of one).

    OMP_NUM_THREADS=1 .venv/bin/python bench/preset_corners.py [--every 6]
        [--people calibration|training|validation] [--presets fast,balanced] [--variants ...]

On faces68's people (``core.training.datasets.person_split``: the calibration people, 15% of
the training people by person with the salt ``likeness-calibration`` as
``core.training.point_noise`` keeps them, or all the training people, to choose settings on,
the corner stages and the descent trained on them as well; the validation people, never
trained on, to report once), in the pipeline's own crops
(``core.detection.crop_face`` of our detector's box that holds the annotated face; faces our
detector misses are left out and counted), ``core.landmarks.locating.locate_in_image`` with
each preset's ``corners`` (``core.presets.user_config``); ``--variants`` adds the first
preset's corners with one field changed each, ``name=field:value`` (e.g.
``one_pass=second_pass:false``, ``search13=refinement.search:13``).  Error: the six eye and
mouth corners' mean Euclidean distance as a share of the true outer-eye-corner distance
(NME, against the annotation as it is), mean and median, and the nose tip's in the same
unit; time: CPU seconds a face (median; the weights loaded once, not counted).
"""

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.detection.detection import crop_face, detect_faces  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.landmarks.locating import load_corner_models, locate_in_image  # noqa: E402
from core.landmarks.points import NAMES  # noqa: E402
from core.presets import user_config  # noqa: E402
from core.training.datasets import faces68, person_split  # noqa: E402
from core.training.face_boxes import matching_detection  # noqa: E402


def changed(corners, change):
    """``corners`` (CornerConfig) with ``field:value`` set (a dotted field reaches a nested
    stage's; the value read as JSON)."""
    path, value = change.split(":", 1)
    names = path.split(".")

    def put(config, names):
        if len(names) == 1:
            return replace(config, **{names[0]: json.loads(value)})
        return replace(config, **{names[0]: put(getattr(config, names[0]), names[1:])})
    return put(corners, names)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=6)
    ap.add_argument("--people", default="calibration",
                    choices=("calibration", "training", "validation"))
    ap.add_argument("--presets", default="fast,balanced")
    ap.add_argument("--variants", default="", help="name=field:value,... over the first preset")
    args = ap.parse_args()
    presets = args.presets.split(",")
    configs = {p: user_config(p).corners for p in presets}
    for v in filter(None, args.variants.split(",")):
        name, change = v.split("=", 1)
        configs[name] = changed(configs[presets[0]], change)
    train, val = person_split(faces68())
    calibration = person_split(train, validation_fraction=0.15, salt="likeness-calibration")[1]
    records = {"training": train, "validation": val,
               "calibration": calibration}[args.people][::args.every]
    models = load_corner_models()
    errors = {k: [] for k in configs}
    noses = {k: [] for k in configs}
    times = {k: [] for k in configs}
    missed = 0
    for rec in records:
        truth = np.array([rec.points.get(n, (np.nan, np.nan)) for n in NAMES], float)
        image = read_image(rec.image)
        det = matching_detection(detect_faces(image), truth[:6])
        if det is None:
            missed += 1
            continue
        crop = crop_face(image, det)
        eyes = np.linalg.norm(truth[3] - truth[0])
        for k, corners in configs.items():
            t = time.process_time()
            _, found = locate_in_image(image, crop, corners, models)
            times[k].append(time.process_time() - t)
            d = np.linalg.norm(found.points_original - truth, axis=1) / eyes
            errors[k].append(d[:6].mean())
            noses[k].append(d[6])
    n = len(records) - missed
    print(f"faces68 {args.people} people, every {args.every}th: {n} faces ({missed} missed by "
          "the detector, left out)")
    print(f"{'corners':12s} {'mean NME':>9s} {'median NME':>10s} {'nose NME':>9s} {'s/face':>7s}")
    for k in configs:
        e = np.array(errors[k])
        print(f"{k:12s} {e.mean():9.4f} {np.median(e):10.4f} {np.nanmean(noses[k]):9.4f} "
              f"{statistics.median(times[k]):7.3f}")
    base = np.array(errors[presets[0]])
    for k in list(configs)[1:]:
        diff = np.array(errors[k]) - base
        print(f"{k} - {presets[0]}: mean NME {diff.mean():+.4f} (paired se "
              f"{diff.std(ddof=1) / np.sqrt(len(diff)):.4f})")


if __name__ == "__main__":
    main()
