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

from ..landmarks.plausibility import normalise_configurations
from ..landmarks.locating import WEIGHTS_NAME, WEIGHTS_VERSION
from ..landmarks.points import IBUG68_MIRROR
from ..landmarks.refinement import REFERENCE, window_patches
from ..landmarks.regression import RegressionConfig, regress_corners
from ..io.storage import WEIGHTS_DIR, save_weights
from .corner_data import (FACES68_OFFSET, MIRROR, build_crops, cover_eye, mirror_crops,
                          square_points)
from .corner_models import CornerClassifier, RegressorArrays, fit_gaussian
from .datasets import faces68, person_split

COMMAND = "python -m core.training.corners"

#: Hyper-parameters chosen by the person-wise cross-validation (see the weights' JSON).
REGRESSION = dict(gamma=0.01 * 81 / 49, ridge=0.1, window=7, scale=0.1)
REGRESSION_FACES = 2400
SVM = dict(components=64, C=10.0, gamma_scale=0.5)
SVM_FACES = 1200


def training_set(seed=0, ibug68=False, convention=False):
    """Grey crops (n, 200, 200) uint8, points (n, 7, 2) crop px, person ids (n,) of the
    training people: every face twice, jittered, the second copy mirrored.  With ``ibug68``
    the points are all 68 of the iBUG annotation (n, 68, 2) instead of the seven; with
    ``convention`` too, those 68 are moved to the model's convention
    (``core.training.convention.to_model_convention``; the crops stay the same)."""
    train, _ = person_split(faces68())
    ga, pa, sa = build_crops(train, np.random.default_rng(seed), FACES68_OFFSET, tag="A")
    gb, pb, sb = build_crops(train, np.random.default_rng(seed + 1), FACES68_OFFSET, tag="B")
    mirror = MIRROR
    if ibug68:
        p68 = np.array([r.points68 for r in train], np.float64) + FACES68_OFFSET
        if convention:
            from .convention import to_model_convention
            p68 = to_model_convention(p68)
        pa, pb, mirror = square_points(p68, sa), square_points(p68, sb), IBUG68_MIRROR
    gb, pb = mirror_crops(gb, pb, mirror)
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


OTHERS = ([2, 3, 4, 5], [0, 1, 4, 5])      # the corners not under eye 0 / eye 1


def occlusion_ratio(model, grey, points):
    """Mean error of the four uncovered corners with one eye covered over the same without
    cover (regression alone; the worse of the two eyes)."""
    clean = regression_estimates(model, grey)
    ratios = []
    for eye, others in enumerate(OTHERS):
        covered = regression_estimates(model, cover_eye(grey, points[:, :6], eye))
        e0 = np.linalg.norm(clean[:, others] - points[:, others], axis=-1).mean()
        e1 = np.linalg.norm(covered[:, others] - points[:, others], axis=-1).mean()
        ratios.append(e1 / e0)
    return max(ratios)


def cv_regression(grey, points, people, faces=1200, held_out=300, log=print,
                  max_occlusion_ratio=1.3):
    """Person-wise hold-out (fold 0 of 3 folds of the training people) over a small grid.

    The choice is the most accurate setting whose occlusion ratio (one eye covered, the
    worse eye, on 80 held-out jittered crops) stays below ``max_occlusion_ratio``: the
    regressors' redundancy is the point of Sec. 2.2, and large windows (k / s >= 90 crop
    pixels, i.e. k >= 9 at s = 0.1) nearly all see the cover.  (1.3 on
    these jittered crops; the target, < 1.25 on un-jittered validation crops with the
    whole pipeline, is checked by tests/core/test_corners.py.)
    """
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
        occ = occlusion_ratio(m, grey[te[:80]], points[te[:80]])
        rows.append(dict(hp, faces=len(tr), bin_vote_px=float(err.mean()),
                         median_vote_px=float(med.mean()), occlusion_ratio=float(occ),
                         seconds=round(time.time() - t, 1)))
        log(json.dumps(rows[-1]))
        return err.mean(), occ

    g7, g9 = 0.01 * 81 / 49, 0.01
    grid = [dict(gamma=0.05, ridge=1.0, window=9, scale=0.1)]          # the paper's values
    grid += [dict(gamma=g, ridge=r, window=9, scale=0.1) for g, r in ((g9, 0.1), (2 * g9, 0.1))]
    grid += [dict(gamma=0.01 * 81 / 121, ridge=0.1, window=11, scale=0.1)]
    grid += [dict(gamma=g, ridge=r, window=7, scale=0.1)
             for g, r in ((g7, 0.1), (2 * g7, 0.1), (g7 / 2, 0.1), (g7, 0.03), (g7, 1.0))]
    grid += [dict(gamma=0.01 * 81 / 64, ridge=0.1, window=8, scale=0.1),
             dict(gamma=g7, ridge=0.1, window=7, scale=0.15)]
    best = None
    for hp in grid:
        e, occ = run(**hp)
        if occ < max_occlusion_ratio and (best is None or e < best[0]):
            best = (e, hp)
    return dict(best[1]), rows


def svm_samples(grey, points, corner, rng, positives=4, negatives=12, exclude=9):
    """Training windows for the SVM of ``corner`` (an image-left corner), Section 2.4:
    positives with the reference point within the 3x3 around the truth, negatives in the
    25x25 around it but outside the central ``exclude`` x ``exclude`` (paper: 9x9).  Returns (patches (n, 961), labels (n,))."""
    d = np.arange(-12, 13)
    dx, dy = np.meshgrid(d, d)
    ring = (np.abs(dx) > exclude // 2) | (np.abs(dy) > exclude // 2)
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


def train_classifiers(grey, points, C=1.0, gamma_scale=1.0, seed=12, log=None,
                      exclude=9):
    """The three image-left SVMs from crops and their mirror images: {corner: estimator}."""
    g2, p2 = left_side_views(grey, points)
    out = {}
    for corner in (0, 1, 4):
        t = time.time()
        x, y = svm_samples(g2, p2, corner, np.random.default_rng(seed + corner),
                           exclude=exclude)
        clf = CornerClassifier(components=SVM["components"], C=C, gamma_scale=gamma_scale)
        out[corner] = clf.fit(x, y)
        if log:
            log(f"svm {corner}: {len(y)} windows, {len(clf.support_vectors_)} SVs, "
                f"{time.time() - t:.0f} s")
    return out


def pipeline_estimates(grey, reg_model, classifiers, prior, alpha=4.0):
    """The six corners (n, 6, 2) crop px by regression + refinement + configuration, with
    SVM estimators ``classifiers`` ({corner: CornerClassifier})."""
    from ..landmarks.plausibility import PlausibilityConfig, choose_configuration
    from ..landmarks.refinement import refine_corners
    models = {c: e.model(REFERENCE[c]) for c, e in classifiers.items()}
    cfg = PlausibilityConfig(alpha=alpha)
    est = []
    for g in grey:
        r = regress_corners(g, reg_model).positions
        ref = refine_corners(g, r, models)
        est.append(choose_configuration([ref.blob_points(c) for c in range(6)], prior,
                                        cfg).positions)
    return np.array(est)


def pipeline_error(grey, points, reg_model, classifiers, prior, alpha=4.0):
    """Mean six-corner error (crop px) of regression + refinement + configuration."""
    est = pipeline_estimates(grey, reg_model, classifiers, prior, alpha)
    return float(corner_error(est, points).mean())


def _holdout(grey, points, people, reg_hp, held_out):
    """The person-wise hold-out of the pipeline CVs (fold 0): training and held-out indices,
    a regression model fitted on 1200 training faces and the configuration prior."""
    from ..landmarks.plausibility import CornerPrior
    fold = person_folds(people)
    tr = np.nonzero(fold != 0)[0]
    te = np.nonzero(fold == 0)[0]
    te = te[subsample(len(te), held_out, 4)]
    rtr = tr[subsample(len(tr), 1200, 1)]
    reg = RegressorArrays(**reg_hp).fit(grey[rtr], points[rtr, :6]).model()
    prior = CornerPrior(*fit_gaussian(normalise_configurations(points[tr, :6])))
    return tr, te, reg, prior


def cv_svm(grey, points, people, reg_hp, log=print, faces=600, held_out=120):
    """Person-wise hold-out (fold 0) of the SVMs' C and kernel width, judged by the error
    of the whole pipeline (regression + refinement + configuration) on held-out people."""
    tr, te, reg, prior = _holdout(grey, points, people, reg_hp, held_out)
    str_ = tr[subsample(len(tr), faces, 3)]
    rows, best = [], None
    for C, gs in ((1.0, 1.0), (10.0, 1.0), (1.0, 2.0), (10.0, 0.5)):
        t = time.time()
        clfs = train_classifiers(grey[str_], points[str_], C, gs)
        err = pipeline_error(grey[te], points[te], reg, clfs, prior)
        rows.append(dict(C=C, gamma_scale=gs, faces=len(str_), pipeline_px=err,
                         support_vectors=[len(c.support_vectors_) for c in clfs.values()],
                         seconds=round(time.time() - t, 1)))
        log(json.dumps(rows[-1]))
        if best is None or err < best[0]:
            best = (err, C, gs)
    return dict(C=best[1], gamma_scale=best[2]), rows


def cv_configuration(grey, points, people, log=print, held_out=150):
    """Person-wise hold-out (fold 0) of Eq. 1's alpha and of PlausibilityConfig.average
    (run-time settings: they need no retraining), with the chosen hyper-parameters."""
    from ..landmarks.plausibility import PlausibilityConfig, choose_configuration
    from ..landmarks.refinement import refine_corners
    tr, te, reg, prior = _holdout(grey, points, people, REGRESSION, held_out)
    str_ = tr[subsample(len(tr), 600, 3)]
    clfs = train_classifiers(grey[str_], points[str_], SVM["C"], SVM["gamma_scale"])
    models = {c: e.model(REFERENCE[c]) for c, e in clfs.items()}
    settings = [(a, k) for a in (2.0, 4.0, 8.0) for k in (1, 5, 20)]
    err = np.zeros(len(settings))
    for g, p in zip(grey[te], points[te]):
        ref = refine_corners(g, regress_corners(g, reg).positions, models)
        blobs = [ref.blob_points(c) for c in range(6)]
        for i, (a, k) in enumerate(settings):
            h = choose_configuration(blobs, prior, PlausibilityConfig(alpha=a, average=k))
            err[i] += np.linalg.norm(h.positions - p[:6], axis=1).mean() / len(te)
    rows = [dict(alpha=a, average=k, pipeline_px=float(e)) for (a, k), e in zip(settings, err)]
    for r in rows:
        log(json.dumps(r))
    return rows


def train(out_dir=WEIGHTS_DIR, cv=False, log=print, regression_faces=REGRESSION_FACES,
          svm_faces=SVM_FACES):
    t0 = time.time()
    grey, points, people = training_set()
    log(f"{len(grey)} training crops ({len(np.unique(people))} person copies) "
        f"in {time.time() - t0:.0f} s")
    cv_rows = {}
    reg_hp = dict(REGRESSION)
    svm_hp = dict(C=SVM["C"], gamma_scale=SVM["gamma_scale"])
    if cv:
        reg_hp, cv_rows["regression"] = cv_regression(grey, points, people, log=log)
        svm_hp, cv_rows["svm"] = cv_svm(grey, points, people, reg_hp, log=log)
        log(f"chosen regression {reg_hp}, SVM {svm_hp}")

    t = time.time()
    idx = subsample(len(grey), regression_faces, 10)
    reg = RegressorArrays(**reg_hp).fit(grey[idx], points[idx, :6])
    log(f"regression: {len(idx)} faces, {time.time() - t:.0f} s")

    # Dual coefficients as int16 with one scale per window and output: 6x more precise
    # than float16 at the same size (mean change of a window's prediction ~0.01 px).
    coef_scale = np.abs(reg.dual_coef_).max(axis=1, keepdims=True) / 32767
    arrays = {"regression_images": reg.images_.astype(np.float16),
              "regression_dual_coef_q": np.round(reg.dual_coef_ / coef_scale).astype(np.int16),
              "regression_dual_coef_scale": coef_scale.astype(np.float32),
              "regression_target_mean": reg.target_mean_}
    t = time.time()
    sidx = subsample(len(grey), svm_faces, 11)
    clfs = train_classifiers(grey[sidx], points[sidx], svm_hp["C"], svm_hp["gamma_scale"],
                             log=log)
    svm_meta = {}
    for corner, clf in clfs.items():
        for key, value in (("mean", clf.mean_), ("basis", clf.basis_),
                           ("support_vectors", clf.support_vectors_),
                           ("dual_coef", clf.dual_coef_),
                           ("intercept", np.array(clf.intercept_)),
                           ("gamma", np.array(clf.gamma_))):
            arrays[f"svm{corner}_{key}"] = (value.astype(np.float16) if key in
                                            ("support_vectors", "basis") else value)
        svm_meta[str(corner)] = dict(gamma=clf.gamma_, support_vectors=len(clf.support_vectors_))
    log(f"svms: {time.time() - t:.0f} s")

    mean, cov = fit_gaussian(normalise_configurations(points[:, :6]))
    arrays["configuration_mean"], arrays["configuration_cov"] = mean, cov
    jmean, jcov = fit_gaussian(points.reshape(len(points), -1))
    arrays["nose_joint_mean"], arrays["nose_joint_cov"] = jmean, jcov

    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": "faces68 (YouTube Faces frames, Udacity P1_Facial_Keypoints annotation; "
                "research use), training people of core.training.datasets.person_split, "
                f"points shifted by {FACES68_OFFSET.tolist()} px (annotation bias), each face "
                "twice through the shipped detector's crop (jittered +-2% position, +-5% scale; "
                "corner_data.reference_square where the detector misses), the second mirrored",
        "command": COMMAND + (" --cv" if cv else ""),
        "crop": "core.detection.crop_face of the shipped detector's box "
                "(core.training.corner_data.build_crops)",
        "regression": dict(reg_hp, faces=len(idx)),
        "svm": dict(svm_meta, **svm_hp, components=SVM["components"], faces=svm_faces),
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
    ap.add_argument("--regression-faces", type=int, default=REGRESSION_FACES)
    ap.add_argument("--svm-faces", type=int, default=SVM_FACES)
    ap.add_argument("--cv-configuration", action="store_true",
                    help="only cross-validate the run-time settings of Eq. 1, then stop")
    args = ap.parse_args(argv)
    if args.cv_configuration:
        cv_configuration(*training_set(), log=lambda s: print(s, flush=True))
        return 0
    train(args.out, args.cv, lambda s: print(s, flush=True), args.regression_faces,
          args.svm_faces)


if __name__ == "__main__":
    sys.exit(main())
