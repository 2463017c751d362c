"""How well the texture's illumination correction takes a photo's lighting out: renders of a
textured 3D scan under known lights.

    .venv/bin/python bench/texture.py [--yaws 0,20] [--size 640] [--save DIR]
        [--modes off,on,fit,above] [--threshold T] [--background grey]
        [--set name=value ...]

The scan is ``../shared/data/scans/james`` (bench/shape.py's renderer).  For each yaw, the
scan is rendered once under flat light (every point lit the same: the photo is the scan's
own texture) and under lights that shade it: one from the subject's right, one from his
left, one from above (ambient share 0.3, the rest Lambert, applied in linear light as a
camera sees it), one from the right in a warm colour, and bench/shape.py's own soft light.
Each render is reconstructed from the scan's seven landmarks projected into it (so the fit
is the same whatever the light and the detector plays no part), with the illumination
correction off ("off"), on ("on", the default: the left-right light of mirror pairs,
``TextureConfig.illumination``) and with the analysis-by-synthesis fit's light divided out
("fit": ``SynthesisConfig(enabled=True, shape=False, texture_light=True)``, the colour
model's coefficients and a spherical-harmonics light fitted with the shape held) and with
the light from above and the front taken from that fit and left and right from the mirror
pairs ("above": ``texture_light_whole`` off, ``relighting.AboveFrontLight``, shrunk by
``--threshold``, default the config's ``light_threshold``).

Scored on the face tile (M_Face) over the texels of the front of the face (forehead to chin,
within the outer brows; what the flat render's fit sees squarely): the mean absolute
difference in 8-bit levels after matching each channel's mean (the light's overall strength
cannot be told from one photo), and the left-right imbalance: how much brighter the
subject's right half is than his left, in percent; against two references: "own", the flat
render's texture taken the same way (how well a light is taken out: what the method does to
the flat render counts as zero), and "plain", the flat render's texture taken without
correction (the scan's own texture: what a method adds to every photo counts too; the
scan's texture has light of its own baked in, so no method scores 0 there).  ``--save``
writes the face tiles side by side (rows: the modes); ``--background`` renders on another
of bench/shape.py's colours (default its grey); ``--set`` an ``IlluminationConfig`` field
for the modes that correct (e.g. ``--set dark_shading=0.25``).
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from core.texture.illumination import IlluminationConfig  # noqa: E402
from core.landmarks.points import NAMES  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.pipeline import ReconstructionConfig, reconstruct  # noqa: E402
from core.texture.rendering import vertex_normals  # noqa: E402
from core.texture.extraction import texel_map  # noqa: E402
from settings import literals  # noqa: E402
from shape import BACKGROUNDS, load_scan, render_scan  # noqa: E402

#: name -> render_scan's light: (direction towards the light, camera space; ambient share;
#: colour).  Image left is the subject's right.
LIGHTS = {
    "flat": ((0.0, 0.0, 1.0), 1.0, None),
    "from his right": ((-0.8, 0.2, 0.6), 0.3, None),
    "from his left": ((0.8, 0.2, 0.6), 0.3, None),
    "from above": ((0.0, 0.85, 0.5), 0.3, None),
    "warm, from his right": ((-0.6, 0.3, 0.75), 0.3, (1.0, 0.85, 0.65)),
    "bench/shape.py soft": None,
}
TEXTURE_SIZE = 512


def front_mask(model, result):
    """Texels (mask over the M_Face tile's covered texels) on the front of the face that
    the result's fit sees squarely (cosine with the view > 0.55)."""
    m, t, b = texel_map(model, "M_Face", TEXTURE_SIZE)
    tri = model.triangles[t]
    mean = np.einsum("nk,nkd->nd", b, model.mean[tri])
    lv = model.landmarks68
    brow_y, chin_y = model.mean[lv[17:27], 1].max(), model.mean[lv[8], 1]
    half = abs(model.mean[lv[17], 0])
    region = (mean[:, 1] < brow_y + 3.5) & (mean[:, 1] > chin_y) & (np.abs(mean[:, 0]) < half)
    vertices = result.vertices.astype(np.float64) * 100
    normals = np.einsum("nk,nkd->nd", b, vertex_normals(vertices, model.triangles)[tri])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    cos = normals @ result.pose.rotation[2]
    return m, region & (cos > 0.55), mean[:, 0]


def scores(texture, reference, covered, mask, x):
    """(mean absolute difference after matching channel means, imbalance %)."""
    a = texture[covered][mask].astype(np.float64)
    r = reference[covered][mask].astype(np.float64)
    a_matched = a * (r.mean(axis=0) / np.maximum(a.mean(axis=0), 1e-9))
    mad = np.abs(a_matched - r).mean()
    luma = np.array([0.2126, 0.7152, 0.0722])
    xs = x[mask]

    def balance(c):
        y = (c / 255.0) ** 2.2 @ luma
        return y[xs < 0].mean() / y[xs > 0].mean()   # model x < 0: the subject's right
    return mad, 100 * (balance(a) / balance(r) - 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yaws", default="0,20", help="degrees the scan is turned (comma list)")
    ap.add_argument("--size", type=int, default=640, help="render size (px)")
    ap.add_argument("--save", default=None, help="directory to write renders and tiles to")
    ap.add_argument("--modes", default="off,on,fit,above",
                    help="corrections to run (comma list of off, on, fit, above; off needed)")
    ap.add_argument("--threshold", type=float, default=None,
                    help="the above light's light_threshold (default: the config's)")
    ap.add_argument("--background", default="grey", choices=sorted(BACKGROUNDS),
                    help="the picture's colour around the head (bench/shape.py's)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="an IlluminationConfig field for the correcting modes (repeatable)")
    args = ap.parse_args()
    scan = load_scan()
    model = load_model()
    base = ReconstructionConfig()
    modes = tuple(args.modes.split(","))
    if "off" not in modes or not set(modes) <= {"off", "on", "fit", "above"}:
        ap.error("--modes is a comma list of off, on, fit, above and holds off")
    threshold = base.synthesis.light_threshold if args.threshold is None else args.threshold
    configs = {}
    for mode in modes:
        tex = replace(base.texture, size=TEXTURE_SIZE,
                      illumination=IlluminationConfig(correct=mode != "off",
                                                      **literals(args.set)))
        synthesis = replace(base.synthesis, enabled=mode in ("fit", "above"), shape=False,
                            texture_light=True, texture_light_whole=mode == "fit",
                            light_threshold=threshold)
        configs[mode] = replace(base, texture=tex, synthesis=synthesis)
    print(f"{'yaw':>4s} {'light':22s} {'correction':>10s} {'own: levels':>11s} {'imb. %':>7s} "
          f"{'plain: levels':>13s} {'imb. %':>7s} {'light found (camera x, y, z; share)':>38s} "
          f"{'s':>5s}")
    for yaw in [float(y) for y in args.yaws.split(",")]:
        rows, tiles = {}, []
        for name, light in LIGHTS.items():
            image, truth = render_scan(scan, yaw, args.size, light,
                                       BACKGROUNDS[args.background])
            given = {n: [float(x), float(y)] for n, (x, y) in zip(NAMES, truth)}
            for mode in modes:
                t = time.perf_counter()
                r = reconstruct(image, given, configs[mode], model=model)
                rows[name, mode] = (r, time.perf_counter() - t)
            if args.save:
                import cv2
                Path(args.save).mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(Path(args.save) / f"james_yaw{yaw:+.0f}_{name.split(',')[0]}"
                                f".png".replace(" ", "_").replace("/", "_")), image[..., ::-1])
        covered, mask, x = front_mask(model, rows["flat", "off"][0])
        plain = rows["flat", "off"][0].textures["M_Face"]
        for (name, mode), (r, secs) in rows.items():
            own = scores(r.textures["M_Face"], rows["flat", mode][0].textures["M_Face"],
                         covered, mask, x)
            truth = scores(r.textures["M_Face"], plain, covered, mask, x)
            found = "-"
            if r.lighting is not None and mode != "off":
                d = r.lighting.direction
                found = f"{d[0]:+.2f} {d[1]:+.2f} {d[2]:+.2f}; {r.lighting.directional_share:.2f}"
            print(f"{yaw:4.0f} {name:22s} {mode:>10s} {own[0]:11.2f} {own[1]:+7.1f} "
                  f"{truth[0]:13.2f} {truth[1]:+7.1f} {found:>38s} {secs:5.1f}")
            tiles.append(r.textures["M_Face"])
        if args.save:
            import cv2
            small = [cv2.resize(t, (256, 256), interpolation=cv2.INTER_AREA) for t in tiles]
            grid = np.vstack([np.hstack(small[i::len(modes)]) for i in range(len(modes))])
            cv2.imwrite(str(Path(args.save) / f"tiles_yaw{yaw:+.0f}.png"), grid[..., ::-1])


if __name__ == "__main__":
    main()
