"""Train the supervised-descent steps of the corners: ``python -m core.training.descent [--cv]``.

The same training crops as the corner stages (``core.training.corners.training_set``: the
training people of faces68 through the shipped detector's crops, twice, the second copy
mirrored, the annotation bias removed).  Each crop is used ``SAMPLES_PER_FACE`` times with
its six corners displaced from the annotation: a similarity transform about their mean
(rotation sigma 3 deg, scale sigma 5%), a common shift and per-corner noise (both sigma
``SIGMA`` px) — the spread of what the configuration stage leaves.  Step k is a ridge
regression from the descriptors at the current corners to the remaining displacement; the
samples then take that step and step k+1 is fitted where they land (SDM's training).

Makes ``core/weights/descent.npz`` + ``.json`` (under 1 MB).  ``--cv`` first compares ridge
strengths and noise levels on held-out training people (person-wise fold 0 of 3) and prints
the table; the validation people of faces68 are never used (``bench/corners.py`` scores them).
"""

import argparse
import json
import sys
import time

import numpy as np

from ..descent import WEIGHTS_NAME, WEIGHTS_VERSION, descriptors
from ..storage import WEIGHTS_DIR, save_weights
from .corners import person_folds, training_set

COMMAND = "python -m core.training.descent"

#: Coarse cell side of each step (crop px); the second scale of a step is half of it.
CELLS = (20, 16)
#: Displaced copies of each training crop.
SAMPLES_PER_FACE = 4
#: Common shift and per-corner noise, sigma in crop px.
SIGMA = 2.5
#: Rotation (radians) and relative scale sigma of the displacement's similarity transform.
ROTATION, SCALE = np.radians(3.0), 0.05
#: Ridge strength, relative to the number of samples (chosen with --cv).
RIDGE = 1e-3


def displace(corners, copies, rng, sigma=SIGMA):
    """(n, 6, 2) crop px -> (n, copies, 6, 2): a random similarity about each set's mean,
    a common shift and per-corner noise."""
    n = len(corners)
    centre = corners.mean(axis=1)[:, None, None]
    a = rng.normal(0, ROTATION, (n, copies))
    s = 1 + rng.normal(0, SCALE, (n, copies))
    rot = np.stack([np.stack([np.cos(a), -np.sin(a)], -1),
                    np.stack([np.sin(a), np.cos(a)], -1)], -2) * s[..., None, None]
    out = centre + np.einsum("nkij,npj->nkpi", rot, corners - centre[:, 0])
    return out + rng.normal(0, sigma, (n, copies, 1, 2)) + rng.normal(0, sigma, (n, copies, 6, 2))


def sample_descriptors(grey, shapes, cell):
    """grey (n, 200, 200), shapes (n, m, 6, 2) -> (n * m, F) float32."""
    return np.concatenate([descriptors(g.astype(np.float32), s, cell)
                           for g, s in zip(grey, shapes)])


def fit_ridge(x, y, ridge):
    """Ridge regression with an unpenalised offset: (weights (F, d), offset (d,))."""
    x = x.astype(np.float64)
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc = x - mx
    a = xc.T @ xc
    a[np.diag_indices_from(a)] += ridge * len(x)
    w = np.linalg.solve(a, xc.T @ (y - my))
    return w, my - mx @ w


class DescentSteps:
    """The learned steps (scikit-learn style: fit returns self, state ends in _).

    fit(grey (n, 200, 200), corners (n, 6, 2) crop px).
    """

    def __init__(self, cells=CELLS, ridge=RIDGE, sigma=SIGMA, copies=SAMPLES_PER_FACE, seed=0):
        self.cells = tuple(cells)
        self.ridge = ridge
        self.sigma = sigma
        self.copies = copies
        self.seed = seed

    def fit(self, grey, corners, log=None):
        corners = np.asarray(corners, np.float64)[:, :6]
        shapes = displace(corners, self.copies, np.random.default_rng(self.seed), self.sigma)
        self.weights_, self.offsets_, self.train_px_ = [], [], [self.error(shapes, corners)]
        for cell in self.cells:
            t = time.time()
            x = sample_descriptors(grey, shapes, cell)
            y = (corners[:, None] - shapes).reshape(len(x), 12)
            w, b = fit_ridge(x, y, self.ridge)
            shapes = shapes + (x @ w + b).reshape(shapes.shape)
            self.weights_.append(w.astype(np.float32))
            self.offsets_.append(b.astype(np.float32))
            self.train_px_.append(self.error(shapes, corners))
            if log:
                log(f"step cell {cell}: {len(x)} samples, training error "
                    f"{self.train_px_[-1]:.2f} px ({time.time() - t:.0f} s)")
        return self

    @staticmethod
    def error(shapes, corners):
        return float(np.linalg.norm(shapes - corners[:, None], axis=-1).mean())

    def predict(self, grey, shapes):
        """Run the steps from shapes (n, m, 6, 2): the final shapes (n, m, 6, 2)."""
        for cell, w, b in zip(self.cells, self.weights_, self.offsets_):
            x = sample_descriptors(grey, shapes, cell)
            shapes = shapes + (x @ w + b).reshape(shapes.shape)
        return shapes

    def arrays(self):
        return {"cells": np.array(self.cells, np.int64), "weights": np.array(self.weights_),
                "offsets": np.array(self.offsets_)}


def cross_validate(grey, points, people, log=print, faces=3000, held_out=600):
    """Person-wise hold-out (fold 0 of 3): held-out error from displaced annotations for a
    few ridge strengths and noise levels."""
    fold = person_folds(people)
    rng = np.random.default_rng(5)
    tr = rng.permutation(np.nonzero(fold != 0)[0])[:faces]
    te = rng.permutation(np.nonzero(fold == 0)[0])[:held_out]
    start = displace(points[te, :6], 1, np.random.default_rng(6))
    rows = []
    for ridge, sigma in ((1e-4, 2.5), (1e-3, 2.5), (1e-2, 2.5), (1e-3, 1.5), (1e-3, 4.0)):
        t = time.time()
        steps = DescentSteps(ridge=ridge, sigma=sigma).fit(grey[tr], points[tr])
        end = steps.predict(grey[te], start)
        rows.append(dict(ridge=ridge, sigma=sigma, faces=len(tr), held_out=len(te),
                         start_px=DescentSteps.error(start, points[te, :6]),
                         held_out_px=DescentSteps.error(end, points[te, :6]),
                         seconds=round(time.time() - t, 1)))
        log(json.dumps(rows[-1]))
    return rows


def train(out_dir=WEIGHTS_DIR, cv=False, log=print):
    t0 = time.time()
    grey, points, people = training_set()
    log(f"{len(grey)} training crops in {time.time() - t0:.0f} s")
    cv_rows = cross_validate(grey, points, people, log) if cv else []
    steps = DescentSteps().fit(grey, points, log)
    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": "the corner stages' training crops (core.training.corners.training_set: "
                "faces68 training people of person_split, research use, annotation bias "
                "removed, the shipped detector's crops, every face twice, once mirrored), "
                f"each displaced {steps.copies} times",
        "command": COMMAND + (" --cv" if cv else ""),
        "steps": dict(cells=list(steps.cells), ridge=steps.ridge, sigma=steps.sigma,
                      rotation_deg=float(np.degrees(ROTATION)), scale=SCALE,
                      copies=steps.copies),
        "metrics": {"training_seconds": round(time.time() - t0, 1),
                    "training_px_per_step": [round(e, 3) for e in steps.train_px_]},
        "cross_validation": cv_rows,
    }
    npz = save_weights(WEIGHTS_NAME, steps.arrays(), meta, out_dir)
    log(f"wrote {npz} ({npz.stat().st_size / 1e6:.2f} MB) in {time.time() - t0:.0f} s")
    return npz


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--cv", action="store_true", help="compare ridge strengths and noise first")
    ap.add_argument("--out", default=str(WEIGHTS_DIR), help="weights directory")
    args = ap.parse_args(argv)
    train(args.out, args.cv, lambda s: print(s, flush=True))


if __name__ == "__main__":
    sys.exit(main())
