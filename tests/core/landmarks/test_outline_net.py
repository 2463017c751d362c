"""The outline network (core.landmarks.outline_net): the jaw line's frames, the numpy forward
of its layout against a direct convolution, the mirror symmetry of the two sides, the config's
checks; with the shipped weights also their stored PyTorch outputs, a synthetic jaw line moved
towards its edge, and the metadata."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from core.errors import InvalidInput
from core.io.storage import WEIGHTS_DIR
from core.landmarks.cnn import CnnModel, forward
from core.landmarks.outline_net import (KIND, MIRRORED, PATCH, SPACING, OutlineNetConfig,
                                        line_frames, load_outline_model, outline_patches,
                                        refine_outline, refined_outline)

from slow_cnn import slow_forward

SHIPPED = (WEIGHTS_DIR / "outline_net.npz").is_file()
needs_weights = pytest.mark.skipif(not SHIPPED, reason="core/weights/outline_net.npz not built")


def jaw(centre=(100.0, 95.0), radii=(62.0, 78.0)):
    """A U-shaped outline (17, 2) crop px: the lower half of an ellipse, image-left ear over
    the chin to the image-right ear."""
    a = np.radians(np.linspace(180, 0, 17))          # y down: sin > 0 is below the centre
    return np.stack([centre[0] + radii[0] * np.cos(a), centre[1] + radii[1] * np.sin(a)], 1)


def face_crop(line, rng, soft=1.5):
    """A grey crop (200, 200): a bright face inside the closed curve of ``line`` (and above
    it), a dark textured background, the edge blurred by ``soft`` px, noise."""
    import cv2
    g = np.full((200, 200), 60, np.float32)
    poly = np.concatenate([line, [[line[-1, 0], 0], [line[0, 0], 0]]]).astype(np.int32)
    mask = np.zeros((200, 200), np.uint8)
    cv2.fillPoly(mask, [poly], 1)
    g[mask > 0] = 170
    g = cv2.GaussianBlur(g, (0, 0), soft)
    return np.clip(g + rng.normal(0, 4, g.shape), 0, 255).astype(np.float32)


def random_model(seed=0, channels=(4, 6, 8), hidden=10):
    rng = np.random.default_rng(seed)
    convs, cin = [], 1
    for c in channels:
        convs.append((rng.normal(0, 0.3, (c, cin, 3, 3)).astype(np.float32),
                      rng.normal(0, 0.1, c).astype(np.float32)))
        cin = c
    side = PATCH // 2 ** len(channels)
    flat = cin * side * side
    h = (rng.normal(0, 0.1, (hidden, flat)).astype(np.float32),
         rng.normal(0, 0.1, hidden).astype(np.float32))
    o = (rng.normal(0, 0.5, (18, hidden)).astype(np.float32),
         rng.normal(0, 0.1, 18).astype(np.float32))
    meta = {"network": {"patch": PATCH, "spacing": SPACING}}
    return CnnModel(tuple(convs), h, o, 4.0, meta)


def test_line_frames_point_out_of_the_face():
    line = jaw()
    n, t = line_frames(line)
    centre = np.array([100.0, 95.0])
    outward = line - centre
    assert np.all((n * outward).sum(1) > 0.9 * np.linalg.norm(outward, axis=1))
    assert np.allclose(np.linalg.norm(n, axis=1), 1) and np.allclose((n * t).sum(1), 0)
    assert np.allclose(n[8], [0, 1], atol=1e-9)           # down at the chin
    assert n[0, 0] < -0.99 and n[16, 0] > 0.99              # out at the ears


def test_numpy_forward_equals_a_direct_computation():
    model = random_model()
    x = np.random.default_rng(1).normal(size=(2, PATCH, PATCH)).astype(np.float32)
    assert np.allclose(forward(model, x), slow_forward(model.convs, model.hidden, model.out, x), atol=1e-4)


def test_the_patches_see_the_edge_at_their_centre_column():
    line = jaw()
    grey = face_crop(line, np.random.default_rng(0))
    patches, _ = outline_patches(grey, line)
    profile = patches.mean(axis=(0, 1))                     # along the normal, inside first
    c = PATCH // 2
    assert profile[:c - 3].mean() > 0.5 and profile[c + 3:].mean() < -0.5


def test_the_two_sides_are_read_as_mirror_images():
    """The crop flipped left to right, its outline flipped and reversed: each point but the
    chin gets its partner's offset, mirrored, from a network of random weights."""
    line = jaw(radii=(55.0, 80.0)) + np.random.default_rng(2).normal(0, 2, (17, 2))
    grey = face_crop(line, np.random.default_rng(3))
    model = random_model(4)
    cfg = OutlineNetConfig(along=True)
    moved = refine_outline(grey, line, model, cfg).offsets[0]
    flipped_line = line[::-1].copy()
    flipped_line[:, 0] = 199 - flipped_line[:, 0]
    back = refine_outline(np.ascontiguousarray(grey[:, ::-1]), flipped_line, model,
                          cfg).offsets[0][::-1]
    back[:, 0] *= -1
    keep = np.arange(17) != 8
    assert np.abs(moved[keep]).max() > 0.5                 # the random network moves them
    assert np.allclose(moved[keep], back[keep], atol=1e-3)


def test_kinds_pair_mirror_partners():
    assert all(KIND[j] == KIND[16 - j] for j in range(17)) and len(set(KIND)) == 9
    assert sum(MIRRORED) == 8 and not MIRRORED[8]


def test_config_checks():
    with pytest.raises(InvalidInput):
        OutlineNetConfig(blend=1.5)
    with pytest.raises(InvalidInput):
        OutlineNetConfig(iterations=0)
    with pytest.raises(InvalidInput):
        OutlineNetConfig(along="yes")


def test_a_result_without_an_outline_is_left_alone():
    found = SimpleNamespace(descent=SimpleNamespace(outline=None))
    assert refined_outline(None, found) is found


@needs_weights
def test_shipped_weights_reproduce_their_pytorch_outputs():
    model = load_outline_model()
    a = np.load(WEIGHTS_DIR / "outline_net.npz")
    assert np.allclose(forward(model, a["check_inputs"]), a["check_outputs"], atol=1e-4)


@needs_weights
def test_shipped_network_moves_a_jaw_line_onto_its_edge():
    """A synthetic face's outline put 5 px inside or outside its edge (across the line):
    the network's whole offset (blend 1) brings it nearer the edge, in the right direction
    at most points."""
    model = load_outline_model()
    line = jaw()
    n, _ = line_frames(line)
    for seed, shift in ((0, 5.0), (1, -5.0)):
        grey = face_crop(line, np.random.default_rng(seed), soft=2.0)
        start = line + shift * n
        moved = refine_outline(grey, start, model, OutlineNetConfig(blend=1.0)).positions
        across = ((moved - line) * n).sum(1)
        assert np.abs(across).mean() < 0.6 * abs(shift), (shift, across)
        step = ((moved - start) * n).sum(1)
        assert np.mean(step * -np.sign(shift) > 0) > 0.8, (shift, step)


@needs_weights
def test_shipped_metadata_names_its_data_command_and_convention():
    meta = json.loads((WEIGHTS_DIR / "outline_net.json").read_text())
    assert "faces68 training people" in meta["data"] and "calibration" in meta["data"]
    assert meta["command"].startswith("python -m core.training.outline_net")
    assert "outward normal" in meta["convention"] and "ibug68" in meta["convention"]
    assert meta["network"]["patch"] == PATCH and meta["network"]["spacing"] == SPACING
    assert (WEIGHTS_DIR / "outline_net.npz").stat().st_size < 2e6


@needs_weights
def test_the_default_locating_moves_the_descents_outline_by_the_network():
    """CornerConfig's default runs the network after the full stages: the outline is the
    descent's moved by ``refine_outline`` (its default blend), the inner points unchanged;
    off, the descent's outline as it is."""
    from dataclasses import replace
    from conftest import SMOKE
    from core.detection.detection import best_face, crop_face
    from core.io.images import read_image
    from core.io.imageops import to_grey
    from core.landmarks.locating import CornerConfig, load_corner_models, locate_in_image
    photo = SMOKE / "eos_lfpw" / "image_0010.png"
    if not photo.is_file():
        pytest.skip("the smoke photo (../shared/data/smoke) is not there")
    assert CornerConfig().outline_net == OutlineNetConfig() and OutlineNetConfig().enabled
    image = read_image(photo)
    crop = crop_face(image, best_face(image))
    models = load_corner_models()
    off = replace(CornerConfig(), outline_net=OutlineNetConfig(enabled=False))
    used, on_found = locate_in_image(image, crop, CornerConfig(), models)
    used_off, off_found = locate_in_image(image, crop, off, models)
    assert np.allclose(used.centre, used_off.centre)
    assert np.array_equal(on_found.descent.positions, off_found.descent.positions)
    expected = refine_outline(to_grey(used.image), off_found.descent.outline,
                              load_outline_model()).positions
    assert np.allclose(on_found.descent.outline, expected)
    assert np.abs(on_found.descent.outline - off_found.descent.outline).max() > 0.1
    assert "outline_net" in dict(on_found.timings) and "outline_net" not in dict(off_found.timings)
