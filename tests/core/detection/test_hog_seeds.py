"""The HOG stage trained on several seeds (core.training.hog_detector: --seeds, --join):
the mean filter responds as the mean of the seeds' filters, --seeds calibrates the mean of
the single-seed trainings, --join refuses files made with other options."""

import argparse

import numpy as np
import pytest

from core.detection import hog
from core.detection.scoring import READ_VERSIONS
from core.io.storage import load_weights, save_weights
from core.training import hog_detector as hd


def test_the_mean_filter_responds_as_the_mean_of_the_filters(rng):
    F = rng.uniform(0, 0.2, (24, 26, hog.BINS)).astype(np.float32)
    filters = [(rng.normal(0, 1, (2, hog.TEMPLATE, hog.TEMPLATE, hog.BINS)).astype(np.float32),
                rng.normal(0, 1, 2).astype(np.float32)) for _ in range(3)]
    w, b = hd.mean_filters(filters)
    mean = np.mean([hog.responses(F, *f) for f in filters], 0)
    np.testing.assert_allclose(hog.responses(F, w, b), mean, atol=1e-4)
    assert hd.mean_filters(filters[:1]) is filters[0]


def _args(**kw):
    base = dict(quick=False, seed=0, C=0.01, displaced=4, rounds=3, roll_split=0.0,
                mined=40000)
    return argparse.Namespace(**{**base, **kw})


def test_the_command_names_one_seed_as_before_or_the_seeds():
    assert hd._command(_args()) == ("python -m core.training.hog_detector --seed 0 --C 0.01 "
                                    "--displaced 4 --rounds 3 --roll-split 0.0 --mined 40000")
    assert " --seeds 0,1 --C" in hd._command(_args(), [0, 1])
    assert " --seed 1 --C" in hd._command(_args(), [0, 1], seed=1)


def test_join_reads_single_seed_files_and_refuses_others(tmp_path):
    arrays, meta = load_weights("detector", set(READ_VERSIONS))
    dirs = []
    for seed, mined in ((0, 40000), (1, 40000), (2, 80000)):
        d = tmp_path / f"s{seed}"
        m = dict(meta, hog=dict(meta["hog"], command=hd._command(_args(seed=seed, mined=mined)),
                                metrics={"positives": {}, "negatives": seed,
                                         "training_seconds": 1.0}))
        m = {k: v for k, v in m.items() if k not in ("sha256", "arrays")}
        a = dict(arrays, hog_w=arrays["hog_w"] + seed, hog_b=arrays["hog_b"] - seed)
        save_weights("detector", a, m, directory=d)
        dirs.append(str(d))
    seeds, joined, filters = hd._joined(_args(), dirs[:2])
    assert seeds == [0, 1] and [j["negatives"] for j in joined] == [0, 1]
    w, b = hd.mean_filters(filters)
    np.testing.assert_allclose(w, arrays["hog_w"] + 0.5, atol=1e-6)
    np.testing.assert_allclose(b, arrays["hog_b"] - 0.5, atol=1e-6)
    with pytest.raises(SystemExit):
        hd._joined(_args(), dirs)              # the third file mined 80000


def test_seeds_calibrate_the_mean_of_the_single_seed_filters():
    """train_hog(seeds=...) is the calibration of the mean of train_filters' filters (on a
    few faces, --quick sizes of the mining), which is what --join of single-seed files
    rebuilds."""
    from core.training.datasets import faces68, person_split
    from core.training.detector_common import load_faces
    train, _ = person_split(faces68())
    fit, calib = person_split(train, validation_fraction=0.15, salt="likeness-calibration")
    fit_faces, calib_faces = load_faces(fit[:20]), load_faces(calib[:6])
    arrays, _ = load_weights("detector", set(READ_VERSIONS))
    base = {k: v for k, v in arrays.items() if not k.startswith(("hog_", "platt_hog"))}
    quiet = dict(quick=True, say=lambda *a: None)
    both, metrics = hd.train_hog(fit_faces, calib_faces, base, seeds=(3, 4), **quiet)
    single = [hd.train_filters(fit_faces, base, s, **quiet) for s in (3, 4)]
    assert not np.array_equal(single[0][0], single[1][0])
    w, b = hd.mean_filters([(r[0], r[1]) for r in single])
    np.testing.assert_array_equal(both["hog_w"], w)
    np.testing.assert_array_equal(both["hog_b"], b)
    again, _ = hd.calibrate(w, b, calib_faces, base, say=lambda *a: None, fit_faces=fit_faces)
    for k in both:
        np.testing.assert_array_equal(both[k], again[k])
    assert metrics["seeds"] == [3, 4] and len(metrics["negatives_per_seed"]) == 2


def test_the_bare_command_is_the_shipped_files(monkeypatch):
    """``python -m core.training.hog_detector`` with no seed option trains SEEDS and records
    the command of the shipped file; --seed alone is one seed, as before."""
    import json
    from core.io.storage import WEIGHTS_DIR
    shipped = json.loads((WEIGHTS_DIR / "detector.json").read_text())["hog"]["command"]
    seen = {}

    def fake_train(fit, calib, base, seed=0, C=0.01, quick=False, say=None, seeds=None, **kw):
        seen.update(seed=seed, seeds=seeds, **kw)
        raise SystemExit(0)

    monkeypatch.setattr(hd, "train_hog", fake_train)
    monkeypatch.setattr(hd, "load_faces", lambda records: [])
    with pytest.raises(SystemExit):
        hd.main([])
    assert seen["seeds"] == list(hd.SEEDS) and seen["mined"] == hd.MINED
    parser_args = _args(seed=hd.SEEDS[0], mined=hd.MINED, rescore_c=hd.RESCORE_C)
    assert hd._command(parser_args, list(hd.SEEDS)) == shipped
    with pytest.raises(SystemExit):
        hd.main(["--seed", "3"])
    assert seen["seeds"] is None and seen["seed"] == 3
