"""Seconds per face of the corner stages as the reconstruction runs them, with and without the test-time averaging.

    OMP_NUM_THREADS=1 .venv/bin/python bench/corner_speed.py [--faces 10] [--runs 3]

``core.landmarks.locating.locate_in_image`` (two passes, the last one mirrored) on ``--faces``
faces68 calibration people (``person_split`` of the training people, 0.15, salt
likeness-calibration; never the validation people) in the shipped detector's crops, for the
default config, with the mirror off and the last step once (``CornerConfig.mirror``,
``DescentConfig.repeat_last``: as before session 10) and with the mirror alone off; and with
the corner network after it (``CornerConfig.cnn``, weights from ``--cnn-weights``, default
core/weights, when there are any; where the file holds an ensemble, also its first network
alone, ``CnnConfig.members`` 1).  Prints
the median over ``--runs`` rounds of the calling thread's CPU seconds (less sensitive to the
machine's load than wall time) and of the wall seconds, and the load average.  The models are
loaded and one face run once before timing.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.detection.detection import crop_face, detect_faces  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.landmarks.cnn import CnnConfig  # noqa: E402
from core.landmarks.descent import DescentConfig  # noqa: E402
from core.io.storage import WEIGHTS_DIR  # noqa: E402
from core.landmarks.locating import CornerConfig, load_corner_models, locate_in_image  # noqa: E402
from core.landmarks.points import NAMES  # noqa: E402
from core.training.corner_data import reference_square  # noqa: E402
from core.detection.crop import crop_square  # noqa: E402
from core.training.datasets import calibration_split  # noqa: E402
from core.training.face_boxes import matching_detection  # noqa: E402

CONFIGS = {"default (mirror, last step twice)": CornerConfig(),
           "no mirror, last step once (before)": CornerConfig(mirror=False,
                                                               descent=DescentConfig(repeat_last=0)),
           "no mirror, last step twice": CornerConfig(mirror=False)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=10)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cnn-weights", default=None, metavar="DIR",
                    help="directory of cnn.npz for the corner network's row")
    args = ap.parse_args()
    if args.cnn_weights or (WEIGHTS_DIR / "cnn.npz").is_file():
        from core.landmarks.cnn import load_cnn_model
        n = len(load_cnn_model(args.cnn_weights).members)
        CONFIGS[f"default + corner network ({n})"] = CornerConfig(
            cnn=CnnConfig(enabled=True, weights_dir=args.cnn_weights))
        if n > 1:
            CONFIGS["default + its first network"] = CornerConfig(
                cnn=CnnConfig(enabled=True, members=1, weights_dir=args.cnn_weights))
    calibration = calibration_split()[1]
    models = load_corner_models()
    cases = []
    for rec in calibration[3::50][:args.faces]:
        image = read_image(rec.image)
        truth = np.array([rec.points[n] for n in NAMES[:6]])
        det = matching_detection(detect_faces(image), truth)
        crop = crop_face(image, det) if det is not None else crop_square(image, *reference_square(truth))
        cases.append((image, crop))
    locate_in_image(*cases[0], CornerConfig(), models)
    cpu = {k: [] for k in CONFIGS}
    wall = {k: [] for k in CONFIGS}
    for _ in range(args.runs):
        for name, config in CONFIGS.items():
            for image, crop in cases:
                w, t = time.perf_counter(), time.thread_time()
                locate_in_image(image, crop, config, models)
                cpu[name].append(time.thread_time() - t)
                wall[name].append(time.perf_counter() - w)
    print(f"{len(cases)} faces x {args.runs} runs; load average {os.getloadavg()[0]:.1f}")
    print(f"{'config':36s} {'thread CPU s/face':>17s} {'wall s/face':>11s}")
    for name in CONFIGS:
        print(f"{name:36s} {np.median(cpu[name]):17.3f} {np.median(wall[name]):11.3f}")


if __name__ == "__main__":
    main()
