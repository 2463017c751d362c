"""The colour model on people it never saw, and a picture of its mean and first modes.

    OMP_NUM_THREADS=1 .venv/bin/python bench/colour.py [--per-person 5] [--picture docs/colour_model.png]

On the faces68 validation people (``person_split``; never trained on), up to
``--per-person`` frames each, sampled as training samples them
(``core.training.colour.sample_photo``: the pipeline's fit to the annotated 51 inner
points, visible learned vertices in linear RGB).  Their light is taken out against the
model's mean albedo (nine spherical harmonics per channel, least squares, outliers left
out, ``core.training.colour``), then per photo the face's 2-cm patches (of the mean shape's x, y) are split at random in
two halves: the MAP coefficients are fitted on the vertices of one, the RMS albedo error
(linear RGB in [0,1]) is measured on the other's (held out) and on the fitted one's
(``core.training.colour.heldout_error``).  Printed against the number of
modes, with the share of the training variance those modes hold.

The picture: the mean albedo on the mean head (front and three-quarter, albedo only: no
shading), and the first modes at -2 and +2 standard deviations, sRGB.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.io.images import write_image  # noqa: E402
from core.model.camera import Pose, rotation_from_euler  # noqa: E402
from core.model.colour import load_colour_model  # noqa: E402
from core.model.morphable_model import load_model  # noqa: E402
from core.texture.rendering import rasterize  # noqa: E402
from core.texture.shading import fit_lighting_sh, linear_to_srgb, shading  # noqa: E402
from core.training.colour import (_robust_keep, collect, heldout_error, patches,  # noqa: E402
                                  select_records)
from core.training.datasets import faces68, person_split  # noqa: E402


def light_free(C, N, S, mean):
    """Validation photos' albedo samples (P,V,3) and kept mask (P,V), light against mean."""
    L = np.stack([fit_lighting_sh(C[p], mean, N[p], S[p], 1e-2) for p in range(len(C))])
    Sh = np.stack([shading(N[p], L[p]) for p in range(len(C))])
    keep = _robust_keep(C, mean[None] * Sh, S, 3.0) & \
        (Sh > 0.1 * np.maximum(L[:, None, 0, :], 1e-6)).all(-1)
    return np.where(keep[..., None], C / np.where(keep[..., None], Sh, 1.0), 0.0), keep, L


def render_albedo(model, albedo, yaw, size=256):
    """(size,size,3) uint8 picture of per-vertex linear albedo (N,3) on the mean head."""
    names = model.material_names
    mat = model.face_material[model.triangle_face]
    tri = model.triangles[np.isin(mat, [names.index("M_Face"), names.index("M_BackHead")])]
    R = rotation_from_euler(-5.0, yaw, 0.0)
    X = model.mean.astype(np.float64)
    scale = size / 30.0
    pose = Pose(R, scale, np.array([size / 2, size / 2 - 0.5 * scale]))
    r = rasterize(pose.transform(X), tri, size, size, cull_backfaces=True)
    img = np.full((size, size, 3), 255.0)
    m = r.mask
    col = np.einsum("nk,nkc->nc", r.bary[m], albedo[tri[r.triangle[m]]])
    img[m] = linear_to_srgb(col) * 255
    return img.round().astype(np.uint8)


def picture(model, cm, path, n_modes=4, size=256):
    rows = [np.concatenate([render_albedo(model, cm.head_albedo(model.n_vertices), 0, size),
                            render_albedo(model, cm.head_albedo(model.n_vertices), 35, size)], 1)]
    for k in range(min(n_modes, cm.n_modes)):
        tiles = []
        for sign in (-2.0, 2.0):
            b = np.zeros(k + 1)
            b[k] = sign
            tiles.append(render_albedo(model, cm.head_albedo(model.n_vertices, b), 0, size))
        rows.append(np.concatenate(tiles, 1))
    grid = np.concatenate([np.concatenate(rows[i:i + 2], 1) if i + 1 < len(rows) else
                           np.concatenate([rows[i], np.full_like(rows[i], 255)], 1)
                           for i in range(0, len(rows), 2)], 0)
    write_image(path, grid)
    return grid.shape


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-person", type=int, default=5)
    ap.add_argument("--picture", default=str(ROOT / "docs" / "colour_model.png"))
    args = ap.parse_args()
    model = load_model()
    cm = load_colour_model()
    _, val = person_split(faces68())
    recs = select_records(val, args.per_person)
    print(f"faces68 validation people: {len(recs)} photos of {len({r.person for r in recs})} "
          f"people; colour model: {cm.n_modes} modes, {len(cm.vertices)} vertices")
    C, N, S = collect(recs, model, cm.vertices, log=False)
    samples, keep, L = light_free(C, N, S, cm.mean.astype(np.float64))
    print(f"seen vertices per photo: median {int(np.median(S.sum(1)))}, kept after the "
          f"light: {int(np.median(keep.sum(1)))}; gains (ambient per channel) median "
          f"{np.round(np.median(L[:, 0, :], 0), 3).tolist()}")
    m = cm.meta["metrics"]
    noise_all = {int(k): v for k, v in m["training_residual_variance_by_modes"].items()}
    ks = [k for k in sorted(noise_all) if k <= cm.n_modes]
    curve = heldout_error(samples, keep, cm.mean.astype(np.float64), cm.modes, noise_all, ks,
                          patches(model, cm.vertices))
    share = {int(k): v for k, v in m["variance_share_by_modes"].items()}
    print("\nmodes  held-out RMS  fitted-half RMS  training variance share")
    for k in ks:
        print(f"{k:5d}  {curve[k][0]:12.4f}  {curve[k][1]:15.4f}  {share.get(k, 0.0):23.3f}")
    print(f"\n(linear RGB albedo in [0,1]; mean albedo on the cheeks {np.round(cm.skin, 3).tolist()}, "
          f"sRGB {np.round(linear_to_srgb(cm.skin) * 255).astype(int).tolist()})")
    shape = picture(model, cm, args.picture)
    print(f"picture {args.picture} {shape[1]}x{shape[0]}: row 1 the mean (front, 35 degrees), "
          "then modes 1-4 at -2 and +2 sd (two per row)")


if __name__ == "__main__":
    main()
