"""The texture stage's time: ``extract_texture`` (segmentation included) on one photo, its
inputs prepared once as ``reconstruct`` gives them.

    .venv/bin/python bench/texture_speed.py [--photo PATH] [--pts PATH] [--runs 5]
                                            [--profile N]

The photo defaults to ``make demo``'s (``../shared/data/smoke/eos_lfpw/image_0010.png``,
1280x1024) with its .pts.  ``reconstruct`` runs once with the default configuration; the
arguments it hands to ``extract_texture`` are kept, and the call is then repeated
``--runs`` times with the segmentation on (the default), on without the glasses frames
(``SegmentationConfig.frames``) and off.  Printed: the median and
range of the wall seconds (``time.perf_counter``), the median CPU seconds of the process
(``time.process_time``: every thread, so it includes BLAS threads still spinning after
``reconstruct``'s work) and of the calling thread alone (``time.thread_time``: the steadier
figure on a shared machine), the peak resident memory (``resource``) and the load average
before and after.  ``--profile N`` prints cProfile's N
costliest functions (cumulative; the calling thread's CPU seconds) of one more call with the
segmentation.
"""

import argparse
import cProfile
import os
import pstats
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import core.pipeline as pipeline  # noqa: E402
from core.texture.extraction import extract_texture  # noqa: E402
from core.texture.segmentation import SegmentationConfig  # noqa: E402

PHOTO = ROOT.parent / "shared" / "data" / "smoke" / "eos_lfpw" / "image_0010.png"


def prepared(photo, pts):
    """The positional and keyword arguments ``reconstruct`` gives ``extract_texture``."""
    kept = {}

    def keeping(*args, **kwargs):
        kept["args"], kept["kwargs"] = args, kwargs
        return extract_texture(*args, **kwargs)
    pipeline.extract_texture = keeping
    try:
        pipeline.reconstruct(str(photo), str(pts) if pts else None)
    finally:
        pipeline.extract_texture = extract_texture
    return kept["args"], kept["kwargs"]


def timed(args, kwargs, runs):
    """Wall, process CPU and thread CPU seconds (3, runs) of
    ``extract_texture(*args, **kwargs)``."""
    out = []
    for _ in range(runs):
        t, c, s = time.perf_counter(), time.process_time(), time.thread_time()
        extract_texture(*args, **kwargs)
        out.append((time.perf_counter() - t, time.process_time() - c, time.thread_time() - s))
    return np.array(out).T


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photo", default=str(PHOTO), help="the photo")
    ap.add_argument("--pts", default=None,
                    help="its points (.pts; default: beside the photo when there, else found)")
    ap.add_argument("--runs", type=int, default=5, help="timed calls per row (>= 1)")
    ap.add_argument("--profile", type=int, default=0,
                    help="print cProfile's N costliest functions of one call")
    args = ap.parse_args()
    photo = Path(args.photo)
    pts = args.pts or (photo.with_suffix(".pts") if photo.with_suffix(".pts").exists() else None)
    call, kwargs = prepared(photo, pts)
    image, texture = call[0], call[4]
    extract_texture(*call, **kwargs)                  # warm the model's texel caches
    rows = {"with segmentation": call,
            "segmentation, no frames": call[:4] + (replace(texture, segmentation=replace(
                texture.segmentation, frames=False)),) + call[5:],
            "without segmentation": call[:4] + (replace(
                texture, segmentation=SegmentationConfig(enabled=False)),) + call[5:]}
    print(f"photo {photo.name} {image.shape[1]}x{image.shape[0]}, points "
          f"{Path(pts).name if pts else 'found'}, texture size {texture.size}, "
          f"{args.runs} runs, {os.cpu_count()} cores")
    print(f"{'texture stage':22s} {'wall s median':>13s} {'(min-max)':>11s} "
          f"{'process CPU s':>13s} {'thread CPU s':>12s} {'(min-max)':>11s} "
          f"{'load before':>11s} {'after':>5s}")
    for name, row in rows.items():
        before = os.getloadavg()[0]
        wall, cpu, thread = timed(row, kwargs, args.runs)
        after = os.getloadavg()[0]
        print(f"{name:22s} {np.median(wall):13.2f} {f'{wall.min():.2f}-{wall.max():.2f}':>11s} "
              f"{np.median(cpu):13.2f} {np.median(thread):12.2f} "
              f"{f'{thread.min():.2f}-{thread.max():.2f}':>11s} {before:11.2f} {after:5.2f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory {peak:.0f} MB (the whole process, reconstruct included)")
    if args.profile:
        profile = cProfile.Profile(time.thread_time)
        profile.runcall(extract_texture, *call, **kwargs)
        pstats.Stats(profile).sort_stats("cumulative").print_stats(args.profile)


if __name__ == "__main__":
    main()
