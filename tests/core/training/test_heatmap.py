"""The heatmap network's trainer (core.training.heatmap): its --quick run writes a file that the
run time reads, whose stored PyTorch outputs the numpy forward reproduces; its soft-argmax is
the run time's.  Skipped without PyTorch (a training-only package)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")


def test_the_soft_argmax_is_the_run_times():
    from core.landmarks.heatmap import soft_argmax
    from core.training.heatmap import torch_soft_argmax
    logits = np.random.default_rng(0).normal(0, 3, (2, 5, 40, 40)).astype(np.float32)
    want, _ = soft_argmax(logits)
    got, p, _ = torch_soft_argmax(torch.from_numpy(logits))
    assert np.allclose(got.numpy(), want, atol=1e-3)
    assert np.allclose(p.sum(-1).numpy(), 1, atol=1e-5)


def test_quick_training_writes_a_file_the_run_time_reproduces(tmp_path):
    from core.io.storage import load_weights
    from core.landmarks.heatmap import forward, load_heatmap_model, locate_heatmap
    from core.training.heatmap import NAMED, QUICK_CHANNELS, main
    main(["--quick", "--out", str(tmp_path)])
    a, meta = load_weights("heatmap", {1}, tmp_path)
    assert meta["network"]["channels"] == list(QUICK_CHANNELS)
    assert "--quick" in meta["command"] and meta["convention"] == "ibug68-300w"
    assert len(meta["metrics"]["training_error_px_per_epoch"]) == 1
    load_heatmap_model.cache_clear()
    model = load_heatmap_model(str(tmp_path))
    got = forward(model, a["check_inputs"])[:, list(NAMED)]
    assert np.allclose(got, a["check_outputs"], atol=1e-4 * np.abs(a["check_outputs"]).max() + 1e-6)
    pts = locate_heatmap(np.full((200, 200), 128.0), model).points
    assert pts.shape == (68, 2) and np.isfinite(pts).all()


def test_the_network_is_the_run_times_layout():
    from core.training.heatmap import network, as_model
    from core.landmarks.heatmap import forward
    torch.manual_seed(0)
    net = network((2, 3, 4, 4), 2)
    x = np.random.default_rng(1).normal(size=(2, 80, 80)).astype(np.float32)
    with torch.no_grad():
        want = net(torch.from_numpy(x[:, None])).numpy()
    assert np.allclose(forward(as_model(net), x), want, atol=1e-5)


def test_the_input_side_is_a_flag_the_file_and_its_command_keep(tmp_path):
    from core.io.storage import load_weights
    from core.landmarks.heatmap import forward, load_heatmap_model, locate_heatmap
    from core.training.heatmap import NAMED, main
    main(["--quick", "--input", "96", "--up", "3", "--out", str(tmp_path)])
    a, meta = load_weights("heatmap", {1}, tmp_path)
    assert (meta["network"]["input"], meta["network"]["heat"]) == (96, 96)
    assert "--input 96 --up 3" in meta["command"]
    assert a["check_inputs"].shape == (1, 96, 96) and a["check_outputs"].shape == (1, 7, 96, 96)
    load_heatmap_model.cache_clear()
    model = load_heatmap_model(str(tmp_path))
    assert (model.input_side, model.heat) == (96, 96)
    got = forward(model, a["check_inputs"])[:, list(NAMED)]
    assert np.allclose(got, a["check_outputs"], atol=1e-4 * np.abs(a["check_outputs"]).max() + 1e-6)
    assert np.isfinite(locate_heatmap(np.full((200, 200), 128.0), model, window=5).points).all()
    with pytest.raises(ValueError, match="multiple of 8"):
        main(["--quick", "--input", "100", "--out", str(tmp_path / "bad")])
