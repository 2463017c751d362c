"""The convolutional verifier's training (``core.training.face_cnn``): the placed negatives lie
on the head beside the face and are seeded; the augmentation is seeded and keeps the crops'
shape; ``--quick`` writes a file the run time reads (needs torch and the data: skipped
without)."""

import json

import numpy as np
import pytest

from core.training import face_cnn


def test_the_placed_boxes_lie_beside_the_face_and_are_seeded():
    rng = np.random.default_rng(3)
    p68 = np.asarray((200, 200)) + rng.uniform(-40, 40, (68, 2))
    p68[0], p68[16] = (150, 200), (250, 200)                 # the jaw ends
    box = (150.0, 150.0, 100.0)
    a = face_cnn.placed_boxes(p68, box, np.random.default_rng(5), per=8)
    b = face_cnn.placed_boxes(p68, box, np.random.default_rng(5), per=8)
    assert a == b and len(a) == 8
    for k, (x, y, s) in enumerate(a):
        cx, cy = x + s / 2, y + s / 2
        kind = k % 4
        if kind == 0:
            assert cx < 150 and s <= 60                         # left of the left jaw end
        elif kind == 1:
            assert cx > 250 and s <= 60
        elif kind == 2:
            assert cy < 200 - 0.5 * 100                         # above: the hair
        else:
            assert cy > 200 + 0.6 * 100                         # below: the collar


def test_the_augmentation_is_seeded_and_keeps_the_shape():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 255, (10, 32, 32)).astype(np.float32)
    a = face_cnn.augment(x, np.random.default_rng(7))
    b = face_cnn.augment(x, np.random.default_rng(7))
    c = face_cnn.augment(x, np.random.default_rng(8))
    assert a.shape == x.shape and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert not np.allclose(a, x)                               # it changes the crops


def test_quick_training_writes_a_file_the_run_time_reads(tmp_path):
    pytest.importorskip("torch")
    from core.training.datasets import data_dir
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("no faces68 data")
    from core.detection.face_cnn import load_face_cnn
    assert face_cnn.main(["--quick", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "face_cnn.json").read_text())
    for key in ("data", "command", "metrics", "sha256", "network"):
        assert key in meta
    model = load_face_cnn(str(tmp_path))
    assert model.threshold_ == face_cnn.THRESHOLD
    raw = np.random.default_rng(0).uniform(0, 255, (2, model.size_, model.size_))
    assert np.isfinite(model.logits(raw.astype(np.float32))).all()


def test_several_members_are_stacked_and_one_is_left_as_it_is():
    rng = np.random.default_rng(2)
    members = [{"conv0_weight": rng.normal(size=(3, 1, 3, 3)), "out_bias": rng.normal(size=1),
                "threshold": np.float32(-11)} for _ in range(3)]
    assert face_cnn._stacked(members[:1]) is members[0]
    s = face_cnn._stacked(members)
    assert s["conv0_weight"].shape == (3, 3, 1, 3, 3) and s["out_bias"].shape == (3, 1)
    np.testing.assert_array_equal(s["conv0_weight"][2], members[2]["conv0_weight"])
    assert s["threshold"] == np.float32(-11)


def _crops(n=40, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(60, 200, (n, 32, 32)).astype(np.float32)


def test_varied_is_seeded_keeps_the_shape_and_changes_only_the_chosen_shares():
    pytest.importorskip("cv2")
    x = _crops()
    y = np.r_[np.ones(20, int), np.zeros(20, int)]
    a = face_cnn.varied(x, y, np.random.default_rng(4))
    b = face_cnn.varied(x, y, np.random.default_rng(4))
    assert a.shape == x.shape and a.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    assert 0 <= a.min() and a.max() <= 255
    changed = ~np.all(a == x, axis=(1, 2))
    assert changed[:20].sum() >= 4 and changed[20:].sum() >= 1   # shares 0.5 and 0.25
    np.testing.assert_array_equal(face_cnn.varied(x, y, np.random.default_rng(4), (0.0, 0.0)), x)
    only_neg = face_cnn.varied(x, y, np.random.default_rng(4), (0.0, 1.0))
    np.testing.assert_array_equal(only_neg[:20], x[:20])          # positives untouched


def test_clutter_stays_behind_the_face_and_an_occluder_on_its_upper_part():
    pytest.importorskip("cv2")
    x = np.full((32, 32), 128.0, np.float32)
    rng = np.random.default_rng(2)
    inside = face_cnn._face_mask(np.random.default_rng(0), 32)
    assert inside[16, 16] and not inside[0, 0] and not inside[31, 31]
    for _ in range(30):
        c = face_cnn._cluttered(x, rng)
        assert np.abs(c[12:20, 13:19] - 128.0).max() < 1e-3    # the face's centre is kept
        o = face_cnn._occluded(x, rng)
        assert np.abs(o[26:] - 128.0).max() < 1e-3              # nothing below the mouth
    lit = [face_cnn._lit(x + np.linspace(-40, 40, 32)[None], rng) for _ in range(40)]
    assert any(v.mean() > 170 for v in lit)                     # some washed out


def test_the_default_training_is_varied_and_plain_is_the_former_file():
    assert all(0 < s <= 1 for s in face_cnn.VARIED_ON)
    assert face_cnn.mode() == (face_cnn.VARIED_ON, face_cnn.THRESHOLD)   # the shipped command
    assert face_cnn.mode(plain=True) == ((0.0, 0.0), face_cnn.PLAIN_THRESHOLD)
    assert face_cnn.VARIED == (0.0, 0.0)                        # --plain draws no variation
    assert face_cnn.mode(True, -3) == ((0.0, 0.0), -3.0)        # --threshold wins
    assert face_cnn.THRESHOLD == -6.0 and face_cnn.PLAIN_THRESHOLD == -11.0  # docs, session 23


def test_the_shipped_file_was_made_by_the_default_command():
    from core.detection.face_cnn import COMMAND, load_face_cnn
    from core.io.storage import WEIGHTS_DIR
    if not (WEIGHTS_DIR / "face_cnn.json").is_file():
        pytest.skip("no shipped verifier")
    meta = json.loads((WEIGHTS_DIR / "face_cnn.json").read_text())
    assert meta["command"] == COMMAND                           # no flags: the defaults
    assert meta["settings"]["varied"] == list(face_cnn.VARIED_ON)
    assert load_face_cnn().threshold_ == face_cnn.THRESHOLD
