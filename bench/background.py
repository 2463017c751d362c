"""Does the photo's background get into the head's texture?  Renders of a textured 3D scan
on backgrounds of different colours.

    .venv/bin/python bench/background.py [--yaws 0,30] [--size 640] [--save DIR]

The scan ``../shared/data/scans/james`` is rendered as bench/shape.py renders it (its soft
light), once on each background: grey (bench/shape.py's 128), a chroma-key blue, green,
white, black, orange and beige (the check cannot judge the last three: black is darker
than its chromaticity can be trusted, orange and beige are as warm as skin).  Each render is reconstructed from the scan's seven landmarks projected into it, so
the fitted head is the same whatever the background (the fit to the photo's pixels, when
the pipeline has one, is off here: it would move the head with the background); the fitted
head reaches past the scan beside the jaw, at the ears and down the neck, where the photo
shows background.  With the texture's skin check (``TextureConfig.skin_check``) and its
segmentation of the photo (``TextureConfig.segmentation``, ``core.texture.segmentation``)
off and on ("off": neither; "check": the skin check alone; "segmented": both, the default), printed per yaw: how much the
face and head tiles (M_Face, M_BackHead) change with the background (the mean absolute
difference of each background's texture from the others', 8-bit levels, over all covered
texels, and the share of texels that differ by more than 16 levels; 0 would be a texture that
does not depend on the background at all), and how much the check changes the front of the
face (bench/texture.py's region, grey background: it should not), and the background
whose texture differs most from the grey one's.  ``--save`` writes the face tiles.
"""

import argparse
import itertools
import sys
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from core.landmarks.points import NAMES  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.pipeline import ReconstructionConfig, reconstruct  # noqa: E402
from core.texture.extraction import texel_map  # noqa: E402
from shape import BACKGROUNDS, load_scan, render_scan  # noqa: E402
from texture import TEXTURE_SIZE, front_mask  # noqa: E402
TILES = ("M_Face", "M_BackHead")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yaws", default="0,30")
    ap.add_argument("--size", type=int, default=640)
    ap.add_argument("--save", default=None)
    args = ap.parse_args()
    scan, model = load_scan(), load_model()
    base = ReconstructionConfig()
    if "synthesis" in {f.name for f in fields(base)}:
        base = replace(base, synthesis=replace(base.synthesis, enabled=False))
    base = replace(base, texture=replace(base.texture, size=TEXTURE_SIZE))
    unsegmented = replace(base.texture.segmentation, enabled=False)
    checks = {"off": replace(base, texture=replace(base.texture, skin_check=None,
                                                   segmentation=unsegmented)),
              "check": replace(base, texture=replace(base.texture, segmentation=unsegmented)),
              "segmented": base}
    print(f"{'yaw':>4s} {'texture':10s} {'diff levels':>11s} {'share >16':>9s} "
          f"{'front change':>12s}  {'worst background vs grey':>24s}")
    for yaw in (float(y) for y in args.yaws.split(",")):
        textures = {}
        for bg, colour in BACKGROUNDS.items():
            image, marks = render_scan(scan, yaw, args.size, background=colour)
            given = {n: [float(x), float(y)] for n, (x, y) in zip(NAMES, marks)}
            for check, cfg in checks.items():
                r = reconstruct(image, given, cfg, model=model)
                textures[bg, check] = r
        covered = {t: texel_map(model, t, TEXTURE_SIZE)[0] for t in TILES}
        m, front, _ = front_mask(model, textures["grey", "off"])
        for check in checks:
            diffs, shares = [], []
            for a, b in itertools.combinations(BACKGROUNDS, 2):
                d = np.concatenate([
                    np.abs(textures[a, check].textures[t][covered[t]].astype(float)
                           - textures[b, check].textures[t][covered[t]]).max(axis=1)
                    for t in TILES])
                diffs.append(d.mean())
                shares.append((d > 16).mean())
            this, off = (textures["grey", c].textures["M_Face"][m][front].astype(float)
                         for c in (check, "off"))
            worst = max((np.concatenate([
                np.abs(textures[bg, check].textures[t][covered[t]].astype(float)
                       - textures["grey", check].textures[t][covered[t]]).max(axis=1)
                for t in TILES]).mean(), bg) for bg in BACKGROUNDS if bg != "grey")
            print(f"{yaw:4.0f} {check:10s} {np.mean(diffs):11.2f} {100 * np.mean(shares):8.1f}% "
                  f"{np.abs(this - off).mean():12.2f}  {worst[1]:>16s} {worst[0]:7.2f}",
                  flush=True)
        if args.save:
            import cv2
            Path(args.save).mkdir(parents=True, exist_ok=True)
            for check in checks:
                row = np.hstack([textures[bg, check].textures["M_Face"] for bg in BACKGROUNDS])
                cv2.imwrite(str(Path(args.save) / f"background_yaw{yaw:+.0f}_{check}.png"),
                            row[..., ::-1])


if __name__ == "__main__":
    main()
