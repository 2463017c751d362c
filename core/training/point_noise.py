"""Each automatic point's noise, for the point fit's per-point weights (Eq. 21):
``python -m core.training.point_noise``.

On faces68's calibration people (a person split of the training people, 0.15, salt
``likeness-calibration``, as ``core.training.colour`` keeps them; the validation people of
``core.training.datasets.person_split`` are never read), each photo is searched as the
pipeline searches it (the detector's face holding the annotated corners, else the
annotation's reference square; the corner stages and the descent): its 51 inner points and
17 outline points.  The truth is the annotation in the model's convention
(``core.training.convention.to_model_convention`` after ``FACES68_OFFSET``, as the descent
was trained).  Each error (px) is turned into cm by the face's scale: the MAP fit's
(``core.fitting.fit_landmarks``, eta 0.36 with the observable expressions) to the annotated
inner points, px per cm.

Written per point (68, iBUG order): ``variance_cm2``, the mean squared error per coordinate
(half the mean squared distance, bias included: the fit sees it too); ``robust_cm2``, the
same from the median squared distance (a Gaussian's: median / (2 ln 2)), what a few failed
faces do not inflate; and, for the outline, ``normal_cm2``, the mean squared error across
the annotated jaw line (along the normal of the polyline at the point: dynamic
correspondence slides the point along the contour, so only this component stays in the
fit's residual).  The descent saw these people in training (only the validation people are
held out of it), so the figures are on the low side; ``docs/accuracy.md`` ("Face shape")
says how they were used.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

__all__ = ["measure", "add_relative", "main"]

COMMAND = "python -m core.training.point_noise"
OUT = Path(__file__).resolve().parent.parent / "model" / "tables" / "point_noise.json"


def _calibration_records(per_person):
    from .datasets import calibration_split
    calib = calibration_split()[1]
    seen, out = {}, []
    for r in calib:
        if seen.get(r.person, 0) < per_person:
            seen[r.person] = seen.get(r.person, 0) + 1
            out.append(r)
    return out


def _normals(points):
    """(17,2) unit normals of the polyline through points (17,2) at each point."""
    p = np.asarray(points, np.float64)
    t = np.empty_like(p)
    t[1:-1] = p[2:] - p[:-2]
    t[0], t[-1] = p[1] - p[0], p[-1] - p[-2]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-9)
    return np.stack([-t[:, 1], t[:, 0]], 1)


def measure(records, log=print):
    """Per face: errors (68, 2) cm (automatic - truth), normal error (17,) cm; and the
    faces' scales (px/cm)."""
    from ..detection.crop import crop_square
    from ..detection.detection import crop_face, detect_faces
    from ..fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
    from ..io.images import read_image
    from ..landmarks.locating import CornerConfig, load_corner_models, locate_in_image
    from ..landmarks.points import NAMES, POINTS
    from ..model.morphable_model import load_model
    from .convention import to_model_convention
    from .corner_data import FACES68_OFFSET, reference_square
    from .face_boxes import matching_detection
    model = load_model()
    models = load_corner_models()
    config = CornerConfig()
    fit = LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS)
    inner = list(POINTS)
    ids = model.landmarks68[inner]
    errors, normal, scales = [], [], []
    t0 = time.perf_counter()
    for k, rec in enumerate(records):
        image = read_image(rec.image)
        truth = to_model_convention(np.asarray(rec.points68, np.float64) + FACES68_OFFSET)
        corners = np.array([rec.points[n] for n in NAMES], float)
        det = matching_detection(detect_faces(image), corners)
        crop = (crop_face(image, det) if det is not None
                else crop_square(image, *reference_square(corners)))
        used, found = locate_in_image(image, crop, config, models)
        auto = np.empty((68, 2))
        auto[inner] = used.to_original(found.descent.positions)
        auto[:17] = used.to_original(found.descent.outline)
        s = fit_landmarks(truth[inner], ids, model, fit).pose.scale
        e = (auto - truth) / s
        errors.append(e)
        normal.append((e[:17] * _normals(truth[:17])).sum(1))
        scales.append(s)
        if log and (k + 1) % 25 == 0:
            log(f"  {k + 1}/{len(records)} faces, {time.perf_counter() - t0:.0f} s")
    return np.array(errors), np.array(normal), np.array(scales)


def add_relative(data):
    """Add ``relative`` to a measurement (the dict ``main`` writes): what the fit takes
    (``core.fitting.map_fit.measured_variance``), each variance over the inner points' mean
    variance: ``inner`` (51,) in ``POINTS`` order from ``variance_cm2``, and ``outline`` (17,)
    from ``normal_cm2`` (the outline's residual, once matched to the nearest contour vertex,
    is its component across the jaw line; its whole variance is on that one axis)."""
    from ..landmarks.points import POINTS
    v = np.asarray(data["variance_cm2"])
    ref = v[list(POINTS)].mean()
    data["relative"] = {
        "what": "variance over the inner points' mean variance (LandmarkFitConfig."
                "point_variance, outline_variance)",
        "inner": [round(float(x), 4) for x in v[list(POINTS)] / ref],
        "outline": [round(float(x), 4) for x in np.asarray(data["normal_cm2"]) / ref]}
    return data


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-person", type=int, default=3, help="photos of each person at most")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    records = _calibration_records(args.per_person)
    print(f"{len(records)} photos of {len({r.person for r in records})} calibration people")
    errors, normal, scales = measure(records)
    d2 = (errors ** 2).sum(2)                                   # (faces, 68) cm^2
    variance = d2.mean(0) / 2
    robust = np.median(d2, 0) / (2 * np.log(2))
    normal_var = (normal ** 2).mean(0)
    from ..landmarks.points import POINTS
    inner = list(POINTS)
    data = {
        "format": 1,
        "what": "each automatic point's squared error (cm^2 per coordinate) against faces68's "
                "annotation in the model's convention, iBUG 68 order, 0-based",
        "command": f"{COMMAND} --per-person {args.per_person}",
        "data": "faces68 calibration people (person_split of the training people, 0.15, salt "
                "likeness-calibration), research use; the descent trained on them",
        "faces": int(len(errors)),
        "people": int(len({r.person for r in records})),
        "median_scale_px_per_cm": float(np.median(scales)),
        "variance_cm2": [round(float(v), 5) for v in variance],
        "robust_cm2": [round(float(v), 5) for v in robust],
        "normal_cm2": [round(float(v), 5) for v in normal_var],
    }
    add_relative(data)
    Path(args.out).write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}")
    print(f"median scale {np.median(scales):.2f} px/cm")
    for name, v in (("variance", variance), ("robust", robust)):
        print(f"{name:9s} inner mean {v[inner].mean():.4f} cm^2 (sd {np.sqrt(v[inner].mean()):.3f}"
              f" cm), outline mean {v[:17].mean():.4f} (sd {np.sqrt(v[:17].mean()):.3f} cm)")
    print(f"outline across the jaw line: mean {normal_var.mean():.4f} cm^2")
    print("per point (iBUG index: variance / robust / normal):")
    for j in range(68):
        extra = f" / {normal_var[j]:.4f}" if j < 17 else ""
        print(f"  {j:2d}: {variance[j]:.4f} / {robust[j]:.4f}{extra}")


if __name__ == "__main__":
    main()
