"""Train the face detector shipped in core/weights/detector.npz: ``python -m core.training.detector``.

Data (read in place from ../shared/data, never copied; see its README):
- positives: faces68 faces of the *training* people of ``person_split`` (the validation
  people are never seen), cut as 19x19 windows framed by the eye and mouth centres (the CBCL
  framing, below), jittered in scale and position and mirrored; plus the CBCL train faces;
- negatives: the CBCL train non-faces, random windows of the faces68 training photos that
  do not overlap the face (any scale, including parts of the face), and hard negatives mined
  by scanning those photos with the cascade trained so far (bootstrapping, Sung & Poggio);
- calibration: a further person split of the training people ("calibration" people) is kept
  out of SVM training; the stage thresholds, Platt's sigmoid (paper, Section 2.3, ref. [16])
  and the crop rule are fitted on them.

Stages: a linear SVM (LinearSVC) on the normalised window, then a small RBF SVM and the
full RBF SVM (SVC), as described in core.detection.  Seeded; single-threaded friendly.
"""

import argparse
import json
import sys
import time

import numpy as np

from ..detection.crop import REFERENCE_SIZE
from ..detection.detection import DetectionConfig, Detector
from ..detection.proposals import HAAR_NEIGHBOURS, Pyramid, box_overlap, haar_cascade
from ..detection.scoring import FORMAT_VERSION, REMAKE, WINDOW, rbf_features
from ..detection.scoring import normalise_windows as normalise
from ..io.storage import save_weights
from .datasets import cbcl19, data_dir, faces68, person_split
from .detector_common import (BOX_RULE, CORNERS, WINDOW_POINTS, calibration_sweep,  # noqa: F401
                              face_window, fit_platt, fit_platt_features, fit_proposal_rule,
                              key_points, load_faces, log)
from .face_boxes import box_holds
from .hog_detector import COMMAND as HOG_COMMAND, SEEDS as HOG_SEEDS, train_hog
from ..detection import hog

#: In the 200x200 crop the centre of the six corners is put at (100, 105) and the outer
#: eye-corner distance at 80 px (so the whole head with some hair and chin fits).
CROP_TARGET_CENTER = (100.0, 105.0)
CROP_TARGET_EYES = 80.0


def positives(faces, rng, copies=2, max_roll=0.0):
    """Each face as cut, then copies - 1 times jittered (scale x [1/1.1, 1.1], shift +-1
    window px, in-plane rotation +-max_roll degrees), every window also mirrored.  (A roll
    of +-15 degrees was tried: 2 points lower detection rate on the calibration people.)"""
    out = []
    for grey, p68, (x0, y0, side) in faces:
        pyr = Pyramid(grey)
        S = side / WINDOW
        for c in range(copies):
            k = np.exp(rng.uniform(-np.log(1.1), np.log(1.1))) if c else 1.0
            dx, dy = rng.uniform(-1.0, 1.0, 2) * S if c else (0.0, 0.0)
            roll = np.radians(rng.uniform(-max_roll, max_roll)) if c else 0.0
            S2 = S * k
            cx, cy = x0 + side / 2 + dx, y0 + side / 2 + dy
            w = pyr.window(cx - WINDOW * S2 / 2, cy - WINDOW * S2 / 2, S2, roll)
            out.append(w)
            out.append(w[:, ::-1])
    return np.array(out)


def random_negatives(faces, rng, per_image, min_side):
    """Random windows with IoU < 0.3 to the face window, log-uniform side in
    [min_side, shorter image side]."""
    out = []
    for grey, _, face in faces:
        h, w = grey.shape
        pyr = Pyramid(grey)
        got = 0
        for _ in range(per_image * 20):
            if got >= per_image:
                break
            side = np.exp(rng.uniform(np.log(min_side), np.log(min(h, w))))
            x0, y0 = rng.uniform(0, w - side), rng.uniform(0, h - side)
            if box_overlap(np.r_[face, face[2]], [[x0, y0, side, side]])[0][0] >= 0.3:
                continue
            out.append(pyr.window(x0, y0, side / WINDOW))
            got += 1
    return np.array(out)


def scan(det, grey, config):
    """All windows passing det's linear stage, with their later decision values:
    (normalised windows (n,361), scan windows (n,4) x,y,side,side, decision (n,))."""
    x, boxes = det.candidates(grey, config)
    d = det.score_windows(x) if det.rbf_ and len(x) else np.zeros(len(x))
    return x, boxes, d


def make_detector(linear, rbfs, platt=(-1.0, 0.0, 0.0), crop_rule=(0.5, 0.5, 2.0),
                  haar_rule=None, platt_haar=None):
    """linear: [(w (361,), b, threshold), ...]; rbfs: [(proj (361,q) or None, sv, coef, b,
    gamma, threshold), ...].  Returns (Detector, arrays)."""
    arrays = {"linear_w": np.array([l[0] for l in linear], np.float32).reshape(-1, WINDOW, WINDOW),
              "linear_b": np.array([l[1] for l in linear], np.float32),
              "linear_t": np.array([l[2] for l in linear], np.float32),
              "platt": np.array(platt, np.float32), "box_rule": np.array(BOX_RULE, np.float32),
              "crop_rule": np.array(crop_rule, np.float32)}
    if haar_rule is not None:
        arrays["haar_rule"] = np.array(haar_rule, np.float32)
        arrays["platt_haar"] = np.array(platt_haar if platt_haar is not None
                                        else (-1e-3, 0.0, 0.0), np.float32)
    for k, (proj, sv, coef, b, gamma, t) in enumerate(rbfs):
        if proj is not None:
            arrays[f"rbf{k}_proj"] = np.asarray(proj, np.float32)
        # Large support-vector sets are stored as float16 (half the file; the decision
        # changes by less than the "float16_decision_error" in the metrics).
        arrays[f"rbf{k}_sv"] = np.asarray(sv, np.float16 if len(sv) > 1000 else np.float32)
        arrays[f"rbf{k}_coef"] = np.asarray(coef, np.float32).ravel()
        arrays[f"rbf{k}_b"] = np.float32(b)
        arrays[f"rbf{k}_gamma"] = np.float32(gamma)
        arrays[f"rbf{k}_t"] = np.float32(t)
    return Detector(arrays), arrays


def fit_haar_rule(faces):
    """The Haar proposals' rule (``fit_proposal_rule``) on the Haar cascade's boxes."""
    cc = haar_cascade()

    def boxes(grey):
        img = np.clip(grey + 0.5, 0, 255).astype(np.uint8)
        rects, _ = cc.detectMultiScale2(img, scaleFactor=1.1, minNeighbors=HAAR_NEIGHBOURS,
                                        minSize=(20, 20))
        return rects
    return fit_proposal_rule(faces, boxes)


def pass_rate(det, faces, config):
    """Fraction of all scanned windows that pass det's linear stages (and local maxima)."""
    n_win = n_pass = 0
    for grey, _, _ in faces:
        x, _ = det.candidates(grey, config)
        n_pass += len(x)
        n_win += sum(max(int(grey.shape[0] / s) - WINDOW + 1, 0) *
                     max(int(grey.shape[1] / s) - WINDOW + 1, 0)
                     for s in det.scales(grey.shape, config))
    return n_pass / max(n_win, 1)


def mine(det, faces, rng, limit, config, min_decision=None):
    """Hard negatives: windows passing the cascade (decision >= min_decision when given)
    whose scan window has IoU < 0.3 with the face window."""
    out = []
    for grey, _, face in faces:
        x, boxes, d = scan(det, grey, config)
        if not len(x):
            continue
        bad = box_overlap(np.r_[face, face[2]], boxes)[0] < 0.3
        if min_decision is not None:
            bad &= d >= min_decision
        out.append(x[bad])
    out = np.concatenate(out) if out else np.zeros((0, WINDOW * WINDOW), np.float32)
    if len(out) > limit:
        out = out[rng.choice(len(out), limit, replace=False)]
    return out


def fit_linear(pos, neg, seed, C=0.05):
    from sklearn.svm import LinearSVC
    X = np.concatenate([pos, neg])
    y = np.r_[np.ones(len(pos)), np.zeros(len(neg))]
    clf = LinearSVC(C=C, class_weight="balanced", random_state=seed, max_iter=5000,
                    dual="auto").fit(X, y)
    return clf.coef_.ravel(), float(clf.intercept_[0])


def fit_rbf(pos, neg, C, gamma):
    from sklearn.svm import SVC
    X = np.concatenate([pos, neg]).astype(np.float64)
    y = np.r_[np.ones(len(pos)), np.zeros(len(neg))]
    clf = SVC(C=C, gamma=gamma, kernel="rbf", cache_size=1000).fit(X, y)
    return clf


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m core.training.detector",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="weights directory (default core/weights)")
    ap.add_argument("--quick", action="store_true", help="a small run for testing the script")
    ap.add_argument("--linear-quantile", type=float, default=0.01,
                    help="fraction of aligned calibration faces each linear stage may reject")
    ap.add_argument("--small-quantile", type=float, default=0.01,
                    help="fraction of aligned calibration faces the small RBF may reject")
    ap.add_argument("--pca", type=int, default=24, help="PCA dimensions of the small RBF")
    ap.add_argument("--full-pos", type=int, default=7000, help="positives of the full RBF")
    ap.add_argument("--C", type=float, default=10.0, help="C of the full RBF SVM")
    args = ap.parse_args(argv)
    t_start = time.time()
    rng = np.random.default_rng(args.seed)
    # Trained, calibrated and measured on the photos as they are (no turned or mirrored
    # copies: DetectionConfig.roll_angles and mirror are a run-time search over the same
    # detector).
    config = DetectionConfig(roll_angles=(), mirror=False)
    min_side = config.min_face / BOX_RULE[2]

    records = faces68()
    train, val = person_split(records)
    fit_people, calib = person_split(train, validation_fraction=0.15, salt="likeness-calibration")
    if args.quick:
        fit_people, calib = fit_people[:300], calib[:100]
    log(f"faces68: {len(fit_people)} training, {len(calib)} calibration, {len(val)} validation "
        "faces (validation people unused here)")
    fit_faces, calib_faces = load_faces(fit_people), load_faces(calib)
    cb = cbcl19()

    pos = normalise(np.concatenate([positives(fit_faces, rng),
                                    cb["train_faces"], cb["train_faces"][:, :, ::-1]]))
    neg = normalise(np.concatenate([cb["train_nonfaces"],
                                    random_negatives(fit_faces, rng, 8, min_side)]))
    cal_pos = normalise(positives(calib_faces, rng, copies=2))
    log(f"positives {len(pos)}, initial negatives {len(neg)}")
    mine_sets = [fit_faces[i::4] for i in range(4)]        # a different quarter each round

    # Linear stages, each bootstrapped on the windows the previous ones let through.
    linear = []
    w, b = fit_linear(pos, neg, args.seed)
    linear.append((w, b, float(np.quantile(cal_pos @ w + b, args.linear_quantile))))
    for r in range(2):
        det, _ = make_detector(linear, [])
        hard = mine(det, mine_sets[r], rng, 15000, config)
        log(f"linear stage {len(linear)}: mined {len(hard)} windows passing it")
        if r == 0:      # refit the first stage with its hard negatives
            w, b = fit_linear(pos, np.concatenate([neg, hard]), args.seed)
            linear[0] = (w, b, float(np.quantile(cal_pos @ w + b, args.linear_quantile)))
        else:           # a second filter trained only on what the first lets through
            w, b = fit_linear(pos, hard, args.seed)
            linear.append((w, b, float(np.quantile(cal_pos @ w + b, args.linear_quantile))))
    det, _ = make_detector(linear, [])
    lin_pass = pass_rate(det, calib_faces[:150], config)
    log(f"linear stages pass {100 * lin_pass:.3f}% of calibration windows")

    # A small RBF SVM in a PCA subspace, then the full RBF SVM, both on rbf_features.
    hard = mine(det, mine_sets[2], rng, 12000, config)
    neg_rbf = rbf_features(np.concatenate([hard, normalise(cb["train_nonfaces"])]))
    fpos, fcal = rbf_features(pos), rbf_features(cal_pos)
    sample = np.concatenate([fpos[rng.choice(len(fpos), 3000, replace=False)],
                             neg_rbf[rng.choice(len(neg_rbf), 3000, replace=False)]])
    _, _, vt = np.linalg.svd(sample - sample.mean(0), full_matrices=False)
    proj = vt[:args.pca].T.astype(np.float32)                        # (329, q)
    sel_p = rng.choice(len(fpos), min(len(fpos), 800), replace=False)
    sel_n = rng.choice(len(neg_rbf), min(len(neg_rbf), 1200), replace=False)
    gamma_s = 1.0 / (args.pca * float(((sample @ proj).var(0)).mean()))
    small = fit_rbf(fpos[sel_p] @ proj, neg_rbf[sel_n] @ proj, C=1.0, gamma=gamma_s)
    t_small = float(np.quantile(small.decision_function(fcal @ proj), args.small_quantile))
    stage_small = (proj, small.support_vectors_, small.dual_coef_, small.intercept_[0],
                   gamma_s, t_small)
    log(f"small RBF ({args.pca} PCA dims): {len(small.support_)} support vectors")
    # (the small stage twice: the first filters, the second reports its decision)
    det, _ = make_detector(linear, [stage_small, stage_small])
    hard2 = rbf_features(mine(det, mine_sets[3], rng, 8000, config, min_decision=t_small))
    log(f"small RBF: mined {len(hard2)} hard negatives")
    dim = fpos.shape[1]
    gamma = 1.0 / dim
    sel_p = rng.choice(len(fpos), min(len(fpos), args.full_pos), replace=False)
    neg_full = np.concatenate([neg_rbf[rng.choice(len(neg_rbf), min(len(neg_rbf), 6000),
                                                  replace=False)], hard2])
    full = fit_rbf(fpos[sel_p], neg_full, C=args.C, gamma=gamma)
    log(f"full RBF: {len(full.support_)} support vectors")
    stage_full = (None, full.support_vectors_, full.dual_coef_, full.intercept_[0], gamma, 0.0)
    # One more bootstrap round: the full cascade's own false positives on training photos.
    det, _ = make_detector(linear, [stage_small, stage_full])
    hard3 = rbf_features(mine(det, mine_sets[0] + mine_sets[1], rng, 6000, config,
                              min_decision=-0.5))
    log(f"full RBF: mined {len(hard3)} windows scoring above -0.5")
    full = fit_rbf(fpos[sel_p], np.concatenate([neg_full, hard3]), C=args.C, gamma=gamma)
    log(f"full RBF (retrained): {len(full.support_)} support vectors")
    stage_full = (None, full.support_vectors_, full.dual_coef_, full.intercept_[0], gamma, 0.0)
    stages = [stage_small, stage_full]
    probe = np.concatenate([fcal[:500], hard2[:500]])
    sv16 = full.support_vectors_.astype(np.float16).astype(np.float32)
    f16_err = float(np.abs(Detector.rbf_decision(probe, sv16, np.einsum("ij,ij->i", sv16, sv16),
                                                 full.dual_coef_.ravel(), full.intercept_[0],
                                                 gamma) - full.decision_function(probe)).max())
    log(f"float16 support vectors change the decision by at most {f16_err:.2e}")

    # Calibration people: Platt on the merged detections, and the crop rule.
    d_list, y_list, rel = [], [], []
    loose = DetectionConfig(roll_angles=(), mirror=False, threshold=0.0, proposals="cascade")
    det_loose, _ = make_detector(linear, stages, platt=(-1e-3, 0.0, 0.0))
    for grey, p68, face in calib_faces:
        dets = det_loose.detect(grey, loose)
        corners = p68[CORNERS]
        for k, dd in enumerate(dets):
            x, y, s, _ = dd.box
            ok = box_holds(dd.box, corners)
            d_list.append([dd.decision, np.log(dd.windows)])
            y_list.append(ok)
            if ok and k == 0:
                c = corners.mean(0)
                eyes = np.linalg.norm(p68[45] - p68[36])
                rel.append([(c[0] - x) / s, (c[1] - y) / s, eyes / s])
    A, B, Cn = fit_platt(np.array(d_list), y_list)

    # Haar proposals: where a Haar box puts our scan window (median over the calibration
    # faces it finds), then Platt's sigmoid on (SVM decision, log Haar neighbours).
    haar_rule = fit_haar_rule(calib_faces)
    log(f"Haar rule (side ratio, dx, dy): {np.round(haar_rule, 3).tolist()}")
    det_h, _ = make_detector(linear, stages, (A, B, Cn), haar_rule=haar_rule)
    hd, hy, rel = [], [], []
    for grey, p68, face in calib_faces:
        dets = det_h.detect(grey, DetectionConfig(roll_angles=(), mirror=False, threshold=0.0,
                                                  proposals="haar"))
        for dd in dets:
            hd.append([dd.decision, np.log(dd.windows)])
            hy.append(box_holds(dd.box, p68[CORNERS]))
    platt_haar = fit_platt(np.array(hd), hy)
    log(f"Platt (Haar proposals): {np.round(platt_haar, 3).tolist()}")

    # The crop rule, from the default mode's best detections on the calibration people.
    det_h, _ = make_detector(linear, stages, (A, B, Cn), haar_rule=haar_rule,
                             platt_haar=platt_haar)
    for grey, p68, face in calib_faces:
        dets = det_h.detect(grey, DetectionConfig(roll_angles=(), mirror=False, threshold=0.0))
        corners = p68[CORNERS]
        if dets and box_holds(dets[0].box, corners):
            x, y, s, _ = dets[0].box
            c = corners.mean(0)
            eyes = np.linalg.norm(p68[45] - p68[36])
            rel.append([(c[0] - x) / s, (c[1] - y) / s, eyes / s])
    rel = np.array(rel)
    m = rel.mean(0)
    side_factor = m[2] * REFERENCE_SIZE / CROP_TARGET_EYES     # crop side / box side
    cx = m[0] + (REFERENCE_SIZE / 2 - CROP_TARGET_CENTER[0]) / REFERENCE_SIZE * side_factor
    cy = m[1] + (REFERENCE_SIZE / 2 - CROP_TARGET_CENTER[1]) / REFERENCE_SIZE * side_factor
    crop_rule = (float(cx), float(cy), float(side_factor))
    det, arrays = make_detector(linear, stages, (A, B, Cn), crop_rule, haar_rule, platt_haar)
    # The HOG proposal stage (core.training.hog_detector) on the same people, scored by
    # these SVMs.
    hog_arrays, hog_metrics = train_hog(fit_faces, calib_faces, arrays, args.seed,
                                        quick=args.quick, say=log,
                                        seeds=None if args.quick else HOG_SEEDS)
    arrays.update(hog_arrays)
    det = Detector(arrays)
    sweep_cascade = calibration_sweep(det, calib_faces,
                                      DetectionConfig(roll_angles=(), mirror=False,
                                                      proposals="cascade"))

    # Calibration metrics: detection rate (some box hits) and non-matching boxes per photo
    # for a few probability thresholds; the crop's corner spread at the default one.
    sweep = {t: [0, 0] for t in (0.05, 0.1, 0.2, 0.3, 0.5, 0.7)}
    spread = []
    for grey, p68, face in calib_faces:
        dets = det.detect(grey, DetectionConfig(roll_angles=(), mirror=False, threshold=0.0))
        corners = p68[CORNERS]
        ok = [box_holds(dd.box, corners) for dd in dets]
        for t, acc in sweep.items():
            acc[0] += any(o for o, dd in zip(ok, dets) if dd.score >= t)
            acc[1] += sum(1 for o, dd in zip(ok, dets) if not o and dd.score >= t)
        if dets and ok[0] and dets[0].score >= config.threshold:
            x, y, s, _ = dets[0].box
            zoom = REFERENCE_SIZE / (crop_rule[2] * s)
            o = np.array([x + cx * s - crop_rule[2] * s / 2, y + cy * s - crop_rule[2] * s / 2])
            spread.append((corners - o) * zoom)
    hits, fps = sweep[config.threshold] if config.threshold in sweep else (0, 0)
    spread = np.array(spread)
    train_time = time.time() - t_start
    metrics = {
        "calibration_faces": len(calib_faces),
        "calibration_detection_rate": hits / len(calib_faces),
        "calibration_false_positives_per_image": fps / len(calib_faces),
        "calibration_sweep_cascade_proposals": sweep_cascade,
        "haar_rule": list(haar_rule), "platt_haar": list(platt_haar),
        "calibration_sweep": {str(t): {"detection_rate": round(h / len(calib_faces), 4),
                                       "false_positives_per_image": round(f / len(calib_faces), 4)}
                              for t, (h, f) in sweep.items()},
        "linear_stage_window_pass_rate": lin_pass,
        "support_vectors": [int(len(small.support_)), int(len(full.support_))],
        "linear_thresholds": [l[2] for l in linear],
        "small_rbf_threshold": t_small,
        "float16_decision_error": f16_err,
        "platt": [A, B, Cn],
        "crop_corner_mean_px": np.round(spread.mean(0), 2).tolist(),
        "crop_corner_std_px": np.round(spread.std(0), 2).tolist(),
        "training_seconds": round(train_time, 1),
    }
    meta = {
        "format_version": FORMAT_VERSION,
        "data": {"faces68": "training people of core.training.datasets.person_split "
                            "(salt 'likeness', 20% validation held out), of which 15% "
                            "('likeness-calibration') only calibrate; research use",
                 "cbcl19": "MIT CBCL Face Database #1 train faces and non-faces; research use",
                 "root": str(data_dir())},
        "command": REMAKE + (" --quick" if args.quick else "") + f" --seed {args.seed}",
        "metrics": metrics,
        "window": WINDOW, "window_points": WINDOW_POINTS.tolist(), "box_rule": list(BOX_RULE),
        "crop_rule": {"cx": cx, "cy": cy, "side": side_factor,
                      "formula": "centre = (x + cx*w, y + cy*w), side = side*w for box "
                                 "(x, y, w, h); resampled to 200x200"},
        "stages": ["linear"] * len(linear) + [f"rbf on {args.pca} PCA dims", "rbf on 361 px"],
        "arguments": vars(args),
        "hog": {"command": HOG_COMMAND + " (or as part of this command)",
                "metrics": hog_metrics, "cell": hog.CELL, "stride": hog.STRIDE,
                "bins": hog.BINS, "template": hog.TEMPLATE, "context": hog.CONTEXT,
                "step": hog.STEP},
    }
    kwargs = {"directory": args.out} if args.out else {}
    path = save_weights("detector", arrays, meta, **kwargs)
    log(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) in {train_time:.0f} s")
    log(json.dumps(metrics, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
