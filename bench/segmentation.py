"""How well the photo's segmentation finds the face: faces68's validation people.

    .venv/bin/python bench/segmentation.py [--every 10] [--method auto|grabcut|numpy]
        [--iterations 2] [--megapixels 0.1] [--people validation|training]

For every ``--every``-th validation face (``core.training.datasets.person_split``), the head
is fitted to the 51 annotated inner points as the pipeline fits a given .pts
(``core.pipeline.INNER_FIT``), its occluding parts projected give the silhouette, and
``core.texture.segmentation.segment_photo`` segments the photo, seeded by those 51 points
(their convex hull is its certain face).  Scored against the face region of all 68 annotated
points (the convex hull of the jaw line and the brows, larger than the seed: the cheeks,
jaw and chin beyond the inner points are the segmentation's to find): the intersection over
union of that polygon with the segmentation's face skin, the share of the polygon labelled
background (or clothing), the share labelled occluder (glasses frames, sought with the
annotated brows and eyes; most of these people wear none), and the segmentation's time per
face (CPU seconds).  ``--iterations`` / ``--megapixels`` set ``SegmentationConfig``'s (a
preset's cheaper settings); ``--people training`` scores the training people instead, to
choose settings on.  Printed: medians and the 10th percentile of the overlap, the mean
background share, the occluder share, the time.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.fitting import fit_landmarks  # noqa: E402
from core.io.images import read_image  # noqa: E402
from core.landmarks import points as lm  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.pipeline import INNER_FIT  # noqa: E402
from core.texture.extraction import OCCLUDERS  # noqa: E402
from core.texture.rendering import rasterize  # noqa: E402
from core.texture.photo import EYES  # noqa: E402
from core.texture.segmentation import (BACKGROUND, CLOTHING, OCCLUDER, SKIN,  # noqa: E402
                                       SegmentationConfig, _convex_hull, _inside_polygon,
                                       segment_photo)
from core.training.datasets import faces68, person_split  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--method", default="auto")
    ap.add_argument("--iterations", type=int, default=SegmentationConfig.iterations)
    ap.add_argument("--megapixels", type=float, default=SegmentationConfig.megapixels)
    ap.add_argument("--people", default="validation", choices=("validation", "training"))
    args = ap.parse_args()
    model = load_model()
    config = replace(SegmentationConfig(), method=args.method, iterations=args.iterations,
                     megapixels=args.megapixels)
    train, val = person_split(faces68())
    val = train if args.people == "training" else val
    val = val[::args.every]
    tri_mat = model.face_material[model.triangle_face]
    occ = model.triangles[np.isin(tri_mat, [model.material_names.index(n) for n in OCCLUDERS])]
    inner_ids = model.landmarks68[list(lm.POINTS)]
    ious, backs, occluded, times, methods = [], [], [], [], set()
    for record in val:
        image = read_image(record.image)
        h, w = image.shape[:2]
        p68 = np.asarray(record.points68, np.float64)
        inner = p68[list(lm.POINTS)]
        fit = fit_landmarks(inner, inner_ids, model, INNER_FIT)
        head = rasterize(fit.pose.transform(model.shape(fit.identity, fit.expression)), occ,
                         w, h).mask
        up = (fit.pose.rotation[0, 1], -fit.pose.rotation[1, 1])
        t = time.process_time()
        seg = segment_photo(image, head, inner, config, up, p68[list(EYES)])
        times.append(time.process_time() - t)
        methods.add(seg.method)
        labels = seg.full_labels()
        ys, xs = np.mgrid[0:h, 0:w]
        region = _inside_polygon(_convex_hull(p68[:27]), xs, ys)
        face = labels == SKIN
        ious.append((face & region).sum() / max((face | region).sum(), 1))
        backs.append(np.isin(labels[region], (BACKGROUND, CLOTHING)).mean())
        occluded.append((labels[region] == OCCLUDER).mean())
    ious, backs, occluded = np.array(ious), np.array(backs), np.array(occluded)
    print(f"faces68 {args.people} faces: {len(ious)} (every {args.every}th), method "
          f"{', '.join(sorted(methods))}, {config.iterations} iterations, "
          f"{config.megapixels} megapixels")
    print(f"face polygon (68 points) vs the face-skin class: IoU median {np.median(ious):.3f}, "
          f"10th percentile {np.percentile(ious, 10):.3f}, mean {ious.mean():.3f}")
    print(f"share of the polygon labelled background or clothing: mean {100 * backs.mean():.1f}%, "
          f"worst {100 * backs.max():.1f}%")
    print(f"share of the polygon labelled occluder (glasses frames): mean "
          f"{100 * occluded.mean():.2f}%, worst {100 * occluded.max():.1f}%, faces with any "
          f"{(occluded > 0).sum()} of {len(occluded)}")
    print(f"segmentation time per face: median {np.median(times):.3f} s CPU, "
          f"max {np.max(times):.3f} s")


if __name__ == "__main__":
    main()
