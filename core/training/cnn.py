"""Train the corner network of ``core.landmarks.cnn``: ``python -m core.training.cnn``.

Data: faces68's training people less the calibration people (``person_split`` of the
training people, 0.15, salt likeness-calibration; on them the run-time settings are chosen,
``--evaluate``), the annotation's bias removed and moved to the model's convention as the
descent's ``core.training.descent`` takes it; each face cropped twice as the network sees faces
at run time, in the square that ``locate_in_image``'s last pass cuts around the corners found
(``training_crops``), the second copy mirrored.  The validation people of faces68 are never
read here.

Each epoch draws new samples: a share ``AUGMENTED`` of the crops replaced by a changed copy
(``core.training.descent.augment``: turned, scaled, shifted, gamma / gain / offset, for a share
a hard side light, sharpened or blurred, noise), and per crop and named point a start displaced
from the annotation as the descent's errors are (``START``: a mixture of Gaussians, crop px),
the patch read there turned (``ROTATION`` deg sigma) and scaled (``SCALE`` log sigma) about
the start; the target is the annotation's offset from the start in the patch's frame.  Loss:
the Euclidean distance (the measure the bench scores); Adam, cosine learning rate, batch 256.

Synthetic faces (``--synthetic SHARE``, off by default): each epoch a share SHARE of its crops
(as many crops as without) are synthetic model faces of ``core.training.synthetic_crops``
(a pool of ``--synthetic-faces``, seeded ``--synthetic-seed``), the rest a random subset of
the real ones; every crop then drawn as above.  Their targets are the model's landmark
vertices projected; ``--synthetic-points 6`` (the default) trains only the six corners on
them (their nose-tip vertex sits higher on the nose than faces68's annotation puts the tip).
``--init DIR`` starts from the first network of DIR/cnn.npz (fine-tuning) instead of a fresh
initialisation, ``--lr`` the one-cycle schedule's peak.

An ensemble (``--seeds 0,1,2``): one network per seed, each trained as above from its own
seed (its own crops' jitter, draws and initialisation) and saved under ``--members``/seedN
(outside the repository), then joined into one file (``ensemble``; format 2, ``network.members``), whose offsets the run time
averages.  ``--join DIR,DIR`` joins networks trained before.

Needs PyTorch (CPU) for training only; run time reads the arrays in numpy.  It lives in its own
venv, never in .venv: ``python3.11 -m venv /tmp/torchvenv && /tmp/torchvenv/bin/pip install
numpy==1.26.4 torch==2.13.0+cpu scipy opencv-python-headless`` and then
``OMP_NUM_THREADS=1 PYTHONPATH=. /tmp/torchvenv/bin/python -m core.training.cnn``.
"""

import argparse
import json
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..landmarks.cnn import (KIND, MIRRORED, PATCH, REMAKE, WEIGHTS_NAME, WEIGHTS_VERSION,
                             CnnConfig, CnnModel, forward, normalised, refine_with_cnn,
                             sample_patches)
from ..io.storage import WEIGHTS_DIR, save_weights

COMMAND = "python -m core.training.cnn"
#: The named points among the iBUG 68.
IBUG_SEVEN = [36, 39, 42, 45, 48, 54, 30]
#: Start displacement per axis: (share, sigma crop px) of a Gaussian mixture.
START = ((0.45, 1.5), (0.4, 3.0), (0.15, 6.0))
ROTATION, SCALE = 8.0, 0.08
AUGMENTED = 0.6
#: Jitter of the training crops' framing: centre (share of the side), log side, roll (deg).
CROP_JITTER = (0.03, 0.05, 3.0)
CHANNELS, HIDDEN = (16, 32, 64), 128
#: Output units: crop px over this.
OUT_SCALE = 4.0


def fit_records():
    """The faces68 training people less the calibration people (FaceRecords)."""
    from .datasets import calibration_split
    return calibration_split()[0]


def training_crops(records, seed=0, cache_dir="/tmp/likeness_cnn_crops", targets=IBUG_SEVEN,
                   mirror=None):
    """Grey crops (2n, 200, 200) uint8 and the annotation's points ``targets`` (indices of the
    68; default the seven named ones) (2n, len(targets), 2) crop px in the model's convention:
    every face twice, framed as ``locate_in_image``'s last pass frames a face
    (``core.detection.crop.face_square`` of its six corners, turned upright by their roll),
    from the annotation jittered (``CROP_JITTER``: centre share of the side, log side, roll
    deg, sigmas); the second copy mirrored (``mirror``: where each target goes, as
    ``corner_data.mirror_crops`` takes it; None: the seven's).  Cached outside the
    repository.  The outline network's trainer reads its crops here too."""
    import hashlib
    from pathlib import Path
    from ..io.images import read_image
    from ..io.imageops import to_grey
    from .convention import to_model_convention
    from .corner_data import FACES68_OFFSET, mirror_crops
    key = hashlib.sha256((repr([str(r.image) for r in records]) + repr(CROP_JITTER)
                          + repr(seed) + repr(list(targets))).encode()).hexdigest()[:16]
    cache = Path(cache_dir) / f"{key}.npz"
    if cache.is_file():
        with np.load(cache) as d:
            return d["grey"], d["points"]
    rng = np.random.default_rng(seed)
    grey = np.empty((2, len(records), 200, 200), np.uint8)
    points = np.empty((2, len(records), len(targets), 2))
    for i, rec in enumerate(records):
        p68 = to_model_convention(rec.points68 + FACES68_OFFSET)
        image = read_image(rec.image)
        for copy in range(2):
            crop = frame_face(image, p68, rng)
            grey[copy, i] = np.clip(to_grey(crop.image) + 0.5, 0, 255).astype(np.uint8)
            points[copy, i] = crop.from_original(p68[list(targets)])
    gb, pb = mirror_crops(grey[1], points[1], *(() if mirror is None else (mirror,)))
    grey, points = np.concatenate([grey[0], gb]), np.concatenate([points[0], pb])
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, grey=grey, points=points)
    return grey, points


def frame_face(image, p68, rng):
    """The FaceCrop (200 x 200) of one face framed as ``locate_in_image``'s last pass frames
    it: ``core.detection.crop.face_square`` of its six corners (``p68[IBUG_SEVEN[:6]]``, px)
    turned upright by their roll, jittered with ``rng`` by ``CROP_JITTER`` (roll, then
    centre, then log side).  The training crops of real faces and of synthetic ones
    (``core.training.synthetic_crops``)."""
    from ..detection.crop import crop_square, face_square
    p = p68[IBUG_SEVEN]
    d = p[3] - p[0]
    angle = np.degrees(np.arctan2(d[1], d[0])) + rng.normal(0, CROP_JITTER[2])
    centre, side = face_square(p, angle)
    centre = centre + rng.normal(0, CROP_JITTER[0], 2) * side
    side *= np.exp(rng.normal(0, CROP_JITTER[1]))
    return crop_square(image, centre, side, angle=angle)


def draw(grey, seven, rng):
    """One epoch's samples: normalised patches (n * 7, PATCH, PATCH) float32, kinds (n * 7,),
    targets (n * 7, 2) patch px (flipped points' x already negated)."""
    from .descent import augment
    grey, seven = grey.copy(), seven.copy()
    pick = np.nonzero(rng.random(len(grey)) < AUGMENTED)[0]
    grey[pick], seven[pick] = augment(grey[pick], seven[pick], rng)
    n, k = seven.shape[:2]
    shares, sigmas = np.array([s for s, _ in START]), np.array([s for _, s in START])
    sigma = sigmas[rng.choice(len(START), (n, k), p=shares / shares.sum())]
    starts = seven + rng.normal(0, 1, (n, k, 2)) * sigma[..., None]
    angles = np.radians(rng.normal(0, ROTATION, (n, k)))
    scales = np.exp(rng.normal(0, SCALE, (n, k)))
    patches = np.concatenate([sample_patches(g, s, a, c) for g, s, a, c
                              in zip(grey, starts, angles, scales)])
    d = (seven - starts).reshape(-1, 2)
    a, s = angles.ravel(), scales.ravel()
    local = np.stack([np.cos(a) * d[:, 0] + np.sin(a) * d[:, 1],
                      -np.sin(a) * d[:, 0] + np.cos(a) * d[:, 1]], 1) / s[:, None]
    flip = np.tile(np.array(MIRRORED), n)
    patches[flip] = patches[flip][:, :, ::-1]
    local[flip, 0] *= -1
    return normalised(patches), np.tile(np.array(KIND), n), local.astype(np.float32)


def network(channels=CHANNELS, hidden=HIDDEN, patch=PATCH, outputs=2 * 4):
    """The torch network of ``core.landmarks.cnn.forward``: per entry of ``channels`` a 3x3
    convolution (padding 1), ReLU and 2x2 max pooling on a (patch, patch) input; a hidden
    layer; ``outputs`` outputs (an (dx, dy) pair per kind of point: 8 for the corner network's
    four kinds)."""
    import torch.nn as nn
    layers, cin = [], 1
    for c in channels:
        layers += [nn.Conv2d(cin, c, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2)]
        cin = c
    side = patch // 2 ** len(channels)
    layers += [nn.Flatten(), nn.Linear(cin * side * side, hidden), nn.ReLU(),
               nn.Linear(hidden, outputs)]
    return nn.Sequential(*layers)


def as_model(net, meta=None, scale=OUT_SCALE):
    """The torch network's arrays as a core CnnModel (``scale``: crop px per output unit)."""
    ps = [p.detach().numpy().astype(np.float32) for p in net.parameters()]
    k = (len(ps) - 4) // 2
    convs = tuple((ps[2 * i], ps[2 * i + 1]) for i in range(k))
    return CnnModel(convs, (ps[2 * k], ps[2 * k + 1]), (ps[2 * k + 2], ps[2 * k + 3]),
                    scale, meta or {})


def load_into(net, model):
    """Copy a CnnModel's arrays (its first network) into the torch network ``net`` of the
    same layout, in place (the inverse of ``as_model``)."""
    import torch
    arrays = [a for wb in model.convs for a in wb] + list(model.hidden) + list(model.out)
    with torch.no_grad():
        for p, a in zip(net.parameters(), arrays):
            if tuple(p.shape) != a.shape:
                raise ValueError(f"the network to start from has an array of {a.shape}, "
                                 f"this layout {tuple(p.shape)}")
            p.copy_(torch.from_numpy(np.asarray(a, np.float32)))
    return net


def epoch_crops(grey, seven, synthetic, rng):
    """One epoch's crops (n, 200, 200), points (n, 7, 2) and which rows of ``draw``'s samples
    (n * 7,) to keep: all the real crops when ``synthetic`` is None; else (grey_s, seven_s,
    share, points): round(share n) synthetic crops drawn from that pool and the rest a random
    subset of the real ones, the synthetic crops' named points from ``points`` on dropped."""
    if synthetic is None:
        return grey, seven, None
    gs, ss, share, points = synthetic
    n = len(grey)
    ns = int(round(share * n))
    real = np.sort(rng.choice(n, n - ns, replace=False))
    syn = rng.choice(len(gs), ns, replace=len(gs) < ns)
    keep = np.ones((n, 7), bool)
    keep[n - ns:, points:] = False
    return (np.concatenate([grey[real], gs[syn]]), np.concatenate([seven[real], ss[syn]]),
            keep.ravel())


def train_network(grey, seven, epochs, seed=0, log=print, threads=1, checkpoint=None,
                  init=None, lr=2e-3, synthetic=None):
    """The torch network trained ``epochs`` epochs, and its training loss per epoch (px);
    ``checkpoint(net, epoch, history)`` is called after each epoch when given; ``init``: a
    CnnModel to start from (its first network); ``lr``: the one-cycle peak; ``synthetic``:
    (grey_s, seven_s, share, points) mixed in as ``epoch_crops`` says (None: real only)."""
    import torch
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    rng = np.random.default_rng(seed)
    net = network()
    if init is not None:
        load_into(net, init)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-5)
    rows = len(grey) * 7
    if synthetic is not None:           # the synthetic crops' dropped points
        rows -= int(round(synthetic[2] * len(grey))) * (7 - synthetic[3])
    n_batches = int(np.ceil(rows / 256))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=epochs * n_batches,
                                                pct_start=0.1)
    history = []
    for epoch in range(epochs):
        t = time.time()
        g, s, keep = epoch_crops(grey, seven, synthetic, rng)
        x, kind, y = draw(g, s, rng)
        if keep is not None:
            x, kind, y = x[keep], kind[keep], y[keep]
        x, y = torch.from_numpy(x[:, None]), torch.from_numpy(y / OUT_SCALE)
        kind = torch.from_numpy(kind.astype(np.int64))
        order = torch.from_numpy(rng.permutation(len(x)))
        total = 0.0
        net.train()
        for i in range(n_batches):
            b = order[i * 256:(i + 1) * 256]
            out = net(x[b]).view(-1, 4, 2)[torch.arange(len(b)), kind[b]]
            loss = torch.sqrt(((out - y[b]) ** 2).sum(1) + 1e-6).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(b)
        start_px = float(np.linalg.norm(y.numpy(), axis=1).mean()) * OUT_SCALE
        history.append(round(total / len(x) * OUT_SCALE, 4))
        log(f"epoch {epoch + 1}/{epochs}: training loss {history[-1]:.3f} px (starts "
            f"{start_px:.2f} px), {time.time() - t:.0f} s")
        if checkpoint is not None:
            checkpoint(net, epoch + 1, history)
    return net, history


def check_arrays(net, grey, seven, rng):
    """A few normalised patches (3, PATCH, PATCH) and the torch network's outputs (3, 8), for
    the test that the numpy forward equals it."""
    import torch
    x, _, _ = draw(grey[:1], seven[:1], rng)
    x = x[:3]
    with torch.no_grad():
        y = net(torch.from_numpy(x[:, None])).numpy()
    return x, y


def save(net, out_dir, grey, seven, seed, epochs, history, seconds, log=print, extra=None):
    """Write cnn.npz/.json of a torch network to ``out_dir``; ``extra``: the options beyond
    the default training (``train``'s ``options``), recorded in the metadata's command,
    data and training when given."""
    model = as_model(net)
    cx, cy = check_arrays(net, grey, seven, np.random.default_rng(seed + 1))
    arrays = {}
    for i, (w, b) in enumerate(model.convs):
        arrays[f"conv{i}_weight"], arrays[f"conv{i}_bias"] = w, b
    arrays.update(hidden_weight=model.hidden[0], hidden_bias=model.hidden[1],
                  out_weight=model.out[0], out_bias=model.out[1],
                  check_inputs=cx, check_outputs=cy)
    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": "faces68 training people of person_split (research use) less the "
                "calibration people (person_split of those, 0.15, salt likeness-calibration), "
                "annotation bias removed and moved to the model's convention, every face "
                "twice in the square of its six corners turned upright (training_crops, "
                f"jitter {list(CROP_JITTER)}), once mirrored; each epoch a share augmented "
                "(core.training.descent.augment) and the seven named points' patches read "
                "from displaced, turned and scaled starts",
        "command": COMMAND + f" --epochs {epochs} --seed {seed}",
        "package": "PyTorch (CPU) for training only, in its own venv; run time is numpy",
        "convention": "ibug68-300w",
        "network": {"patch": PATCH, "convs": len(CHANNELS), "channels": list(CHANNELS),
                    "hidden": HIDDEN, "scale": OUT_SCALE, "kinds": list(KIND),
                    "mirrored": list(MIRRORED)},
        "training": {"start_mixture": [list(s) for s in START], "rotation_deg": ROTATION,
                     "log_scale": SCALE, "augmented_share": AUGMENTED, "epochs": epochs,
                     "seed": seed, "optimiser": "Adam, one-cycle lr 2e-3, batch 256, "
                     "weight decay 1e-5", "loss": "Euclidean distance"},
        "metrics": {"training_seconds": round(seconds, 1),
                    "training_loss_px_per_epoch": history},
    }
    if extra:
        meta["command"] += "".join(f" --{k.replace('_', '-')} {v}" for k, v in extra["flags"])
        meta["training"].update(extra["training"])
        if "synthetic" in extra["training"]:
            meta["data"] += ("; mixed with synthetic model faces (core.training.synthetic_crops: "
                             "the model's landmark vertices projected, exact), "
                             "training.synthetic says how")
    npz = save_weights(WEIGHTS_NAME, arrays, meta, out_dir)
    log(f"wrote {npz} ({npz.stat().st_size / 1e6:.2f} MB)")
    return npz



def _options(meta):
    """The flags of a single network's command beyond --epochs and --seed (e.g. the synthetic
    mix), for the joined file's command; "" for the default training."""
    cmd, seed = meta["command"], meta["training"].get("seed")
    return cmd.split(f" --seed {seed}", 1)[1] if f" --seed {seed}" in cmd else ""


def ensemble(dirs, out_dir=WEIGHTS_DIR, log=print):
    """Join the single networks of cnn.npz/.json in ``dirs`` (each written by ``train``) into
    one format-2 file in ``out_dir``: the first's arrays under their own names, network j's
    prefixed ``m{j}_`` (its check patches and outputs too), the members' seeds, commands,
    checksums and training metrics in the metadata."""
    from ..io.storage import load_weights
    arrays, members, first = {}, [], None
    for j, d in enumerate(dirs):
        a, meta = load_weights(WEIGHTS_NAME, {1, WEIGHTS_VERSION}, d, REMAKE)
        if int(meta["network"].get("members", 1)) != 1:
            raise ValueError(f"{d}/cnn.npz is already an ensemble; join single networks")
        first = first or meta
        if meta["network"] != first["network"]:
            raise ValueError(f"{d}/cnn.npz is not of the first network's layout")
        arrays.update({(f"m{j}_" if j else "") + k: v for k, v in a.items()})
        members.append({"seed": meta["training"]["seed"], "command": meta["command"],
                        "sha256": meta["sha256"], "metrics": meta["metrics"]})
    seeds = ",".join(str(m["seed"]) for m in members)
    epochs = first["training"]["epochs"]
    meta = {**first, "format_version": WEIGHTS_VERSION,
            "command": COMMAND + f" --epochs {epochs} --seeds {seeds}" + _options(first),
            "network": {**first["network"], "members": len(members)},
            "training": {**first["training"], "seed": None, "seeds": [m["seed"] for m in members]},
            "metrics": {"training_seconds": round(sum(m["metrics"]["training_seconds"]
                                                      for m in members), 1)},
            "members": members}
    for k in ("format", "sha256", "arrays"):
        meta.pop(k, None)
    npz = save_weights(WEIGHTS_NAME, arrays, meta, out_dir)
    log(f"wrote {npz} ({npz.stat().st_size / 1e6:.2f} MB): {len(members)} networks, seeds "
        f"{seeds}")
    return npz


def train(out_dir=WEIGHTS_DIR, epochs=20, seed=0, log=print, threads=1, every=0,
          options=None):
    """Train and save cnn.npz/.json to ``out_dir`` (with ``every``, also the network after
    every ``every``-th epoch to out_dir/epochN, for choosing on the calibration people).
    ``options``: a ``TrainOptions`` (None: the default training, real crops only, a fresh
    network)."""
    from pathlib import Path
    o = options or TrainOptions()
    t0 = time.time()
    grey, seven = training_crops(fit_records(), seed)
    log(f"{len(grey)} training crops (calibration people left out), {time.time() - t0:.0f} s")
    synthetic, extra = None, {"flags": [], "training": {}}
    if o.synthetic > 0:
        from dataclasses import asdict
        from .synthetic_crops import SyntheticCropConfig, synthetic_crops
        gs, ss = synthetic_crops(o.synthetic_faces, o.synthetic_seed, SyntheticCropConfig(),
                                 log=log)
        synthetic = (gs, ss, o.synthetic, o.synthetic_points)
        log(f"{len(gs)} synthetic crops (seed {o.synthetic_seed}), share {o.synthetic} of "
            f"each epoch, their first {o.synthetic_points} named points trained, "
            f"{time.time() - t0:.0f} s")
        extra["flags"] += [("synthetic", o.synthetic), ("synthetic_faces", o.synthetic_faces),
                           ("synthetic_seed", o.synthetic_seed),
                           ("synthetic_points", o.synthetic_points)]
        extra["training"]["synthetic"] = {
            "share": o.synthetic, "faces": o.synthetic_faces, "seed": o.synthetic_seed,
            "points": o.synthetic_points, "generator": "core.training.synthetic_crops",
            "config": {k: list(v) if isinstance(v, tuple) else v
                       for k, v in asdict(SyntheticCropConfig()).items()}}
    init = None
    if o.init:
        from ..io.storage import load_weights
        from ..landmarks.cnn import load_cnn_model
        init = load_cnn_model(o.init)
        _, init_meta = load_weights(WEIGHTS_NAME, {1, WEIGHTS_VERSION}, o.init, REMAKE)
        extra["flags"].append(("init", o.init))
        extra["training"]["init"] = {"from": str(o.init), "sha256": init_meta.get("sha256"),
                                     "member": 0, "command": init_meta.get("command")}
        log(f"starting from the first network of {o.init}/cnn.npz")
    if o.lr != 2e-3:
        extra["flags"].append(("lr", o.lr))
        extra["training"]["peak_lr"] = o.lr
        extra["training"]["optimiser"] = (f"Adam, one-cycle lr {o.lr:g}, batch 256, weight "
                                          "decay 1e-5")

    def checkpoint(net, epoch, history):
        if every and epoch % every == 0 and epoch < epochs:
            save(net, Path(out_dir) / f"epoch{epoch}", grey, seven, seed, epoch, history,
                 time.time() - t0, log, extra)
    net, history = train_network(grey, seven, epochs, seed, log, threads, checkpoint, init,
                                 o.lr, synthetic)
    return save(net, out_dir, grey, seven, seed, epochs, history, time.time() - t0, log,
                extra if extra["flags"] else None)


@dataclass(frozen=True)
class TrainOptions:
    """Beyond the default training: synthetic, the share of each epoch's crops that are
    synthetic (0: none); synthetic_faces, the pool's size; synthetic_seed, its seed;
    synthetic_points, how many of the seven named points (NAMES order) train on them (6:
    the corners); init, a directory whose cnn.npz's first network to start from (None: a
    fresh one); lr, the one-cycle schedule's peak learning rate."""

    synthetic: float = 0.0
    synthetic_faces: int = 2400
    synthetic_seed: int = 0
    synthetic_points: int = 6
    init: str = None
    lr: float = 2e-3


def reference_fixture(path, seed=0):
    """A tiny network of the same layout (channels 2, 3, 4; hidden 6), PyTorch's default
    initialisation, three random patches and PyTorch's outputs, as an npz for the test that
    ``core.landmarks.cnn.forward`` computes what PyTorch does
    (tests/core/landmarks/data/cnn_reference.npz)."""
    import torch
    torch.manual_seed(seed)
    net = network((2, 3, 4), 6)
    x = np.random.default_rng(seed).normal(size=(3, PATCH, PATCH)).astype(np.float32)
    with torch.no_grad():
        y = net(torch.from_numpy(x[:, None])).numpy()
    model = as_model(net)
    arrays = {f"conv{i}_{n}": a for i, wb in enumerate(model.convs)
              for n, a in zip(("weight", "bias"), wb)}
    arrays.update(hidden_weight=model.hidden[0], hidden_bias=model.hidden[1],
                  out_weight=model.out[0], out_bias=model.out[1], inputs=x, outputs=y,
                  torch_version=np.array(torch.__version__))
    np.savez_compressed(path, **arrays)


def calibration_cache(path, every=2, log=print):
    """Run the shipped corner pipeline (``locate_in_image``, default config) on every
    ``every``-th face of the calibration people, in the shipped detector's crops (the
    annotation's ``reference_square`` where it misses), and save its last crops and points
    for ``evaluate``: an npz of grey (n, 200, 200), points (n, 7, 2) and truth (n, 7, 2) in
    the model's convention, crop px of the last crop."""
    from ..detection.crop import crop_square
    from ..detection.detection import crop_face, detect_faces
    from ..io.images import read_image
    from ..io.imageops import to_grey
    from ..landmarks.locating import CornerConfig, load_corner_models, locate_in_image
    from ..landmarks.points import NAMES
    from .convention import to_model_convention
    from .corner_data import FACES68_OFFSET, reference_square
    from .datasets import calibration_split
    from .face_boxes import matching_detection
    cal = calibration_split()[1]
    models, grey, points, truth = load_corner_models(), [], [], []
    for i, rec in enumerate(cal[::every]):
        image = read_image(rec.image)
        six = np.array([rec.points[n] for n in NAMES[:6]])
        det = matching_detection(detect_faces(image), six)
        crop = (crop_face(image, det) if det is not None
                else crop_square(image, *reference_square(six)))
        again, found = locate_in_image(image, crop, CornerConfig(cnn=CnnConfig(enabled=False)),
                                       models)          # the points the network refines
        grey.append(to_grey(again.image))
        points.append(found.descent.positions[:7])
        truth.append(again.from_original(
            to_model_convention(rec.points68 + FACES68_OFFSET)[IBUG_SEVEN]))
        if i % 50 == 0:
            log(f"calibration face {i + 1} of {len(cal[::every])}")
    np.savez_compressed(path, grey=np.array(grey), points=np.array(points),
                        truth=np.array(truth))


def evaluate(cache, directory, log=print, members=(None,), iterations=(1, 2, 3),
             blends=(0.5, 0.75, 1.0), reference=CnnConfig(enabled=True, members=1),
             against=None):
    """Six-corner NME and nose px on the pipeline's last crops of the calibration people
    (``cache``: an npz of grey (n, 200, 200), points (n, 7, 2) found by the shipped
    pipeline there, truth (n, 7, 2) in the model's convention) for ensemble sizes
    (``members``: CnnConfig.members, None all), iterations and blends; each row paired
    against the pipeline without the network and against ``reference`` (by default the
    file's first network alone at the default blend), run on the file in ``against`` when
    given (another training to compare with, paired; None: ``directory``'s)."""
    from ..landmarks.cnn import load_cnn_model
    a = np.load(cache)
    model = load_cnn_model(directory)
    ref_model = model if against is None else load_cnn_model(against)
    truth, found = a["truth"], a["points"]
    eye = np.linalg.norm(truth[:, 3] - truth[:, 0], axis=1)

    def score(p):
        e = np.linalg.norm(p - truth, axis=-1)
        return e[:, :6].mean(1) / eye, e[:, 6]

    def run(cfg, net=model):
        return score(np.array([refine_with_cnn(g, f, net, cfg).positions
                               for g, f in zip(a["grey"], found)]))

    def paired(d):
        return f"{d.mean():+.5f} se {d.std(ddof=1) / np.sqrt(len(d)):.5f}"
    base, nose = score(found)
    ref, ref_nose = run(reference, ref_model)
    log(f"{len(truth)} faces, {len(model.members)} networks; pipeline without the network: "
        f"six-corner NME {base.mean():.5f}, nose {nose.mean():.2f} px; reference (members "
        f"{reference.members}, blend {reference.blend}, iterations {reference.iterations}"
        f"{'' if against is None else ', of ' + str(against)}): "
        f"NME {ref.mean():.5f}, nose {ref_nose.mean():.2f} px")
    for k in members:
        for it in iterations:
            for blend in blends:
                nme, nz = run(CnnConfig(enabled=True, iterations=it, blend=blend, members=k))
                log(f"members {k or len(model.members)} iterations {it} blend {blend}: NME "
                    f"{nme.mean():.5f} (paired {paired(nme - base)}; against the reference "
                    f"{paired(nme - ref)}), nose {nz.mean():.2f} px (against the reference "
                    f"{paired(nz - ref_nose)})")


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", default=None, metavar="S,S,...",
                    help="an ensemble: one network per seed under --members/seedS, joined in --out")
    ap.add_argument("--members", default="/tmp/likeness_cnn_members", metavar="DIR",
                    help="where --seeds writes each seed's network")
    ap.add_argument("--join", default=None, metavar="DIR,DIR,...",
                    help="only join the single networks in these directories into --out")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoints", type=int, default=0, metavar="K",
                    help="also save the network every K epochs under --out/epochN")
    ap.add_argument("--out", default=str(WEIGHTS_DIR), help="weights directory")
    ap.add_argument("--synthetic", type=float, default=0.0, metavar="SHARE",
                    help="share of each epoch's crops that are synthetic model faces "
                         "(core.training.synthetic_crops; default 0: none)")
    ap.add_argument("--synthetic-faces", type=int, default=TrainOptions.synthetic_faces,
                    metavar="N", help="the synthetic pool's size")
    ap.add_argument("--synthetic-seed", type=int, default=0, metavar="S")
    ap.add_argument("--synthetic-points", type=int, default=6, choices=(6, 7),
                    help="train the synthetic crops' six corners (6) or the nose tip too (7)")
    ap.add_argument("--init", default=None, metavar="DIR",
                    help="start from the first network of DIR/cnn.npz (fine-tuning)")
    ap.add_argument("--lr", type=float, default=2e-3, help="one-cycle peak learning rate")
    ap.add_argument("--reference-fixture", metavar="NPZ", default=None,
                    help="only write the test fixture of a tiny network and its outputs")
    ap.add_argument("--make-cache", metavar="NPZ", default=None,
                    help="only run the shipped pipeline on the calibration people (every "
                         "2nd face) and save its points for --evaluate")
    ap.add_argument("--evaluate", metavar="NPZ", default=None,
                    help="only score --out's network on a cache of the pipeline's points")
    ap.add_argument("--evaluate-members", default="all", metavar="K,K,...",
                    help="with --evaluate: ensemble sizes to score (CnnConfig.members; 'all')")
    ap.add_argument("--evaluate-iterations", default="1,2,3", metavar="I,I,...",
                    help="with --evaluate: iterations to score")
    ap.add_argument("--evaluate-against", default=None, metavar="DIR",
                    help="with --evaluate: pair every row against DIR's cnn.npz (another "
                         "training) instead of --out's first network")
    ap.add_argument("--against-members", default="1", metavar="K",
                    help="with --evaluate-against: how many of its networks ('all': every one)")
    args = ap.parse_args(argv)
    log = lambda s: print(s, flush=True)  # noqa: E731
    if args.reference_fixture:
        reference_fixture(args.reference_fixture)
        return
    if args.make_cache:
        calibration_cache(args.make_cache, log=log)
        return
    if args.evaluate:
        ks = [None if k == "all" else int(k) for k in args.evaluate_members.split(",")]
        its = [int(i) for i in args.evaluate_iterations.split(",")]
        k = None if args.against_members == "all" else int(args.against_members)
        evaluate(args.evaluate, args.out, log, ks, its,
                 reference=CnnConfig(enabled=True, members=k), against=args.evaluate_against)
        return
    if args.join:
        ensemble(args.join.split(","), args.out, log)
        return
    options = TrainOptions(args.synthetic, args.synthetic_faces, args.synthetic_seed,
                           args.synthetic_points, args.init, args.lr)
    if args.seeds:
        from pathlib import Path
        seeds = [int(s) for s in args.seeds.split(",")]
        dirs = [Path(args.members) / f"seed{s}" for s in seeds]
        for s, d in zip(seeds, dirs):
            train(d, args.epochs, s, log, args.threads, args.checkpoints, options)
        ensemble(dirs, args.out, log)
        return
    train(args.out, args.epochs, args.seed, log, args.threads, args.checkpoints, options)


if __name__ == "__main__":
    sys.exit(main())
