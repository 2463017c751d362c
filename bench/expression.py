"""Does fitting the expression keep a smile out of the face's shape?  Synthetic faces of the
model itself, where the truth is known.

    .venv/bin/python bench/expression.py [--faces 200] [--seed 1] [--noise 2.6]

Each face: identity coefficients c ~ N(0, 1) (all 100 modes), a scaled orthographic pose
(yaw within 30 degrees, pitch 15, roll 10; the outer eye corners about 80 px apart, as in
the 200x200 crop), and, for half of the faces, an expression: one to three of the common
ones (a smile, an open jaw, raised or lowered brows, closed eyes, a pucker, a frown, a wide
mouth), each at a weight uniform in 0.2..0.8.  The 51 points of the automatic fit
(``core.landmarks.descent.POINTS``) are projected and moved by Gaussian noise of ``--noise`` px per
coordinate (2.6: a mean distance of 3.3 px, the corner stages' error on faces68's
validation people), then fitted as the pipeline fits them (eta 0.36) without expressions
and with the observable ones (``core.fitting.OBSERVABLE_EXPRESSIONS``) at several means of
their exponential prior.  Printed: the neutral face's error (the fitted identity's shape
against the true identity's, mean vertex distance over the model's narrow_face region, mm,
in model coordinates, no alignment), the posed face's error (identity and expression), and
the mean absolute error of the expression weights, separately for the neutral and the
expressive faces.  The prior mean (0.3) was chosen on --seed 0; report another seed.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.model.camera import Pose, rotation_from_euler  # noqa: E402
from core.landmarks.points import POINTS  # noqa: E402
from core.fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402

#: The expressions drawn (each a list of shapes moved together).
COMMON = [("mouthSmile_L", "mouthSmile_R"), ("jawOpen",), ("browInnerUp_L", "browInnerUp_R"),
          ("browDown_L", "browDown_R"), ("eyeBlink_L", "eyeBlink_R"), ("mouthPucker",),
          ("mouthFrown_L", "mouthFrown_R"), ("mouthStretch_L", "mouthStretch_R"),
          ("browOuterUp_L", "browOuterUp_R"), ("mouthSmile_L",)]


def faces(model, n, rng):
    """n synthetic faces: (identity (K,), expression (E,), pose)."""
    names = list(model.expression_names)
    out = []
    for i in range(n):
        e = np.zeros(len(names))
        if i % 2:
            for k in rng.choice(len(COMMON), rng.integers(1, 4), replace=False):
                w = rng.uniform(0.2, 0.8)
                for name in COMMON[k]:
                    e[names.index(name)] = w
        R = rotation_from_euler(*rng.uniform([-15, -30, -10], [15, 30, 10]))
        out.append((rng.standard_normal(model.n_identity), e,
                    Pose(R, 8.5, np.array([100.0, 105.0]))))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=2.6)
    ap.add_argument("--means", default="0.1,0.3,1.0")
    args = ap.parse_args()
    model = load_model()
    rng = np.random.default_rng(args.seed)
    ids = model.landmarks68[list(POINTS)]
    region = model.region_vertices("narrow_face")
    base = LandmarkFitConfig(eta=0.36)
    variants = [("identity only (before)", base)] + [
        (f"+ expressions, prior mean {m:g}", replace(base, expressions=OBSERVABLE_EXPRESSIONS,
                                                     expression_mean=m))
        for m in map(float, args.means.split(","))]
    data = faces(model, args.faces, rng)
    noise = [rng.normal(0, args.noise, (len(ids), 2)) for _ in data]
    print(f"{args.faces} synthetic faces (half with an expression), seed {args.seed}, "
          f"noise {args.noise} px per coordinate, 51 points\n")
    print(f"{'fit':28s} {'neutral face mm':>16s} {'posed face mm':>14s} {'weights':>8s}"
          f" {'s/fit':>6s}")
    print(f"{'':28s} {'neu.':>7s} {'expr.':>8s} {'neu.':>6s} {'expr.':>7s} {'MAE':>8s}")
    for label, cfg in variants:
        rows, t0 = [], time.perf_counter()
        for (c, e, pose), dq in zip(data, noise):
            truth_id = model.shape(c)
            truth_posed = model.shape(c, e)
            q = pose.project(truth_posed[ids]) + dq
            fit = fit_landmarks(q, ids, model, cfg)
            shape = model.shape(fit.identity)
            posed = model.shape(fit.identity, fit.expression)
            rows.append((e.any(),
                         np.linalg.norm(shape[region] - truth_id[region], axis=1).mean() * 10,
                         np.linalg.norm(posed[region] - truth_posed[region], axis=1).mean() * 10,
                         np.abs(fit.expression - e).mean()))
        seconds = (time.perf_counter() - t0) / len(data)
        a = np.array(rows, float)
        ex = a[:, 0] > 0
        print(f"{label:28s} {a[~ex, 1].mean():7.2f} {a[ex, 1].mean():8.2f} "
              f"{a[~ex, 2].mean():6.2f} {a[ex, 2].mean():7.2f} {a[:, 3].mean():8.4f} "
              f"{seconds:6.3f}", flush=True)


if __name__ == "__main__":
    main()
