"""Wrong boxes on face-free photos, calibration side: ``python -m core.training.hog_free``.

``Detector.detect`` (default copies: mirror image and turned copies, searched where no face
reaches ``copies_below``) on the face-free crop of each calibration person's photo
(``core.training.hog_lone.face_free``: bench/detection.py's ``face_free_crop``, the largest
rectangle away from the face), ``--people training`` the training people's (the faces68
training people less the calibration people; in-sample for the HOG filters' mined
negatives); the validation people are never read.  At each threshold t: the crops with a box
of p >= t and the boxes of p >= t (every box is wrong; a few are second, unannotated faces:
docs/detection.md, session 20), for the HOG path (``proposals="hog"``, module constants of
``core.detection.hog_proposals`` settable with ``--set NAME=VALUE``) and with ``--haar`` the
Haar path beside it (``proposals="haar"``, no second look: bench/detection.py's "Haar boxes +
SVM" column).  ``--hog-second-look [cascade|hog_below|none]``: the HOG path's second look where
it finds no face of ``DetectionConfig.second_look`` (``second_look_after`` "hog", "hog_below",
the default since session 25, or none; docs/detection.md, sessions 24 and 25).
"""

import argparse
import sys
import time

from ..detection.detection import DetectionConfig, load_detector, with_hog_look
from ..io.images import read_image
from .datasets import calibration_split
from .detector_common import add_hog_look_argument, constant_setting, constants, log
from .hog_lone import face_free

__all__ = ["THRESHOLDS", "free_crops", "count", "main"]

#: The thresholds reported (the detector's 0.1 and the copies' 0.5 among them).
THRESHOLDS = (0.1, 0.2, 0.5)


def free_crops(records):
    """[(record, crop (h, w, 3) uint8)] of the records' face-free crops (None ones left out)."""
    out = []
    for r in records:
        crop = face_free(read_image(r.image), r.points68)
        if crop is not None:
            out.append((r, crop))
    return out


def count(det, crops, config, thresholds=THRESHOLDS):
    """({str(t): (crops with a box of p >= t, boxes of p >= t)}, [[Detection]] per crop) of
    ``det.detect`` with ``config``'s threshold set to the lowest of ``thresholds``."""
    from dataclasses import replace
    loose = replace(config, threshold=min(thresholds))
    found = [det.detect(crop, loose) for _, crop in crops]
    return {str(t): (sum(any(d.score >= t for d in f) for f in found),
                     sum(sum(d.score >= t for d in f) for f in found)) for t in thresholds}, found


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m core.training.hog_free",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--people", choices=("calibration", "training"), default="calibration")
    ap.add_argument("--set", type=constant_setting, action="append", default=[],
                    metavar="NAME=VALUE", help="a core.detection.hog_proposals constant")
    ap.add_argument("--haar", action="store_true", help="the Haar path beside it")
    ap.add_argument("--cnn", default=None, metavar="DIR",
                    help="read the verifier (--set HOG_CNN=...) from DIR/face_cnn.npz")
    ap.add_argument("--list", action="store_true", help="list the HOG path's boxes of p >= 0.1")
    add_hog_look_argument(ap)
    args = ap.parse_args(argv)
    if args.cnn:
        from ..detection import face_cnn
        face_cnn.DIRECTORY = args.cnn
    fit, calib = calibration_split()
    crops = free_crops(calib if args.people == "calibration" else fit)
    det = load_detector()
    t0 = time.process_time()
    config = DetectionConfig(proposals="hog")
    if args.hog_second_look:
        config = with_hog_look(config, args.hog_second_look)
    with constants(dict(args.set)):
        figures, found = count(det, crops, config)
    log(f"{len(crops)} face-free crops of the {args.people} people, HOG path"
        f"{f', the {args.hog_second_look} second look' if args.hog_second_look else ''}, "
        f"settings {dict(args.set) or 'as shipped'}, {time.process_time() - t0:.1f} s CPU")
    for t, (n, boxes) in figures.items():
        print(f"HOG  p >= {t}: crops with a box {n} of {len(crops)}, boxes {boxes}")
    if args.list:
        for (r, _), f in zip(crops, found):
            for d in f:
                if d.score >= 0.1:
                    print(f"  {r.image.name}: p {d.score:.3f} decision {d.decision:+.3f} "
                          f"angle {d.angle:g} box {tuple(round(v) for v in d.box)}")
    if args.haar:
        figures, _ = count(det, crops, DetectionConfig(proposals="haar", second_look=None))
        for t, (n, boxes) in figures.items():
            print(f"Haar p >= {t}: crops with a box {n} of {len(crops)}, boxes {boxes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
