"""Train the colour model shipped in core/weights/colour.npz: ``python -m core.training.colour``.

Data (read in place from ../shared/data, never copied): faces68 photos of the *training*
people of ``person_split`` (up to ``--per-person`` frames of each, spread over the person's
frames: frames of one person are near-duplicates), with their annotated 68 points.  A
further person split of the training people (the "calibration" people, as
``core.training.detector`` makes it) is kept out of the PCA; how many modes to keep is read
from them.  The validation people are never used here (``bench/colour.py`` reports on them).

Per photo (``sample_photo``):
1. the pipeline's fit: the MAP fit of identity, expression and pose to the 51 inner points
   (``core.landmarks.descent.POINTS``, eta 0.36, ``OBSERVABLE_EXPRESSIONS``);
2. every learned vertex (``learned_vertices``: the face region without the eyes and lids,
   brows, mouth opening, the hair-prone forehead top, the ears and the neck) is seen if it
   lies in the photo, in front of the z-buffer of the fitted face and head (within
   ``depth_tolerance``) and faces the camera with a cosine of at least ``min_cos``; its
   colour is the photo's, bilinearly sampled, in linear RGB (the sRGB curve undone).
Then the light is taken out (``remove_light``): per photo nine spherical-harmonic
coefficients per channel (``core.texture.shading``; their ambient terms are the camera's
gains) solved by least squares against the current mean albedo at the fitted normals,
alternating with the mean albedo (the weighted least-squares albedo of all photos given
their light) for a few rounds, colours that the light and mean explain worst (beyond
``outlier_sigmas`` robust sigmas: highlights, hair, background) are left out; the gauge:
the mean albedo's luminance has no part that the nine harmonics of the mean shape's normals
explain (a light common to all photos cannot be told from albedo; it is put in the light),
and the photos' gains average 1 per channel (geometric mean).  Each photo's albedo is then
its colours over its shading, so the model describes albedo up to a gain per channel: a
face's overall colour and brightness are the camera's and the light's as much as the skin's,
and go with the gains.

The PCA (``missing_pca``): albedo rows with their mirror copies (x -> -x, the vertex
symmetry of the mean shape), entries not seen missing; EM with a truncated SVD (the missing
entries imputed from the current low-rank reconstruction, a subspace iteration per round).
The modes are scaled by their standard deviation; the model keeps the mean and the modes
only (no photo's colours).  Seeded; single-threaded friendly (OMP_NUM_THREADS=1).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ..fitting import OBSERVABLE_EXPRESSIONS, LandmarkFitConfig, fit_landmarks
from ..io.imageops import bilinear_sample
from ..io.images import read_image
from ..io.storage import save_weights
from ..landmarks.descent import POINTS
from ..model.colour import REMAKE, WEIGHTS_NAME, WEIGHTS_VERSION
from ..model.morphable_model import load_model
from ..texture.rendering import rasterize, vertex_normals
from ..texture.shading import fit_lighting_sh, sh_basis, shading, srgb_to_linear
from .datasets import calibration_split

__all__ = ["learned_vertices", "symmetry", "sample_photo", "remove_light", "missing_pca",
           "select_records", "heldout_error", "patches", "main"]

#: Luminance weights of linear RGB (Rec. 709).
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _inside(points, polygon):
    """(n,2) points, (k,2) polygon -> (n,) bool (even-odd rule)."""
    x, y = points[:, 0:1], points[:, 1:2]
    px, py = polygon[:, 0], polygon[:, 1]
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    crosses = ((py > y) != (qy > y)) & (x < (qx - px) * (y - py) / (qy - py + 1e-12) + px)
    return crosses.sum(1) % 2 == 1


def _grown(polygon, factor):
    c = polygon.mean(0)
    return c + factor * (polygon - c)


def learned_vertices(model):
    """(V,) int64 face-region vertices whose colour is learned: the M_Face region of the
    mean shape without the eyes and lids (the eye contours grown 1.8 times), the brows (a
    band of +-0.8 cm about each brow line), the mouth opening (the inner lip contour grown
    1.15 times), the forehead from 3.5 cm above the brows' top (hair), the ears and what lies
    behind them (|x| > 6.8 cm and z < 6 cm) and the neck (below 1 cm under the chin)."""
    a, b = model.regions["face"]
    M = model.mean[a:b].astype(np.float64)
    L = model.mean[model.landmarks68].astype(np.float64)[:, :2]
    xy = M[:, :2]
    out = np.zeros(len(M), bool)
    for eye in (L[36:42], L[42:48]):
        out |= _inside(xy, _grown(eye, 1.8))
    for brow in (L[17:22], L[22:27]):
        band = np.concatenate([brow + [0, 0.8], (brow - [0, 0.8])[::-1]])
        out |= _inside(xy, band)
    out |= _inside(xy, _grown(L[60:68], 1.15))
    out |= M[:, 1] > L[17:27, 1].max() + 3.5
    out |= (np.abs(M[:, 0]) > 6.8) & (M[:, 2] < 6.0)
    out |= M[:, 1] < L[8, 1] - 1.0
    return np.arange(a, b)[~out]


def symmetry(model, vertices):
    """(V,) positions in ``vertices`` of each vertex's mirror image (x -> -x) on the mean
    shape (the nearest vertex), and the largest distance found (cm)."""
    from scipy.spatial import cKDTree
    P = model.mean[vertices].astype(np.float64)
    d, j = cKDTree(P).query(P * [-1.0, 1.0, 1.0])
    return j.astype(np.int64), float(d.max())


class _Geometry:
    """What every photo's sampling shares: the vertices shaped, the occluding triangles."""

    def __init__(self, model, vertices):
        self.vertices = vertices
        tri = model.triangles
        mat = model.face_material[model.triangle_face]
        names = model.material_names
        occ = np.isin(mat, [names.index("M_Face"), names.index("M_BackHead")])
        self.triangles = tri[occ]
        self.n = int(self.triangles.max()) + 1
        self.identity = model.identity_matrix[:3 * self.n]
        self.expression = model.expression_matrix[:3 * self.n]
        self.mean = model.mean[:self.n].reshape(-1).astype(np.float64)
        self.fit_ids = model.landmarks68[list(POINTS)]

    def shape(self, fit):
        flat = self.mean + self.identity[:, :len(fit.identity)] @ fit.identity.astype(np.float32)
        flat = flat + self.expression @ fit.expression.astype(np.float32)
        return flat.reshape(-1, 3)


def sample_photo(image, points68, model, geometry, min_cos=0.35, depth_tolerance=0.5):
    """One photo's colours at the learned vertices.

    image (H,W,3) uint8; points68 (68,2) px.  Returns colours (V,3) float32 linear RGB,
    normals (V,3) float32 camera space (x right, y up, z to the viewer), seen (V,) bool,
    and the LandmarkFit."""
    fit = fit_landmarks(np.asarray(points68, np.float64)[list(POINTS)], geometry.fit_ids, model,
                        LandmarkFitConfig(eta=0.36, expressions=OBSERVABLE_EXPRESSIONS))
    X = geometry.shape(fit)
    h, w = image.shape[:2]
    screen = fit.pose.transform(X)
    zbuf = rasterize(screen, geometry.triangles, w, h).depth
    v = geometry.vertices
    normals = vertex_normals(X, geometry.triangles)[v] @ fit.pose.rotation.T
    s = screen[v]
    inside = (s[:, 0] >= 1) & (s[:, 0] <= w - 2) & (s[:, 1] >= 1) & (s[:, 1] <= h - 2)
    zx = np.clip(np.round(s[:, 0]).astype(np.int64), 0, w - 1)
    zy = np.clip(np.round(s[:, 1]).astype(np.int64), 0, h - 1)
    seen = inside & (s[:, 2] >= zbuf[zy, zx] - depth_tolerance) & (normals[:, 2] >= min_cos)
    colours = np.zeros((len(v), 3), np.float32)
    colours[seen] = srgb_to_linear(bilinear_sample(np.asarray(image, np.float32),
                                                   s[seen, 0], s[seen, 1]) / 255.0)
    return colours, normals.astype(np.float32), seen, fit


def _robust_keep(colours, predicted, seen, outlier_sigmas):
    """Entries (P,V) whose log luminance ratio to the prediction is within outlier_sigmas
    robust sigmas of the photo's median."""
    r = np.log(np.maximum(colours @ LUMA, 1e-4) / np.maximum(predicted @ LUMA, 1e-4))
    keep = seen.copy()
    for p in range(len(r)):
        x = r[p, seen[p]]
        if len(x) < 20:
            continue
        med = np.median(x)
        sig = 1.4826 * np.median(np.abs(x - med)) + 1e-3
        keep[p] = seen[p] & (np.abs(r[p] - med) <= outlier_sigmas * sig)
    return keep


def remove_light(colours, normals, seen, model_normals, rounds=4, outlier_sigmas=3.0,
                 ridge=1e-2):
    """Alternate per-photo SH light and the mean albedo (module docstring).

    colours, normals (P,V,3); seen (P,V) bool; model_normals (V,3) of the mean shape.
    Returns mean albedo (V,3), lighting (P,9,3), keep (P,V) bool (seen and not an outlier),
    albedo samples (P,V,3) (colours over shading; 0 where not kept)."""
    P, V, _ = colours.shape
    keep = seen.copy()
    albedo = np.tile(np.median(colours[seen], axis=0), (V, 1))
    Bm = sh_basis(model_normals)
    for r in range(rounds + 1):
        L = np.stack([fit_lighting_sh(colours[p], albedo, normals[p], keep[p], ridge)
                      for p in range(P)])
        if r == rounds:
            break
        S = np.stack([shading(normals[p], L[p]) for p in range(P)])        # (P,V,3)
        keep = _robust_keep(colours, albedo[None] * S, seen, outlier_sigmas)
        wk = keep[..., None]
        albedo = (wk * colours * S).sum(0) / np.maximum((wk * S * S).sum(0), 1e-9)
        count = keep.sum(0)
        # Gauge 1: the luminance has no part the mean shape's nine harmonics explain.
        lum = np.maximum(albedo @ LUMA, 1e-4)
        good = count > 0
        wv = count[good].astype(np.float64)
        beta = np.linalg.lstsq(Bm[good] * wv[:, None] ** 0.5, lum[good] * wv ** 0.5,
                               rcond=None)[0]
        albedo = albedo * (beta[0] / np.maximum(Bm @ beta, 1e-3))[:, None]
        # Gauge 2: the photos' gains average 1 per channel (geometric mean).
        albedo = albedo * np.exp(np.log(np.maximum(L[:, 0, :], 1e-4)).mean(0))
        albedo[~good] = albedo[good].mean(0)
    S = np.stack([shading(normals[p], L[p]) for p in range(P)])
    g = np.maximum(L[:, None, 0, :], 1e-6)
    keep = keep & (S > 0.1 * g).all(-1)
    samples = np.where(keep[..., None], colours / np.where(keep[..., None], S, 1.0), 0.0)
    return albedo, L, keep, samples.astype(np.float32)


def missing_pca(X, mask, k, iterations=60, tol=1e-5, seed=0):
    """PCA of the rows of X (n,d) with entries where mask is False missing, by EM.

    Missing entries start at their column's observed mean and are replaced, each round, by
    the current rank-k reconstruction; a round is one subspace iteration of the completed,
    centred matrix.  Returns mean (d,), components (k,d) orthonormal rows, singular values
    (k,) of the completed centred matrix, the completed X (n,d), and the rounds run."""
    X = np.asarray(X, np.float64)
    mask = np.asarray(mask, bool)
    cnt = np.maximum(mask.sum(0), 1)
    mean = np.where(mask, X, 0).sum(0) / cnt
    Y = np.where(mask, X, mean)
    rng = np.random.default_rng(seed)
    Vt = np.linalg.qr(rng.standard_normal((X.shape[1], k)))[0].T           # (k,d)
    prev = None
    for it in range(1, iterations + 1):
        mean = Y.mean(0)
        Z = Y - mean
        U = np.linalg.qr(Z @ Vt.T)[0]                                         # (n,k)
        W = U.T @ Z                                                           # (k,d)
        u2, s, Vt = np.linalg.svd(W, full_matrices=False)
        U = U @ u2
        R = mean + (U * s) @ Vt
        change = np.sqrt(((R - Y)[~mask] ** 2).mean()) if (~mask).any() else 0.0
        Y = np.where(mask, X, R)
        if prev is not None and abs(prev - change) < tol:
            break
        prev = change
    return mean, Vt, s, Y, it


def select_records(records, per_person):
    """Up to per_person records of each person, spread evenly over the person's frames."""
    by = {}
    for r in records:
        by.setdefault(r.person, []).append(r)
    out = []
    for person in sorted(by):
        rs = by[person]
        idx = np.unique(np.linspace(0, len(rs) - 1, min(per_person, len(rs))).round().astype(int))
        out.extend(rs[i] for i in idx)
    return out


def collect(records, model, vertices, log=True):
    """sample_photo over records: colours, normals (P,V,3) float32, seen (P,V)."""
    geometry = _Geometry(model, vertices)
    C, N, S = [], [], []
    t0 = time.time()
    for i, r in enumerate(records):
        c, n, s, _ = sample_photo(read_image(r.image), r.points68, model, geometry)
        C.append(c), N.append(n), S.append(s)
        if log and (i + 1) % 100 == 0:
            print(f"  {i + 1}/{len(records)} photos, {time.time() - t0:.0f} s", flush=True)
    return np.stack(C), np.stack(N), np.stack(S)


def heldout_error(samples, keep, mean, modes, noise_variance, ks, cells, seed=0):
    """RMS albedo error (linear RGB) of held-out vertices against the number of modes.

    Per photo the cells (``cells`` (V,) int: a patch id per vertex, ``patches``) are split
    at random in two halves; the MAP coefficients (prior N(0,1), noise variance
    noise_variance[k] per entry) are fitted on the vertices of one half and the error
    measured on the other's (held out: whole patches, so that a vertex's neighbours, which
    see the same pixels, do not give it away), and, for comparison, on the half fitted.
    samples (P,V,3); keep (P,V); mean (V,3); modes (K,V,3) scaled by their sd.
    Returns {k: (held-out RMS, fitted-half RMS)}."""
    rng = np.random.default_rng(seed)
    P, V, _ = samples.shape
    out = {}
    n_cells = int(cells.max()) + 1
    halves = [(rng.random(n_cells) < 0.5)[cells] for _ in range(P)]
    for k in ks:
        U = np.transpose(modes[:k], (1, 2, 0)).reshape(3 * V, k).astype(np.float64)
        num_h = num_f = den_h = den_f = 0.0
        for p in range(P):
            fit_v = keep[p] & halves[p]
            test_v = keep[p] & ~halves[p]
            r = (samples[p] - mean).reshape(-1).astype(np.float64)
            wf = np.repeat(fit_v, 3).astype(np.float64)
            if k:
                H = (U * wf[:, None]).T @ U / noise_variance[k] + np.eye(k)
                b = np.linalg.solve(H, U.T @ (wf * r) / noise_variance[k])
                e = (r - U @ b).reshape(V, 3)
            else:
                e = r.reshape(V, 3)
            num_h += (e[test_v] ** 2).sum()
            den_h += 3 * test_v.sum()
            num_f += (e[fit_v] ** 2).sum()
            den_f += 3 * fit_v.sum()
        out[k] = (float(np.sqrt(num_h / den_h)), float(np.sqrt(num_f / den_f)))
    return out


def patches(model, vertices, side=2.0):
    """(V,) patch id of each vertex: the square of ``side`` cm of the mean shape's (x, y)."""
    P = model.mean[vertices, :2].astype(np.float64)
    ij = np.floor((P - P.min(0)) / side).astype(np.int64)
    return np.unique(ij, axis=0, return_inverse=True)[1].ravel()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-person", type=int, default=5)
    ap.add_argument("--max-modes", type=int, default=120)
    ap.add_argument("--rounds", type=int, default=4, help="light / mean-albedo rounds")
    ap.add_argument("--cache", help="npz of the sampled photos to read (if present) or write")
    ap.add_argument("--out", default=None, help="weights directory (default core/weights)")
    args = ap.parse_args(argv)
    t_start = time.time()
    model = load_model()
    vertices = learned_vertices(model)
    sym, sym_err = symmetry(model, vertices)
    fit_people, calib = calibration_split()       # the validation people are never read
    fit_recs = select_records(fit_people, args.per_person)
    cal_recs = select_records(calib, args.per_person)
    print(f"{len(vertices)} learned vertices (mirror map within {sym_err:.3f} cm); "
          f"{len(fit_recs)} photos of {len({r.person for r in fit_recs})} people to learn from, "
          f"{len(cal_recs)} of {len({r.person for r in cal_recs})} calibration people")
    if args.cache and Path(args.cache).is_file():
        with np.load(args.cache) as d:
            C, N, S = d["C"], d["N"], d["S"]
            Cc, Nc, Sc = d["Cc"], d["Nc"], d["Sc"]
    else:
        C, N, S = collect(fit_recs, model, vertices)
        Cc, Nc, Sc = collect(cal_recs, model, vertices)
        if args.cache:
            np.savez(args.cache, C=C, N=N, S=S, Cc=Cc, Nc=Nc, Sc=Sc)
    print(f"sampled in {time.time() - t_start:.0f} s; seen per photo: median "
          f"{int(np.median(S.sum(1)))} of {len(vertices)}", flush=True)

    model_normals = vertex_normals(model.mean, model.triangles)[vertices]
    mean_albedo, L, keep, samples = remove_light(C, N, S, model_normals, args.rounds)
    print(f"light removed; kept per photo: median {int(np.median(keep.sum(1)))}; gains "
          f"median {np.round(np.median(L[:, 0, :], 0), 3).tolist()}", flush=True)

    # Mirror copies: row p's vertex v takes the value of its mirror vertex.
    Xs = np.concatenate([samples, samples[:, sym]]).reshape(2 * len(samples), -1)
    Ms = np.repeat(np.concatenate([keep, keep[:, sym]]), 3, axis=1)
    t = time.time()
    mu, comps, sv, completed, its = missing_pca(Xs, Ms, args.max_modes)
    n_rows = len(Xs)
    sd = sv / np.sqrt(n_rows - 1)
    total = float(((completed - mu) ** 2).sum() / (n_rows - 1))
    share = np.cumsum(sd ** 2) / total
    print(f"PCA of {n_rows} rows x {Xs.shape[1]} in {its} rounds, {time.time() - t:.0f} s; "
          f"variance share of 5/10/20/40/{args.max_modes} modes: "
          f"{[round(float(share[i - 1]), 3) for i in (5, 10, 20, 40, args.max_modes)]}", flush=True)
    mean = mu.reshape(-1, 3)
    V = len(vertices)
    modes = (comps * sd[:, None]).reshape(-1, V, 3)

    # Residual variance of the training rows at each k (the fits' noise level).
    ks = sorted({0, 1, 2, 5, 10, 15, 20, 30, 40, 60, 80, 100, args.max_modes}
                & set(range(args.max_modes + 1)))
    Z = completed - mu
    noise = {}
    coef = Z @ comps.T                                               # (n, K)
    for k in ks:
        R = Z - coef[:, :k] @ comps[:k]
        noise[k] = float((R[Ms] ** 2).mean())
    # Calibration people: their light against the learned mean, then the held-out error.
    Lc = np.stack([fit_lighting_sh(Cc[p], mean, Nc[p], Sc[p], 1e-2) for p in range(len(Cc))])
    Shc = np.stack([shading(Nc[p], Lc[p]) for p in range(len(Cc))])
    keep_c = _robust_keep(Cc, mean[None] * Shc, Sc, 3.0) & \
        (Shc > 0.1 * np.maximum(Lc[:, None, 0, :], 1e-6)).all(-1)
    samp_c = np.where(keep_c[..., None], Cc / np.where(keep_c[..., None], Shc, 1.0), 0.0)
    curve = heldout_error(samp_c, keep_c, mean, modes, noise, ks, patches(model, vertices))
    base = curve[0][0]
    best = min(v[0] for v in curve.values())
    # Keep the fewest modes within 1% (of the no-mode error) of the best held-out error.
    chosen = min(k for k in ks if curve[k][0] <= best + 0.01 * base)
    print("calibration people, held-out RMS (linear RGB) by modes: " +
          ", ".join(f"{k}: {curve[k][0]:.4f}" for k in ks) + f"; keeping {chosen}", flush=True)

    face_a, face_b = model.regions["face"]
    skin_rows = _cheeks(model, vertices)
    skin = np.median(mean[skin_rows], axis=0)
    arrays = {"vertices": vertices.astype(np.int32), "mean": mean.astype(np.float16),
              "modes": (modes[:chosen] / sd[:chosen, None, None]).astype(np.float16),
              "mode_sd": sd[:chosen].astype(np.float32),
              "noise_variance": np.float32(noise[chosen]), "skin": skin.astype(np.float32)}
    meta = {
        "format_version": WEIGHTS_VERSION,
        "data": {"faces68": "training people of core.training.datasets.person_split "
                            "(the validation people never read), less the calibration "
                            "people (person_split of those, 0.15, salt likeness-calibration), "
                            f"up to {args.per_person} frames per person; their annotated 68 "
                            "points; research use",
                 "photos": len(fit_recs), "people": len({r.person for r in fit_recs}),
                 "calibration_photos": len(cal_recs),
                 "calibration_people": len({r.person for r in cal_recs})},
        "contents": "the mean and the principal modes of the light-free linear-RGB albedo of "
                    f"{len(fit_recs)} photos of {len({r.person for r in fit_recs})} people "
                    "(with mirror copies) at the ICT model's learned face vertices; no photo's "
                    "pixels or colours are stored",
        "command": REMAKE,
        "units": "linear RGB in [0,1], up to a gain per channel (the photos' gains average 1); "
                 "modes[k] * mode_sd[k] is mode k scaled by its standard deviation",
        "metrics": {"modes": chosen, "variance_share": float(share[chosen - 1]) if chosen else 0.0,
                    "variance_share_by_modes": {str(k): float(share[k - 1]) for k in ks if k},
                    "calibration_heldout_rms_by_modes": {str(k): curve[k][0] for k in ks},
                    "training_residual_variance_by_modes": {str(k): noise[k] for k in ks},
                    "pca_rounds": its, "mirror_map_max_cm": sym_err,
                    "learned_vertices": int(V), "face_region_vertices": face_b - face_a,
                    "seconds": round(time.time() - t_start)},
    }
    path = save_weights(WEIGHTS_NAME, arrays, meta, args.out or
                        Path(__file__).resolve().parents[1] / "weights")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB), {chosen} modes, "
          f"{share[chosen - 1] if chosen else 0:.1%} of the variance")
    return 0


def _cheeks(model, vertices):
    """Positions in ``vertices`` of the cheeks (between eye and mouth height, beside the
    nose): where the skin tone is read."""
    P = model.mean[vertices]
    L = model.mean[model.landmarks68]
    eye_y, mouth_y = L[[36, 45], 1].mean(), L[[48, 54], 1].mean()
    return np.flatnonzero((P[:, 1] < eye_y - 1.0) & (P[:, 1] > mouth_y + 0.5)
                          & (np.abs(P[:, 0]) > 2.5) & (np.abs(P[:, 0]) < 5.0))


if __name__ == "__main__":
    sys.exit(main())
