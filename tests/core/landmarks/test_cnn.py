"""The corner network (core.landmarks.cnn): its numpy forward against a direct convolution and
against PyTorch's outputs (a fixture made by ``python -m core.training.cnn
--reference-fixture``), the patches' frames, the mirror symmetry of the corners, the config's
checks; with shipped weights also their check outputs, size, and the occlusion bound."""

import re
from pathlib import Path

import numpy as np
import pytest

from core.errors import InvalidInput
from core.landmarks.cnn import (PATCH, CnnConfig, CnnModel, conv3x3, max_pool, forward,
                                normalised, refine_with_cnn, sample_patches)

FIXTURE = Path(__file__).parent / "data" / "cnn_reference.npz"


def fixture_model():
    a = np.load(FIXTURE)
    k = sum(1 for n in a.files if n.endswith("_weight") and n.startswith("conv"))
    convs = tuple((a[f"conv{i}_weight"], a[f"conv{i}_bias"]) for i in range(k))
    return CnnModel(convs, (a["hidden_weight"], a["hidden_bias"]),
                    (a["out_weight"], a["out_bias"]), 4.0, {}), a


def direct_conv_relu(x, w, b):
    """Slow reference: x (H, W, Cin), w (Cout, Cin, 3, 3), zero padding 1, then ReLU."""
    h, wd, cin = x.shape
    p = np.zeros((h + 2, wd + 2, cin))
    p[1:-1, 1:-1] = x
    out = np.zeros((h, wd, len(w)))
    for o in range(len(w)):
        for i in range(h):
            for j in range(wd):
                out[i, j, o] = np.sum(p[i:i + 3, j:j + 3].transpose(2, 0, 1) * w[o]) + b[o]
    return np.maximum(out, 0)


def test_im2col_convolution_equals_a_direct_one():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 7, 6, 3)).astype(np.float32)
    w, b = rng.normal(size=(4, 3, 3, 3)).astype(np.float32), rng.normal(size=4).astype(np.float32)
    fast = conv3x3(x, w, b)
    for n in range(2):
        np.testing.assert_allclose(fast[n], direct_conv_relu(x[n], w, b), rtol=1e-5, atol=1e-5)
    pooled = max_pool(fast)
    assert pooled.shape == (2, 3, 3, 4)
    np.testing.assert_allclose(pooled[1, 2, 1], fast[1, 4:6, 2:4].max(axis=(0, 1)))


def test_numpy_forward_equals_pytorchs_outputs():
    model, a = fixture_model()
    np.testing.assert_allclose(forward(model, a["inputs"]), a["outputs"], rtol=1e-4, atol=1e-6)


def test_patches_are_read_about_their_centre():
    yy, xx = np.mgrid[0:200, 0:200].astype(np.float32)
    grey = xx + 1000 * yy                                # a linear ramp: bilinear is exact
    p = sample_patches(grey, [[100.0, 80.5]])[0]
    c = (PATCH - 1) / 2
    assert p.shape == (PATCH, PATCH)
    np.testing.assert_allclose(p[0, 0], (100 - c) + 1000 * (80.5 - c), atol=1e-2)
    turned = sample_patches(grey, [[100.0, 100.0]], [np.pi / 2], [2.0])[0]
    # patch x (columns) runs along the crop's y when turned a quarter, at 2 px a pixel
    np.testing.assert_allclose(turned[int(c + 0.5), -1] - turned[int(c + 0.5), 0],
                               1000 * 2 * (PATCH - 1), rtol=1e-4)
    n = normalised(np.stack([p, 3 * p + 7]))
    np.testing.assert_allclose(n.mean(axis=(1, 2)), 0, atol=1e-3)
    np.testing.assert_allclose(n[0], n[1], rtol=1e-3, atol=1e-3)


def test_the_corners_of_a_mirrored_crop_are_the_mirrored_corners():
    """The image-left points are read flipped, so a crop flipped left to right with its points
    swapped gives the corners flipped back, exactly."""
    model, _ = fixture_model()
    rng = np.random.default_rng(1)
    grey = rng.integers(0, 255, (200, 200)).astype(np.float32)
    pts = np.array([[60, 100], [85, 101], [115, 99], [140, 100], [75, 150], [125, 151],
                    [100, 125]], float) + rng.normal(0, 1, (7, 2))
    config = CnnConfig(enabled=True, iterations=2, points=6)
    direct = refine_with_cnn(grey, pts, model, config).positions
    mirror = [3, 2, 1, 0, 5, 4]
    flipped_pts = pts[mirror].copy()
    flipped_pts[:, 0] = 199 - flipped_pts[:, 0]
    flipped = refine_with_cnn(grey[:, ::-1], flipped_pts, model, config).positions[mirror]
    flipped[:, 0] = 199 - flipped[:, 0]
    np.testing.assert_allclose(flipped, direct, atol=1e-4)
    assert np.abs(direct - pts[:6]).max() > 1e-3       # the network did move them


def test_blend_and_iterations():
    model, _ = fixture_model()
    grey = np.random.default_rng(2).integers(0, 255, (200, 200)).astype(np.float32)
    pts = np.array([[60, 100], [85, 101], [115, 99], [140, 100], [75, 150], [125, 151],
                    [100, 125]], float)
    full = refine_with_cnn(grey, pts, model, CnnConfig(enabled=True, blend=1.0))
    half = refine_with_cnn(grey, pts, model, CnnConfig(enabled=True, blend=0.5))
    np.testing.assert_allclose(half.positions - pts, (full.positions - pts) / 2, atol=1e-9)
    two = refine_with_cnn(grey, pts, model, CnnConfig(enabled=True, iterations=2))
    assert two.offsets.shape == (2, 7, 2)
    np.testing.assert_allclose(two.positions, pts + two.offsets.sum(0), atol=1e-9)


@pytest.mark.parametrize("bad", [dict(enabled=1), dict(iterations=0), dict(iterations=1.5),
                                 dict(blend=1.5), dict(points=5)])
def test_config_refuses_bad_values(bad):
    with pytest.raises(InvalidInput):
        CnnConfig(**bad)


def test_trained_weights_reproduce_their_pytorch_outputs():
    """A trained cnn.npz stores, per network of the file (an ensemble's member j > 0 under the
    prefix m{j}_), a few patches and PyTorch's outputs on them (check_inputs, check_outputs);
    the numpy forward of each network's arrays gives the same.  Without core/weights/cnn.npz
    there is nothing to read."""
    from core.io.storage import WEIGHTS_DIR
    from core.landmarks.cnn import load_cnn_model
    if not (WEIGHTS_DIR / "cnn.npz").is_file():
        pytest.skip("no corner network shipped in core/weights (python -m core.training.cnn)")
    model = load_cnn_model()
    a = np.load(WEIGHTS_DIR / "cnn.npz")
    n = int(model.meta["network"].get("members", 1))
    assert len(model.members) == n
    prefixes = [""] + [f"m{j}_" for j in range(1, n)]
    first = [k for k in a.files if not re.match(r"m\d+_", k)]     # the first network's
    assert sorted(a.files) == sorted(p + k for p in prefixes for k in first)
    for net, prefix in zip(model.members, prefixes):
        np.testing.assert_allclose(forward(net, a[prefix + "check_inputs"]),
                                   a[prefix + "check_outputs"], rtol=1e-4, atol=1e-5)
    if n > 1:                                           # the members differ
        assert all(np.abs(m.out[0] - model.out[0]).max() > 1e-3 for m in model.others)
        assert [m["seed"] for m in model.meta["members"]] == model.meta["training"]["seeds"]
    assert "faces68" in model.meta["data"] and model.meta["command"].startswith(
        "python -m core.training.cnn")


@pytest.mark.parametrize("eye", [0, 1])
def test_with_the_network_covering_one_eye_barely_moves_the_other_corners(eye):
    """test_locating's occlusion bound (a white rectangle over one eye; the other four corners'
    mean error rises by less than 25%) with the shipped network after the stages."""
    from core.detection.crop import FaceCrop, crop_square
    from core.io.images import read_image
    from core.io.storage import WEIGHTS_DIR
    from core.landmarks.locating import (CornerConfig, load_corner_models, locate_corners,
                                         refined_by_cnn)
    from core.landmarks.points import NAMES
    from core.training.corner_data import cover_eye, reference_square
    from core.training.datasets import data_dir, faces68, person_split
    if not (WEIGHTS_DIR / "cnn.npz").is_file():
        pytest.skip("no corner network shipped in core/weights (python -m core.training.cnn)")
    if not (data_dir() / "faces68" / "landmarks.csv").is_file():
        pytest.skip("faces68 data not available")
    models = load_corner_models()
    others = [2, 3, 4, 5] if eye == 0 else [0, 1, 4, 5]
    clean, covered = [], []
    for rec in person_split(faces68())[1][::40][:12]:
        six = np.array([rec.points[n] for n in NAMES[:6]])
        crop = crop_square(read_image(rec.image), *reference_square(six))
        truth = crop.from_original(six)

        def err(image):
            c = FaceCrop(image, crop.origin, crop.side)
            found = refined_by_cnn(c, locate_corners(c, CornerConfig(), models))
            return np.linalg.norm(found.points[others] - truth[others], axis=1).mean()
        clean.append(err(crop.image))
        covered.append(err(cover_eye(crop.image.transpose(2, 0, 1), truth[None].repeat(3, 0),
                                     eye).transpose(1, 2, 0)))
    assert np.mean(covered) < 1.25 * np.mean(clean), (np.mean(clean), np.mean(covered))


def test_the_pipeline_runs_the_shipped_network_after_the_full_stages_only():
    """By default (``CornerConfig().cnn``) locate_in_image's last pass is refined by the
    network; the paper's stages alone (``stages="regression"``) are not."""
    from core.detection.crop import crop_square
    from core.io.images import read_image
    from core.io.storage import WEIGHTS_DIR
    from core.landmarks.locating import (CornerConfig, load_corner_models, locate_in_image,
                                         refined_by_cnn)
    from core.landmarks.points import NAMES, parse_landmarks
    from core.training.corner_data import reference_square
    from conftest import SMOKE
    if not (WEIGHTS_DIR / "cnn.npz").is_file():
        pytest.skip("no corner network shipped in core/weights (python -m core.training.cnn)")
    photo = SMOKE / "eos_lfpw" / "image_0010.png"
    image = read_image(photo)
    given = parse_landmarks(photo.with_suffix(".pts"), image.shape[1::-1])
    six = np.array([given.named[n] for n in NAMES[:6]])
    crop = crop_square(image, *reference_square(six))
    models = load_corner_models()
    off = CornerConfig(cnn=CnnConfig(enabled=False))
    used, plain = locate_in_image(image, crop, off, models)
    _, default = locate_in_image(image, crop, CornerConfig(), models)
    expect = refined_by_cnn(used, plain, CornerConfig().cnn)
    np.testing.assert_allclose(default.points, expect.points, atol=1e-9)
    assert np.abs(default.points[:7] - plain.points[:7]).max() > 0.05   # it moved them
    stages = CornerConfig(stages="regression")
    _, a = locate_in_image(image, crop, stages, models)
    _, b = locate_in_image(image, crop, CornerConfig(stages="regression",
                                                     cnn=CnnConfig(enabled=False)), models)
    np.testing.assert_array_equal(a.points, b.points)
