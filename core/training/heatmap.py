"""Train the whole-face heatmap network of ``core.landmarks.heatmap``: ``python -m core.training.heatmap``.

Data: faces68's training people less the calibration people (``core.training.cnn.fit_records``;
the calibration people are where its settings are chosen, the validation people are never
read), every face twice in the square ``locate_in_image``'s last pass cuts around its six
corners (``core.training.cnn.training_crops`` with all 68 points, jittered by its
``CROP_JITTER``), the second copy mirrored; the annotation's bias removed and moved to the
model's convention as the corner network's training takes it.

Each epoch a share ``AUGMENTED`` of the crops is replaced by a changed copy
(``core.training.descent.augment``: turned, scaled, shifted, gamma / gain / offset, for a share
a hard side light, sharpened or blurred, noise); every crop is then box-filtered to the
network's input (``core.landmarks.heatmap.downsampled``) and normalised.  Loss per point: the
Euclidean distance (crop px) of the soft-argmax point from the annotation, the seven named
points weighted ``NAMED_WEIGHT``, plus ``HEAT_WEIGHT`` times the softmax's expected squared
distance from the annotation in heatmap cells (a light heatmap term that keeps the maps peaked
at the point).  Adam, one-cycle learning rate, batch ``BATCH``.

``--input N``: the network's input side, px (default ``INPUT`` = 80: 2.5 crop px a pixel; a
multiple of 8 for the four stages), stored in the json's ``network.input`` and read back by
``core.landmarks.heatmap.load_heatmap_model``; ``--up U``: the decoder's up stages (default 2:
heatmaps of N / 2 cells; 3: N cells).
``--quick``: a tiny network on a few faces for one epoch (the test that the trainer runs).
``--checkpoints K``: the network also after every K-th epoch under OUT/epochN (to choose the
epochs on the calibration people).

Needs PyTorch (CPU) for training only (its own venv, as ``core.training.cnn`` says):
``OMP_NUM_THREADS=1 PYTHONPATH=. /tmp/torchvenv/bin/python -m core.training.heatmap --out DIR``.
"""

import argparse
import sys
import time

import numpy as np

from ..io.storage import WEIGHTS_DIR, save_weights
from ..landmarks.points import POINTS
from ..landmarks.heatmap import (CROP, INPUT, WEIGHTS_NAME, WEIGHTS_VERSION, HeatmapModel,
                                 downsampled, forward, normalised, soft_argmax)

COMMAND = "python -m core.training.heatmap"
CHANNELS, UP = (16, 32, 48, 64), 2
QUICK_CHANNELS = (4, 6, 8, 8)
AUGMENTED = 0.8
NAMED_WEIGHT = 2.0
HEAT_WEIGHT = 0.5
BATCH = 32
#: The seven named points (six corners, nose tip) as iBUG indices, weighed NAMED_WEIGHT.
NAMED = POINTS[:7]


def network(channels=CHANNELS, up=UP, points=68):
    """The torch module of ``core.landmarks.heatmap.forward``: ``enc`` stages of two 3x3
    convolutions (ReLU), 2x2 max pooling between them; ``dec`` stages of nearest 2x
    upsampling, the skip concatenated, a 3x3 convolution (ReLU); a 1x1 ``head``."""
    import torch
    import torch.nn as nn
    import torch.nn.functional as F

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.enc = nn.ModuleList()
            cin = 1
            for c in channels:
                self.enc.append(nn.ModuleList([nn.Conv2d(cin, c, 3, padding=1),
                                               nn.Conv2d(c, c, 3, padding=1)]))
                cin = c
            self.dec = nn.ModuleList()
            for j in range(up):
                skip = channels[len(channels) - 2 - j]
                self.dec.append(nn.Conv2d(cin + skip, skip, 3, padding=1))
                cin = skip
            self.head = nn.Conv2d(cin, points, 1)

        def forward(self, x):
            skips = []
            for i, (a, b) in enumerate(self.enc):
                x = F.relu(b(F.relu(a(x))))
                if i < len(self.enc) - 1:
                    skips.append(x)
                    x = F.max_pool2d(x, 2)
            for conv in self.dec:
                x = F.interpolate(x, scale_factor=2, mode="nearest")
                x = F.relu(conv(torch.cat([x, skips.pop()], 1)))
            return self.head(x)
    return Net()


def arrays_of(net):
    """The torch network's parameters as the npz arrays ``load_heatmap_model`` reads."""
    a = {}
    g = lambda m: (m.weight.detach().numpy().astype(np.float32),  # noqa: E731
                   m.bias.detach().numpy().astype(np.float32))
    for i, (c1, c2) in enumerate(net.enc):
        (a[f"enc{i}a_weight"], a[f"enc{i}a_bias"]), (a[f"enc{i}b_weight"], a[f"enc{i}b_bias"]) \
            = g(c1), g(c2)
    for j, c in enumerate(net.dec):
        a[f"dec{j}_weight"], a[f"dec{j}_bias"] = g(c)
    a["head_weight"], a["head_bias"] = g(net.head)
    return a


def as_model(net, meta=None, side=INPUT):
    """The torch network (input ``side`` px) as a core HeatmapModel (numpy arrays)."""
    a = arrays_of(net)
    pair = lambda n: (a[n + "_weight"], a[n + "_bias"])  # noqa: E731
    return HeatmapModel(tuple((pair(f"enc{i}a"), pair(f"enc{i}b")) for i in range(len(net.enc))),
                        tuple(pair(f"dec{j}") for j in range(len(net.dec))), pair("head"),
                        meta or {}, side)


def torch_soft_argmax(logits, crop=CROP):
    """The torch twin of ``core.landmarks.heatmap.soft_argmax`` for logits (n, K, H, W):
    points (n, K, 2) crop px, the softmax (n, K, H*W) and the cells' centres (H*W, 2)."""
    import torch
    n, k, h, w = logits.shape
    p = torch.softmax(logits.reshape(n, k, h * w), dim=-1)
    cx = (torch.arange(w, dtype=torch.float32) + 0.5) * crop / w - 0.5
    cy = (torch.arange(h, dtype=torch.float32) + 0.5) * crop / h - 0.5
    cells = torch.stack([cx.repeat(h), cy.repeat_interleave(w)], 1)
    return p @ cells, p, cells


def epoch_inputs(grey, points, rng, augmented=AUGMENTED, side=INPUT):
    """One epoch's network inputs (n, side, side) float32 and targets (n, 68, 2) crop px:
    a share ``augmented`` of the crops replaced by ``augment``'s changed copies."""
    from .descent import augment
    g, p = grey.copy(), points.copy()
    pick = np.nonzero(rng.random(len(g)) < augmented)[0]
    if len(pick):
        g[pick], p[pick] = augment(g[pick], p[pick], rng)
    x = np.concatenate([downsampled(g[i:i + 256], side) for i in range(0, len(g), 256)])
    return normalised(x), p.astype(np.float32)


def train_network(grey, points, epochs, seed=0, channels=CHANNELS, up=UP, lr=2e-3, log=print,
                  checkpoint=None, side=INPUT):
    """The torch network trained ``epochs`` epochs and its training loss per epoch (mean
    point error, crop px); ``checkpoint(net, epoch, history)`` after each epoch."""
    import torch
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    net = network(channels, up)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-5)
    n_batches = int(np.ceil(len(grey) / BATCH))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=epochs * n_batches,
                                                pct_start=0.15)
    weight = torch.ones(points.shape[1])
    weight[list(NAMED)] = NAMED_WEIGHT
    weight = weight / weight.mean()
    history = []
    for epoch in range(epochs):
        t = time.time()
        x, y = epoch_inputs(grey, points, rng, side=side)
        x, y = torch.from_numpy(x[:, None]), torch.from_numpy(y)
        order = torch.from_numpy(rng.permutation(len(x)))
        total, named = 0.0, 0.0
        net.train()
        for i in range(n_batches):
            b = order[i * BATCH:(i + 1) * BATCH]
            logits = net(x[b])
            cell = CROP / logits.shape[-1]
            pts, p, cells = torch_soft_argmax(logits)
            dist = torch.sqrt(((pts - y[b]) ** 2).sum(-1) + 1e-6)       # (B, 68)
            d2 = ((cells[None, None] - y[b][:, :, None]) ** 2).sum(-1) / cell ** 2
            heat = (p * d2).sum(-1)                                        # (B, 68)
            loss = ((dist + HEAT_WEIGHT * heat) * weight).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += dist.mean().item() * len(b)
            named += dist[:, list(NAMED)].mean().item() * len(b)
        history.append(round(total / len(x), 4))
        log(f"epoch {epoch + 1}/{epochs}: training error {history[-1]:.3f} px (the seven "
            f"{named / len(x):.3f} px), {time.time() - t:.0f} s")
        if checkpoint is not None:
            checkpoint(net, epoch + 1, history)
    return net, history


def check_arrays(net, grey, rng, side=INPUT):
    """One network input (1, side, side) and the torch network's logits of the seven named
    points' heatmaps for it (1, 7, heat, heat), for the test that the numpy forward equals
    it."""
    import torch
    x, _ = epoch_inputs(grey[:1], np.zeros((1, 68, 2)), rng, augmented=0.0, side=side)
    with torch.no_grad():
        y = net(torch.from_numpy(x[:, None])).numpy()[:, list(NAMED)]
    return x, y


def save(net, out_dir, grey, seed, epochs, history, seconds, command, channels, up, faces,
         log=print, side=INPUT):
    """Write heatmap.npz/.json of a torch network (input ``side`` px) to ``out_dir``."""
    arrays = arrays_of(net)
    cx, cy = check_arrays(net, grey, np.random.default_rng(seed + 1), side)
    arrays.update(check_inputs=cx, check_outputs=cy)
    pts, _ = soft_argmax(cy)
    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": f"faces68 training people of person_split (research use) less the calibration "
                f"people ({faces} faces), annotation bias removed and moved to the model's "
                f"convention, every face twice in the square of its six corners turned upright "
                f"(core.training.cnn.training_crops with all 68 points), once mirrored; each "
                f"epoch a share {AUGMENTED} augmented (core.training.descent.augment)",
        "command": command,
        "package": "PyTorch (CPU) for training only, in its own venv; run time is numpy",
        "convention": "ibug68-300w",
        "network": {"input": side, "crop": CROP, "channels": list(channels), "up": up,
                    "points": 68, "order": "iBUG 68", "heat": side // 2 ** (len(channels) - 1 - up),
                    "read": "soft-argmax over each heatmap's cells"},
        "training": {"epochs": epochs, "seed": seed, "augmented_share": AUGMENTED,
                     "named_weight": NAMED_WEIGHT, "heat_weight": HEAT_WEIGHT,
                     "optimiser": f"Adam, one-cycle lr 2e-3, batch {BATCH}, weight decay 1e-5",
                     "loss": "Euclidean distance crop px + heat_weight x the softmax's "
                             "expected squared distance in cells"},
        "metrics": {"training_seconds": round(seconds, 1),
                    "training_error_px_per_epoch": history,
                    "check_points_px": np.round(pts, 3).tolist()[0]},
    }
    npz = save_weights(WEIGHTS_NAME, arrays, meta, out_dir)
    log(f"wrote {npz} ({npz.stat().st_size / 1e6:.2f} MB)")
    return npz


def train(out_dir=WEIGHTS_DIR, epochs=24, seed=0, log=print, every=0, quick=False, side=INPUT,
          up=UP):
    """Train and save heatmap.npz/.json to ``out_dir`` (with ``every``, also the network after
    every ``every``-th epoch to out_dir/epochN); ``side``: the input side, px; ``up``: the
    decoder's up stages; ``quick``: a tiny network on 12 faces, one epoch."""
    if side % 2 ** (len(CHANNELS) - 1) or side < 2 ** len(CHANNELS) or not 0 <= up < len(CHANNELS):
        raise ValueError(f"--input is a multiple of {2 ** (len(CHANNELS) - 1)} from "
                         f"{2 ** len(CHANNELS)} and --up from 0 to {len(CHANNELS) - 1}; got "
                         f"{side} and {up}.")
    from pathlib import Path
    from ..landmarks.points import IBUG68_MIRROR
    from .cnn import fit_records, training_crops
    t0 = time.time()
    records = fit_records()
    channels = QUICK_CHANNELS if quick else CHANNELS
    if quick:
        records, epochs = records[:12], 1
    grey, points = training_crops(records, seed, "/tmp/likeness_heatmap_crops", range(68),
                                  IBUG68_MIRROR)
    log(f"{len(grey)} training crops (calibration people left out), {time.time() - t0:.0f} s")
    command = (COMMAND + f" --epochs {epochs} --seed {seed}"
               + (f" --input {side}" if side != INPUT else "") + (f" --up {up}" if up != UP else "")
               + (" --quick" if quick else ""))

    def checkpoint(net, epoch, history):
        if every and epoch % every == 0 and epoch < epochs:
            save(net, Path(out_dir) / f"epoch{epoch}", grey, seed, epoch, history,
                 time.time() - t0, command + f" (after epoch {epoch})", channels, up,
                 len(records), log, side)
    net, history = train_network(grey, points, epochs, seed, channels, up, log=log,
                                 checkpoint=checkpoint, side=side)
    return save(net, out_dir, grey, seed, epochs, history, time.time() - t0, command,
                channels, up, len(records), log, side)


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=24)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoints", type=int, default=0, metavar="K",
                    help="also save the network every K epochs under --out/epochN")
    ap.add_argument("--input", type=int, default=INPUT, metavar="N",
                    help="the network's input side, px (default %(default)s)")
    ap.add_argument("--up", type=int, default=UP, metavar="U",
                    help="the decoder's up stages (default %(default)s: heatmaps of N / 2 cells)")
    ap.add_argument("--quick", action="store_true",
                    help="a tiny network on 12 faces for one epoch (a check that it runs)")
    ap.add_argument("--out", default=str(WEIGHTS_DIR), help="weights directory")
    args = ap.parse_args(argv)
    log = lambda s: print(s, flush=True)  # noqa: E731
    train(args.out, args.epochs, args.seed, log, args.checkpoints, args.quick, args.input,
          args.up)


if __name__ == "__main__":
    sys.exit(main())
