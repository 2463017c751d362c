"""Make ``core/weights/occlusion.npz``: the head's light transfer deficit per vertex on the
model's mean shape (``core.model.occlusion``), and how much the identity moves it.

    OMP_NUM_THREADS=1 python -m core.training.occlusion [--directions 256] [--resolution 512]
        [--identities 4] [--seed 0]

The metrics compare the mean shape's ambient occlusion with that of ``identities`` random
identities of the model (c ~ N(0, 1), all modes) over the image term's skin vertices
(``core.fitting.synthesis_cost.skin_vertices``) that face the front on the mean shape
(normal z > 0.25, as a frontal photo's samples do; the skin's others lie inside the
nostrils and the lips, which no sample sees): the median and 90th percentile of the
absolute difference, and the same of the transfer's shading under a light of the first
order from above-front (relative to its unoccluded value).  No photo is read.
"""

import argparse
import time

import numpy as np

from ..model.morphable_model import load_model
from ..model.occlusion import DIRECTIONS, FORMAT_VERSION, head_occlusion, mean_digest
from ..io.storage import save_weights
from ..texture.shading import sh_basis
from ..texture.rendering import vertex_normals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--directions", type=int, default=DIRECTIONS)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--identities", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="directory (default core/weights)")
    args = ap.parse_args(argv)
    from ..fitting.synthesis_cost import skin_vertices
    model = load_model()
    t = time.perf_counter()
    occ = head_occlusion(model, directions=args.directions, resolution=args.resolution)
    seconds = time.perf_counter() - t
    skin = skin_vertices(model)
    skin = skin[vertex_normals(model.mean.astype(np.float64), model.triangles)[skin, 2] > 0.25]
    light = np.zeros(9)
    light[0], light[2], light[3] = 1.0, 0.35, 0.45          # ambient, from above, the front
    tri = model.triangles

    def shading(o, X):
        n = vertex_normals(X, tri)[skin]
        return (sh_basis(n) + o.deficit[skin]) @ light, sh_basis(n) @ light

    s_mean, s0_mean = shading(occ, model.mean.astype(np.float64))
    rng = np.random.default_rng(args.seed)
    ambient, shade = [], []
    for _ in range(args.identities):
        X = model.shape(rng.normal(0, 1, model.n_identity), None).astype(np.float64)
        other = head_occlusion(model, X, args.directions, args.resolution)
        ambient.append(np.abs(other.ambient[skin] - occ.ambient[skin]))
        s, s0 = shading(other, X)
        shade.append(np.abs(s / np.maximum(s0, 1e-3) - s_mean / np.maximum(s0_mean, 1e-3)))
    ambient, shade = np.concatenate(ambient), np.concatenate(shade)
    face = model.region_vertices("face")
    metrics = {
        "seconds_mean_shape": round(seconds, 2),
        "skin_ambient_median": float(np.median(occ.ambient[skin])),
        "skin_ambient_p10": float(np.percentile(occ.ambient[skin], 10)),
        "skin_ambient_below_0.9": float(np.mean(occ.ambient[skin] < 0.9)),
        "face_ambient_p10": float(np.percentile(occ.ambient[face], 10)),
        "identities": args.identities,
        "identity_ambient_change_median": float(np.median(ambient)),
        "identity_ambient_change_p90": float(np.percentile(ambient, 90)),
        "identity_ambient_change_p99": float(np.percentile(ambient, 99)),
        "identity_relative_shading_change_median": float(np.median(shade)),
        "identity_relative_shading_change_p90": float(np.percentile(shade, 90)),
    }
    meta = {"format_version": FORMAT_VERSION,
            "data": "the ICT Face Model Light's mean shape (no photos)",
            "model_mean_sha256_16": mean_digest(model),
            "contents": "deficit (N,9) float32: per model vertex the second-order spherical-"
                        "harmonics transfer deficit D in the head's axes (core.model.occlusion); "
                        "0 outside core.model.occlusion.OCCLUDERS",
            "command": "OMP_NUM_THREADS=1 python -m core.training.occlusion "
                       f"--directions {args.directions} --resolution {args.resolution} "
                       f"--identities {args.identities} --seed {args.seed}",
            "settings": {"directions": args.directions, "resolution": args.resolution,
                         "offset_cm": 0.15, "tolerance_cm": 0.15},
            "metrics": metrics}
    kw = {} if args.out is None else {"directory": args.out}
    path = save_weights("occlusion", {"deficit": occ.deficit.astype(np.float32)}, meta, **kw)
    print(path)
    for k, v in metrics.items():
        print(f"  {k}: {v}")


if __name__ == "__main__":
    main()
