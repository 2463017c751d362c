"""Rolled heads: detection rate and corner accuracy when the photo is turned in its plane.

    OMP_NUM_THREADS=1 .venv/bin/python bench/roll.py [--every 4] [--angles 0,15,25,35,45] [--proposals hog]

The validation people of faces68 (never trained on), each photo turned about the face's
centre by each angle (alternately clockwise and anticlockwise; on a canvas that holds all
of it, the rest mid-grey), its annotation turned with it.  For the detector's search of
the image alone (``DetectionConfig(roll_angles=(), mirror=False)``, the paper's way) and
with the search of copies (the default: the mirror image and copies turned by -30 and +30
degrees, when the image itself holds no face of 0.9): the share of faces found (a box
that holds the six annotated corners, ``core.training.face_boxes.box_holds``, at
the detection's own angle), and, over the faces found, the six corners' NME (mean distance
over the annotated outer-eye-corner distance, against the annotation as is) after the
whole corner pipeline (``locate_in_image`` on ``crop_face``, as the reconstruction runs
it); the share of faces with NME above 0.10 among those found; and the detection's median
time.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.landmarks.locating import load_corner_models, locate_in_image  # noqa: E402
from core.detection import DetectionConfig, crop_face, detect_faces  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.training.datasets import faces68, person_split  # noqa: E402
from core.training.hog_detector import rolled_view  # noqa: E402
from core.training.hog_evaluation import holds_turned  # noqa: E402
from core.landmarks.points import IBUG68_CORNERS  # noqa: E402

SIX = list(IBUG68_CORNERS)


def turn(image, points, angle):
    """image (H, W, 3) turned by ``angle`` degrees about the points' centre (a face rolled by
    ``angle`` more), on a canvas that holds all of it, the rest mid-grey; and the points
    (n, 2) turned with it (``core.training.hog_detector.rolled_view``)."""
    return rolled_view(image, points, angle, border=(128, 128, 128), dtype=None)


#: Whether the detection (turned by its angle) holds the points, as box_holds judges an
#: upright one.
holds = holds_turned


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=4, help="use every n-th validation face")
    ap.add_argument("--angles", default="0,15,25,35,45", help="degrees the photos are turned")
    ap.add_argument("--proposals", default=DetectionConfig.proposals,
                    help="DetectionConfig.proposals: auto, haar, hog or cascade")
    args = ap.parse_args()
    _, val = person_split(faces68())
    val = val[::args.every]
    models = load_corner_models()
    configs = {"upright only": DetectionConfig(roll_angles=(), mirror=False,
                                               proposals=args.proposals),
               "with turned copies": DetectionConfig(proposals=args.proposals)}
    print(f"faces68 validation people: {len(val)} faces, every {args.every}-th\n")
    print(f"{'turned':>6s} {'search':20s} {'found':>6s} {'NME':>7s} {'NME>0.10':>9s} "
          f"{'detect s':>9s}")
    for k, angle in enumerate(float(a) for a in args.angles.split(",")):
        for name, config in configs.items():
            found, nme, secs = 0, [], []
            for i, rec in enumerate(val):
                sign = 1 if (i + k) % 2 == 0 else -1
                image, pts = turn(read_image(rec.image), rec.points68, sign * angle)
                t = time.perf_counter()
                dets = detect_faces(image, config)
                secs.append(time.perf_counter() - t)
                det = next((d for d in dets if holds(d, pts[SIX])), None)
                if det is None:
                    continue
                found += 1
                est = locate_in_image(image, crop_face(image, det), models=models)[1]
                est = est.points_original[:6]
                iod = np.linalg.norm(pts[45] - pts[36])
                nme.append(np.linalg.norm(est - pts[SIX], axis=1).mean() / iod)
            nme = np.array(nme)
            print(f"{angle:6.0f} {name:20s} {found / len(val):6.1%} "
                  f"{nme.mean() if len(nme) else np.nan:7.4f} "
                  f"{np.mean(nme > 0.10) if len(nme) else np.nan:9.1%} "
                  f"{statistics.median(secs):9.3f}", flush=True)


if __name__ == "__main__":
    main()
