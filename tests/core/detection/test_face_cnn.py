"""The HOG path's convolutional verifier (``core.detection.face_cnn``): the numpy forward pass
equals a direct loop (and torch where it imports) on random weights; the crop samples the box's
square; a bad weights file is refused with a clear error; ``verified`` leaves out what the
network rejects and nothing when off; ``hog_proposals.HOG_CNN`` lowers the filter threshold
only when on."""

import numpy as np
import pytest

from core.detection import face_cnn, hog_proposals
from core.detection.proposals import Pyramid
from core.errors import InvalidModelFile
from core.io.storage import save_weights

from slow_cnn import slow_forward

CHANNELS, HIDDEN, SIZE = (3, 4, 5), 6, 16


def _arrays(rng, channels=CHANNELS, hidden=HIDDEN, size=SIZE, threshold=0.0):
    a, cin = {}, 1
    for i, c in enumerate(channels):
        a[f"conv{i}_weight"] = rng.normal(0, 0.5, (c, cin, 3, 3)).astype(np.float32)
        a[f"conv{i}_bias"] = rng.normal(0, 0.1, c).astype(np.float32)
        cin = c
    side = size // 2 ** len(channels)
    a["hidden_weight"] = rng.normal(0, 0.3, (hidden, cin * side * side)).astype(np.float32)
    a["hidden_bias"] = rng.normal(0, 0.1, hidden).astype(np.float32)
    a["out_weight"] = rng.normal(0, 0.3, (1, hidden)).astype(np.float32)
    a["out_bias"] = np.array([0.1], np.float32)
    a["threshold"] = np.float32(threshold)
    return a


def _meta(channels=CHANNELS, size=SIZE, margin=1.6):
    return {"network": {"convs": len(channels), "size": size, "margin": margin}}


def _slow_logits(a, x, k=len(CHANNELS)):
    """The network by hand (``slow_cnn.slow_forward``'s direct loops) from the file's arrays."""
    convs = [(a[f"conv{i}_weight"], a[f"conv{i}_bias"]) for i in range(k)]
    return slow_forward(convs, (a["hidden_weight"], a["hidden_bias"]),
                        (a["out_weight"], a["out_bias"]), x)[:, 0]


def _normalised(raw):
    m = raw.mean(axis=(1, 2), keepdims=True)
    return (raw - m) / (raw.std(axis=(1, 2), keepdims=True) + 2.55)


def test_the_forward_pass_equals_a_direct_loop():
    rng = np.random.default_rng(21)
    a = _arrays(rng)
    raw = rng.uniform(0, 255, (3, SIZE, SIZE)).astype(np.float32)
    got = face_cnn.FaceCnn(a, _meta()).logits(raw)
    want = _slow_logits(a, _normalised(raw))
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)
    # the network sees the crop, not only its mean: another crop gives another logit
    assert abs(got[0] - got[1]) > 1e-3


def test_the_forward_pass_equals_torch():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(22)
    a = _arrays(rng)
    layers, cin = [], 1
    for c in CHANNELS:
        layers += [torch.nn.Conv2d(cin, c, 3, padding=1), torch.nn.ReLU(), torch.nn.MaxPool2d(2)]
        cin = c
    side = SIZE // 2 ** len(CHANNELS)
    layers += [torch.nn.Flatten(), torch.nn.Linear(cin * side * side, HIDDEN), torch.nn.ReLU(),
               torch.nn.Linear(HIDDEN, 1)]
    net = torch.nn.Sequential(*layers)
    names = [f"conv{i}_{p}" for i in range(len(CHANNELS)) for p in ("weight", "bias")] + \
        ["hidden_weight", "hidden_bias", "out_weight", "out_bias"]
    with torch.no_grad():
        for p, name in zip(net.parameters(), names):
            p.copy_(torch.from_numpy(a[name]))
        raw = rng.uniform(0, 255, (4, SIZE, SIZE)).astype(np.float32)
        want = net(torch.from_numpy(_normalised(raw)[:, None]))[:, 0].numpy()
    np.testing.assert_allclose(face_cnn.FaceCnn(a, _meta()).logits(raw), want, rtol=1e-4,
                               atol=1e-4)


def test_the_crop_samples_the_box_square():
    # On a linear ramp bilinear sampling is exact: crop pixel (i, j) of a box (x, y, side)
    # reads x-coordinate cx + (j + 0.5 - size / 2) s, s = margin side / size, cx its centre.
    H, W = 120, 160
    ramp = np.tile(np.arange(W, dtype=np.float32), (H, 1))
    box = (40.0, 30.0, 20.0, 20.0)
    size, margin = 8, 1.5
    got = face_cnn.crops(Pyramid(ramp), [box], size=size, margin=margin)[0]
    s = margin * 20.0 / size
    want = 40 + 10 - 0.5 + (np.arange(size) + 0.5 - size / 2) * s
    np.testing.assert_allclose(got, np.tile(want, (size, 1)), atol=1e-3)
    # turned by 90 degrees the crop's x axis runs down the picture: constant along rows
    turned = face_cnn.crops(Pyramid(ramp), [box], [90.0], size=size, margin=margin)[0]
    np.testing.assert_allclose(turned, np.tile(want[::-1, None], (1, size)), atol=1e-3)
    assert face_cnn.crops(Pyramid(ramp), []).shape == (0, face_cnn.SIZE, face_cnn.SIZE)


def test_a_bad_weights_file_is_refused(tmp_path):
    rng = np.random.default_rng(23)
    meta = {"format_version": face_cnn.FORMAT, "data": "random", "command": "test",
            "metrics": {}, **_meta()}
    save_weights(face_cnn.NAME, _arrays(rng), meta, tmp_path / "good")
    assert face_cnn.load_face_cnn(str(tmp_path / "good")).threshold_ == 0.0
    bad = _arrays(rng)
    bad["conv1_weight"] = bad["conv1_weight"][:, :2]            # does not follow conv0
    save_weights(face_cnn.NAME, bad, meta, tmp_path / "shape")
    with pytest.raises(InvalidModelFile, match="does not follow"):
        face_cnn.load_face_cnn(str(tmp_path / "shape"))
    missing = _arrays(rng)
    del missing["hidden_bias"]
    save_weights(face_cnn.NAME, missing, meta, tmp_path / "missing")
    with pytest.raises(InvalidModelFile, match="lacks"):
        face_cnn.load_face_cnn(str(tmp_path / "missing"))
    wrong = _arrays(rng)
    wrong["out_bias"] = np.array([np.nan], np.float32)
    save_weights(face_cnn.NAME, wrong, meta, tmp_path / "nan")
    with pytest.raises(InvalidModelFile, match="non-finite"):
        face_cnn.load_face_cnn(str(tmp_path / "nan"))


def test_verified_leaves_out_what_the_network_rejects():
    rng = np.random.default_rng(24)
    a = _arrays(rng)
    model = face_cnn.FaceCnn(a, _meta())
    grey = rng.uniform(0, 255, (80, 100)).astype(np.float32)
    pyr = Pyramid(grey)
    rows = [((10.0, 10.0, 30.0, 30.0), 0.0, 1.0, 0.5, 0.9),
            ((50.0, 20.0, 24.0, 24.0), 0.0, 1.0, 0.5, 0.6),
            ((30.0, 40.0, 20.0, 20.0), 0.0, 1.0, 0.5, 0.05)]
    s = model.scores(pyr, [r[0] for r in rows])
    assert face_cnn.verified(rows, pyr, None, 0.1, model) is rows
    assert face_cnn.verified(rows, pyr, False, 0.1, model) is rows
    # a threshold between the first two rows' logits leaves out the lower one; the third row,
    # under ``lowest``, is kept unjudged
    t = float(np.mean(s[:2]))
    kept = face_cnn.verified(rows, pyr, t, 0.1, model)
    assert kept == [rows[int(np.argmax(s[:2]))], rows[2]]
    assert face_cnn.verified(rows, pyr, float(s.max()) + 1, 0.0, model) == []
    assert face_cnn.verified(rows, pyr, float(s.min()) - 1, 0.0, model) == rows
    # a pair (threshold, D) judges only the proposals of decision below D (here 0.0 each)
    assert face_cnn.verified(rows, pyr, (float(s.max()) + 1, 0.0), 0.0, model) == rows
    assert face_cnn.verified(rows, pyr, (float(s.max()) + 1, 0.5), 0.0, model) == []


def test_the_filter_threshold_is_lowered_only_when_on(det, monkeypatch):
    monkeypatch.setattr(hog_proposals, "CNN_BELOW", 0.1)
    monkeypatch.setattr(hog_proposals, "HOG_CNN", None)
    assert det.filter_threshold() == det.hog_t_
    monkeypatch.setattr(hog_proposals, "HOG_CNN", False)
    assert det.filter_threshold() == det.hog_t_
    monkeypatch.setattr(hog_proposals, "HOG_CNN", 0.0)        # a threshold of 0 is on
    assert det.filter_threshold() == pytest.approx(det.hog_t_ - 0.1)


def test_an_ensemble_gives_the_mean_of_its_members_run_one_by_one(tmp_path):
    rng = np.random.default_rng(5)
    members = [_arrays(rng, threshold=-3.0) for _ in range(3)]
    raw = rng.uniform(0, 255, (4, SIZE, SIZE)).astype(np.float32)
    one = [face_cnn.FaceCnn(a, _meta()).logits(raw) for a in members]
    stacked = {k: members[0][k] if k == "threshold" else np.stack([m[k] for m in members])
               for k in members[0]}
    meta = _meta()
    meta["network"]["members"] = 3
    model = face_cnn.FaceCnn(stacked, meta)
    np.testing.assert_allclose(model.logits(raw), np.mean(one, axis=0), rtol=1e-6, atol=1e-6)
    assert len(model.models_) == 3 and model.threshold_ == -3.0
    # the members differ, so the mean is not any one of them
    assert min(np.abs(model.logits(raw) - o).max() for o in one) > 1e-3
    # written as format 2 and read back; a format 1 file (one network) still loads
    save_weights(face_cnn.NAME, stacked, {"format_version": face_cnn.FORMAT_ENSEMBLE,
                                          "data": "random", "command": "test", "metrics": {},
                                          **meta}, tmp_path / "e")
    save_weights(face_cnn.NAME, members[1], {"format_version": face_cnn.FORMAT, "data": "random",
                                             "command": "test", "metrics": {}, **_meta()},
                 tmp_path / "s")
    np.testing.assert_allclose(face_cnn.load_face_cnn(str(tmp_path / "e")).logits(raw),
                               model.logits(raw), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(face_cnn.load_face_cnn(str(tmp_path / "s")).logits(raw), one[1],
                               rtol=1e-6, atol=1e-6)


def test_an_ensemble_whose_stacks_disagree_is_refused():
    rng = np.random.default_rng(6)
    members = [_arrays(rng) for _ in range(2)]
    stacked = {k: members[0][k] if k == "threshold" else np.stack([m[k] for m in members])
               for k in members[0]}
    stacked["out_bias"] = stacked["out_bias"][:1]
    meta = _meta()
    meta["network"]["members"] = 2
    with pytest.raises(InvalidModelFile, match="members"):
        face_cnn.FaceCnn(stacked, meta)
