"""How far apart two annotations of the same point are in faces68: the floor under any corner
error measured against its annotation.

    .venv/bin/python bench/annotation_noise.py [--pairs 6]

faces68 holds several frames of each person's video, annotated frame by frame.  For pairs of
frames of one person (up to ``--pairs`` random pairs per person, all 282 people): a
similarity from the second frame's 68 annotated points to the first's starts an image
registration (OpenCV's ECC, Euclidean motion) of the second frame onto the first over a
patch around each eye and around the mouth (the region's points plus 0.35 outer-eye-corner
distances); the second frame's corners are mapped through that registration into the first
frame.  Where the two patches agree well (ECC correlation at least the row's threshold: the
same face, nearly the same pose and expression), the distance between the mapped corner
and the first frame's corner is the difference of two annotations of one image point, plus
what the registration misses.  For independent, isotropic annotation noise the mean of that
difference is sqrt(2) times the mean distance of one annotation from the true point, which
is what the table reports: as a share of the outer-eye-corner distance (NME) and in crop
pixels at the 200x200 crop's median outer-eye-corner distance (81 px: ``bench/corners.py``'s
unit).  Integer rounding of the annotation is part of it.  A corner estimate that were
exact would score about this against the annotation; errors add in quadrature, so an
estimate scoring E px against the annotation is about sqrt(E^2 - floor^2) px from the truth.
"""

import argparse
import itertools
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.io.images import read_image  # noqa: E402
from core.io.imageops import to_grey  # noqa: E402
from core.training.datasets import faces68  # noqa: E402

#: iBUG-68 indices of each registered region, and the corners (of our six) inside it.
REGIONS = {"right eye": ([36, 37, 38, 39, 40, 41], [36, 39]),
           "left eye": ([42, 43, 44, 45, 46, 47], [42, 45]),
           "mouth": (list(range(48, 60)), [48, 54])}
#: The patch around a region: its points' box plus this share of the outer-eye distance.
MARGIN = 0.35
#: The 200x200 crop's median outer-eye-corner distance (training crops), px.
CROP_EYE = 81.0
THRESHOLDS = (0.90, 0.95, 0.97)


def pair_differences(a, b):
    """(ECC correlation, region, |difference| / outer-eye distance) for the six corners of
    frame b mapped into frame a."""
    ga, gb = to_grey(read_image(a.image)), to_grey(read_image(b.image))
    pa, pb = a.points68, b.points68
    eye = np.linalg.norm(pa[45] - pa[36])
    start, _ = cv2.estimateAffinePartial2D(pb.astype(np.float32), pa.astype(np.float32),
                                           method=cv2.LMEDS)
    if start is None:
        return []
    warped = cv2.warpAffine(gb, start, ga.shape[::-1], flags=cv2.INTER_LINEAR)
    to_b = np.linalg.inv(np.vstack([start, [0, 0, 1]]))
    out = []
    for region, (idx, corners) in REGIONS.items():
        lo = np.maximum((pa[idx].min(0) - MARGIN * eye).astype(int), 0)
        hi = np.minimum((pa[idx].max(0) + MARGIN * eye).astype(int), ga.shape[::-1])
        if (hi - lo < (12, 8)).any():
            continue
        (x0, y0), (x1, y1) = lo, hi
        warp = np.eye(2, 3, dtype=np.float32)
        try:
            cc, warp = cv2.findTransformECC(
                ga[y0:y1, x0:x1], warped[y0:y1, x0:x1], warp, cv2.MOTION_EUCLIDEAN,
                (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-5), None, 3)
        except cv2.error:           # no convergence: not the same picture
            continue
        shift = np.array([[1, 0, x0], [0, 1, y0], [0, 0, 1]], float)
        # a's pixel -> the warped b's pixel (ECC's patch frame) -> b's pixel; inverted.
        a_to_b = to_b @ shift @ np.vstack([warp, [0, 0, 1]]) @ np.linalg.inv(shift)
        b_to_a = np.linalg.inv(a_to_b)
        for c in corners:
            q = b_to_a @ np.r_[pb[c], 1.0]
            out.append((cc, "eyes" if region != "mouth" else "mouth",
                        np.linalg.norm(q[:2] - pa[c]) / eye))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=6, help="random frame pairs per person")
    args = ap.parse_args()
    by_person = {}
    for r in faces68():
        by_person.setdefault(r.person, []).append(r)
    rng = np.random.default_rng(0)
    rows = []
    for person in sorted(by_person):
        frames = by_person[person]
        pairs = list(itertools.combinations(range(len(frames)), 2))
        rng.shuffle(pairs)
        for i, j in pairs[:args.pairs]:
            rows += pair_differences(frames[i], frames[j])
    cc = np.array([r[0] for r in rows])
    region = np.array([r[1] for r in rows])
    diff = np.array([r[2] for r in rows])
    print(f"faces68: {len(by_person)} people, {len(rows)} corner pairs registered\n")
    print(f"{'ECC >=':>6s} {'corners':8s} {'pairs':>6s} {'median diff NME':>15s} "
          f"{'noise NME':>9s} {'noise crop px':>13s}")
    for thr in THRESHOLDS:
        for name, sel in (("eyes", region == "eyes"), ("mouth", region == "mouth"),
                          ("all six", np.ones(len(rows), bool))):
            d = diff[sel & (cc >= thr)]
            noise = d.mean() / np.sqrt(2)
            print(f"{thr:6.2f} {name:8s} {len(d):6d} {np.median(d):15.4f} {noise:9.4f} "
                  f"{noise * CROP_EYE:13.2f}")


if __name__ == "__main__":
    main()
