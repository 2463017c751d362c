"""Train the corner stages: ``python -m core.training.corners [--cv] [--out DIR]``.

From ``../shared/data/faces68`` (research use; read in place, never copied): the training
people of ``person_split`` (the validation people are never seen), each face cut twice with
jittered reference squares, the second copy mirrored.  Makes ``core/weights/corners.npz``
+ ``.json``: the six regressor arrays (Sec. 2.2), three SVMs (Sec. 2.3), the Gaussian prior
of configurations (Eq. 1) and the joint Gaussian of corners and nose tip (Sec. 2.3, end).

``--cv`` first runs the person-wise cross-validation of the regression hyper-parameters
(gamma, ridge, k, s) and of the SVMs' C and gamma, and prints the table.
"""

import argparse
import json
import sys
import time

import numpy as np

from ..configuration import normalise_configurations
from ..corners import WEIGHTS_NAME, WEIGHTS_VERSION
from ..crop import REFERENCE_SIZE
from ..refinement import REFERENCE, SVM_SOURCE, WINDOW, window_patches
from ..regression import RegressionConfig, regress_corners
from ..storage import WEIGHTS_DIR, save_weights
from .corner_data import FACES68_OFFSET, build_crops, mirror_crops
from .corner_models import CornerClassifier, RegressorArrays, fit_gaussian
from .datasets import faces68, person_split

COMMAND = "python -m core.training.corners"

#: Hyper-parameters chosen by the person-wise cross-validation (see the weights' JSON).
REGRESSION = dict(gamma=0.05, ridge=1.0, window=9, scale=0.1)
REGRESSION_FACES = 2400
SVM = dict(components=64, C=1.0)
SVM_FACES = 1500


def training_set(seed=0):
    """Grey crops (n, 200, 200) uint8, points (n, 7, 2) crop px, person ids (n,) of the
    training people: every face twice, jittered, the second copy mirrored."""
    train, _ = person_split(faces68())
    ga, pa, _ = build_crops(train, np.random.default_rng(seed), FACES68_OFFSET, tag="A")
    gb, pb, _ = build_crops(train, np.random.default_rng(seed + 1), FACES68_OFFSET, tag="B")
    gb, pb = mirror_crops(gb, pb)
    people = np.array([r.person for r in train])
    return (np.concatenate([ga, gb]), np.concatenate([pa, pb]),
            np.concatenate([people, np.char.add(people, "~mirror")]))


def corner_error(estimate, truth):
    """Mean Euclidean distance over the six corners, crop px: (n, 6, 2) -> (n,)."""
    return np.linalg.norm(np.asarray(estimate)[:, :6] - np.asarray(truth)[:, :6], axis=-1).mean(-1)


def person_folds(people, folds=3, seed=0):
    """Fold index (n,) per sample, by person (a mirrored copy goes with its original)."""
    base = np.array([p.split("~")[0] for p in people])
    names = np.unique(base)
    order = np.random.default_rng(seed).permutation(len(names))
    fold_of = dict(zip(names[order], np.arange(len(names)) % folds))
    return np.array([fold_of[p] for p in base])


def subsample(n, m, seed):
    idx = np.random.default_rng(seed).permutation(n)
    return np.sort(idx[:m])


def regression_estimates(model, grey, config=RegressionConfig()):
    return np.array([regress_corners(g, model, config).positions for g in grey])


def cv_regression(grey, points, people, faces=1200, held_out=300, log=print):
    """Person-wise hold-out (fold 0 of 3 folds of the training people) over a small grid."""
    fold = person_folds(people)
    tr = np.nonzero(fold != 0)[0]
    te = np.nonzero(fold == 0)[0]
    tr = tr[subsample(len(tr), faces, 1)]
    te = te[subsample(len(te), held_out, 2)]
    rows = []

    def run(**hp):
        t = time.time()
        m = RegressorArrays(**hp).fit(grey[tr], points[tr, :6]).model()
        err = corner_error(regression_estimates(m, grey[te]), points[te])
        med = corner_error(regression_estimates(m, grey[te], RegressionConfig("median")),
                           points[te])
        rows.append(dict(hp, faces=len(tr), bin_vote_px=float(err.mean()),
                         median_vote_px=float(med.mean()), seconds=round(time.time() - t, 1)))
        log(json.dumps(rows[-1]))
        return err.mean()

    best = None
    for window, scale in ((9, 0.1), (7, 0.1), (11, 0.1), (9, 0.15), (13, 0.15)):
        e = run(gamma=0.05 * 81 / window ** 2, ridge=1.0, window=window, scale=scale)
        if best is None or e < best[0]:
            best = (e, window, scale)
    _, window, scale = best
    g0 = 0.05 * 81 / window ** 2
    best = (best[0], g0, 1.0)
    for gamma, ridge in ((g0 / 2, 1.0), (g0 * 2, 1.0), (g0, 0.1), (g0, 3.0)):
        e = run(gamma=gamma, ridge=ridge, window=window, scale=scale)
        if e < best[0]:
            best = (e, gamma, ridge)
    return dict(gamma=best[1], ridge=best[2], window=window, scale=scale), rows


def svm_samples(grey, points, corner, rng, positives=4, negatives=12):
    """Training windows for the SVM of ``corner`` (an image-left corner), Section 2.4:
    positives with the reference point within the 3x3 around the truth, negatives in the
    25x25 around it but outside the central 9x9.  Returns (patches (n, 961), labels (n,))."""
    d = np.arange(-12, 13)
    dx, dy = np.meshgrid(d, d)
    ring = (np.abs(dx) > 4) | (np.abs(dy) > 4)
    ring = np.stack([dx[ring], dy[ring]], 1)
    near = np.stack(np.meshgrid(np.arange(-1, 2), np.arange(-1, 2)), -1).reshape(-1, 2)
    patches, labels = [], []
    for g, p in zip(grey, points):
        truth = np.round(p[corner]).astype(np.int64)
        pos = truth + near[rng.choice(len(near), positives, replace=False)]
        neg = truth + ring[rng.choice(len(ring), negatives, replace=False)]
        pts = np.concatenate([pos, neg])
        patches.append(window_patches(g.astype(np.float32), pts[:, 0], pts[:, 1],
                                      REFERENCE[corner]))
        labels.append(np.r_[np.ones(positives), np.zeros(negatives)])
    return np.concatenate(patches), np.concatenate(labels).astype(np.int64)


def left_side_views(grey, points):
    """Every face and its mirror image, so the three image-left SVMs see all six corners."""
    gm, pm = mirror_crops(grey, points)
    return np.concatenate([grey, gm]), np.concatenate([points, pm])


def cv_svm(grey, points, people, log=print, faces=600):
    """Person-wise hold-out accuracy of the SVMs (balanced) over C, for each corner."""
    fold = person_folds(people)
    tr = np.nonzero(fold != 0)[0]
    te = np.nonzero(fold == 0)[0]
    tr = tr[subsample(len(tr), faces, 3)]
    te = te[subsample(len(te), 300, 4)]
    rows = []
    best = {}
    for corner in (0, 1, 4):
        xtr, ytr = svm_samples(grey[tr], points[tr], corner, np.random.default_rng(5))
        xte, yte = svm_samples(grey[te], points[te], corner, np.random.default_rng(6))
        for C in (1.0, 10.0):
            t = time.time()
            clf = CornerClassifier(components=SVM["components"], C=C).fit(xtr, ytr)
            s = clf.model(REFERENCE[corner]).decision_function(xte)
            acc = 0.5 * ((s > 0)[yte == 1].mean() + (s <= 0)[yte == 0].mean())
            rows.append(dict(corner=corner, C=C, balanced_accuracy=float(acc),
                             support_vectors=len(clf.support_vectors_),
                             seconds=round(time.time() - t, 1)))
            log(json.dumps(rows[-1]))
            if corner not in best or acc > best[corner][0]:
                best[corner] = (acc, C)
    return {c: v[1] for c, v in best.items()}, rows


def train(out_dir=WEIGHTS_DIR, cv=False, log=print):
    t0 = time.time()
    grey, points, people = training_set()
    log(f"{len(grey)} training crops ({len(np.unique(people))} person copies) "
        f"in {time.time() - t0:.0f} s")
    cv_rows = {}
    reg_hp = dict(REGRESSION)
    svm_c = {0: SVM["C"], 1: SVM["C"], 4: SVM["C"]}
    if cv:
        reg_hp, cv_rows["regression"] = cv_regression(grey, points, people, log=log)
        svm_c, cv_rows["svm"] = cv_svm(grey, points, people, log=log)
        log(f"chosen regression {reg_hp}, SVM C {svm_c}")

    t = time.time()
    idx = subsample(len(grey), REGRESSION_FACES, 10)
    reg = RegressorArrays(**reg_hp).fit(grey[idx], points[idx, :6])
    log(f"regression: {len(idx)} faces, {time.time() - t:.0f} s")

    arrays = {"regression_images": reg.images_.astype(np.float16),
              "regression_dual_coef": reg.dual_coef_.astype(np.float16),
              "regression_target_mean": reg.target_mean_}
    t = time.time()
    sidx = subsample(len(grey), SVM_FACES, 11)
    g2, p2 = left_side_views(grey[sidx], points[sidx])
    svm_meta = {}
    for corner in (0, 1, 4):
        x, y = svm_samples(g2, p2, corner, np.random.default_rng(12 + corner))
        clf = CornerClassifier(components=SVM["components"], C=svm_c[corner]).fit(x, y)
        for key, value in (("mean", clf.mean_), ("basis", clf.basis_),
                           ("support_vectors", clf.support_vectors_),
                           ("dual_coef", clf.dual_coef_),
                           ("intercept", np.array(clf.intercept_)),
                           ("gamma", np.array(clf.gamma_))):
            arrays[f"svm{corner}_{key}"] = (value.astype(np.float16) if key in
                                            ("support_vectors", "basis") else value)
        svm_meta[str(corner)] = dict(C=svm_c[corner], gamma=clf.gamma_, samples=len(y),
                                     support_vectors=len(clf.support_vectors_))
        log(f"svm {corner}: {len(y)} windows, {len(clf.support_vectors_)} SVs, "
            f"{time.time() - t:.0f} s")

    mean, cov = fit_gaussian(normalise_configurations(points[:, :6]))
    arrays["configuration_mean"], arrays["configuration_cov"] = mean, cov
    jmean, jcov = fit_gaussian(points.reshape(len(points), -1))
    arrays["nose_joint_mean"], arrays["nose_joint_cov"] = jmean, jcov

    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": "faces68 (YouTube Faces frames, Udacity P1_Facial_Keypoints annotation; "
                "research use), training people of core.training.datasets.person_split, "
                f"points shifted by {FACES68_OFFSET.tolist()} px (annotation bias), each face "
                "twice with jittered reference squares (position +-5%, scale +-10%), the second "
                "mirrored",
        "command": COMMAND + (" --cv" if cv else ""),
        "crop": "core.training.corner_data.reference_square (from annotated points, until "
                "the detector lands)",
        "regression": dict(reg_hp, faces=len(idx)),
        "svm": dict(svm_meta, components=SVM["components"], faces=SVM_FACES),
        "metrics": {"training_seconds": round(time.time() - t0, 1)},
        "cross_validation": cv_rows,
    }
    npz = save_weights(WEIGHTS_NAME, arrays, meta, out_dir)
    log(f"wrote {npz} ({npz.stat().st_size / 1e6:.1f} MB) in {time.time() - t0:.0f} s")
    return npz


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--cv", action="store_true", help="cross-validate hyper-parameters first")
    ap.add_argument("--out", default=str(WEIGHTS_DIR), help="weights directory")
    args = ap.parse_args(argv)
    train(args.out, args.cv, log=lambda s: print(s, flush=True))


if __name__ == "__main__":
    sys.exit(main())
