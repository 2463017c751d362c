"""The analysis-by-synthesis cost (``core.fitting.synthesis``, Eq. 25): its residual blocks
and analytic Jacobians.  ``_Problem`` holds the cost's fixed parts (the model's bases at the
vertices involved, the points, the config), refreshes what is held fixed during an iteration
(the sampled visible skin vertices, their incident triangles, the outline's vertices) and
gives the residuals of the points, the outline and the image term (truncated Huber norm,
spherical-harmonics light, with ``config.occlusion`` the head's occlusion of it,
``core.model.occlusion``) with their Jacobians by the parameters of ``_State`` (identity c,
expression weights e, colour coefficients b, rotation, scale, translation, light L);
``skin_vertices`` are the vertices the image term may use.

Coordinates: model cm (y up, +z front); image px (x right, y down); colours linear RGB.
Plain numpy.
"""

from dataclasses import dataclass

import numpy as np

from ..model.camera import Pose, rodrigues
from ..model.occlusion import load_occlusion
from ..texture.rendering import vertex_normals, visible_vertices
from ..texture.shading import N_SH, fit_lighting_basis, sh_basis, sh_rotation
from .map_fit import skew_columns
from .outline import fixed_vertices, outline_vertices
from .synthesis_band import image_skin
from .synthesis_pairs import independent_residuals, ratio_block, ratio_pairs


_J = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])     # model (y up) -> image (y down)

#: Regions kept out of the image term, as (iBUG 68 indices, radius cm on the mean face):
#: brows, eyes (lids and lashes), nostrils, the mouth's opening (inside the inner lips).
_EXCLUDED = ((tuple(range(17, 27)), 0.9), (tuple(range(36, 48)), 0.8),
             ((31, 32, 33, 34, 35), 0.45), (tuple(range(60, 68)), 0.35))


def skin_vertices(model):
    """(m,) int64: the vertices the image term may use: the narrow face (no ears, neck or
    scalp) without brows, eyes, nostrils and the mouth's opening (``_EXCLUDED``).  Cached."""
    key = "synthesis_skin"
    if key not in model.cache:
        a, b = model.regions.get("narrow_face", model.regions["face"])
        ids = np.arange(a, b)
        X = model.mean[ids].astype(np.float64)
        keep = np.ones(len(ids), bool)
        for marks, radius in _EXCLUDED:
            for j in marks:
                keep &= np.linalg.norm(X - model.mean[model.landmarks68[j]], axis=1) >= radius
        model.cache[key] = ids[keep]
    return model.cache[key]


def _face_mesh(model):
    """(face vertex count, face triangles (T,3) with all corners in the face region)."""
    key = "synthesis_face_mesh"
    if key not in model.cache:
        model.cache[key] = (model.regions["face"][1], model.region_triangles("face"))
    return model.cache[key]


def _dbasis(n):
    """(n,3) normals -> (n,9,3) the derivative of ``sh_basis`` with respect to the normal."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    d = np.zeros((len(n), N_SH, 3))
    d[:, 1, 0] = d[:, 2, 1] = d[:, 3, 2] = 1.0
    d[:, 4, 0], d[:, 4, 1] = y, x
    d[:, 5, 0], d[:, 5, 2] = z, x
    d[:, 6, 1], d[:, 6, 2] = z, y
    d[:, 7, 0], d[:, 7, 1] = 2 * x, -2 * y
    d[:, 8, 2] = 6 * z
    return d


@dataclass
class _State:
    c: np.ndarray
    e: np.ndarray
    b: np.ndarray
    pose: Pose
    L: np.ndarray

    def copy(self):
        return _State(self.c.copy(), self.e.copy(), self.b.copy(), self.pose, self.L.copy())


class _Problem:
    """The cost's fixed parts: model bases at the vertices involved, the points, the config."""

    def __init__(self, model, colour, points, point_ids, outline, config, chosen, width,
                 height, point_scale):
        self.model, self.colour, self.config = model, colour, config
        self.K = model.n_identity
        self.chosen = np.asarray(chosen, np.int64)
        self.points = np.asarray(points, np.float64)
        self.point_ids = np.asarray(point_ids, np.int64)
        self.outline = None if outline is None else np.asarray(outline, np.float64)
        self.width, self.height = width, height
        self.point_scale = float(point_scale)       # px/cm: point residuals in cm
        self.n_face, self.face_tri = _face_mesh(model)
        self.incident = _incidence(model, self.n_face, self.face_tri)
        self.skin = image_skin(model, skin_vertices(model), config)
        rng = np.random.default_rng(config.seed)
        self.order = self.skin[rng.permutation(len(self.skin))]
        self.Kb = colour.n_modes if config.n_colour is None else min(config.n_colour,
                                                                       colour.n_modes)
        rows = np.full(model.n_vertices, -1, np.int64)
        rows[colour.vertices] = np.arange(len(colour.vertices))
        self.rows = rows
        # The head's occlusion (config.occlusion): the transfer deficit and ambient share.
        self.occlusion = None if config.occlusion == "off" else load_occlusion(model)
        F = self.n_face
        self.id_face = model.identity_matrix[:3 * F]
        self.ex_face = np.ascontiguousarray(model.expression_matrix[:3 * F][:, self.chosen])
        self.mean_face = model.mean[:F].reshape(-1)
        n = len(self.chosen)
        self.sizes = (self.K, n, self.Kb, 3, 1, 2, 3 * N_SH)
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)])
        self.e0 = np.zeros(n)                      # the expression weights anchored to
        self.n_eff = None                          # the ratio term's weight, set at the start
        self.ratio_sigma = config.ratio_sigma      # its scale (ratio_from_start: the start's)
        self.image_sigma = config.image_sigma      # the colour term's scale and weight
        self.image_weight = config.image_weight    # (image_from_start: the start's)
        self._cached, self.anchor = None, None     # anchor: synthesis_anchor.Anchor or None

    def set_occlusion(self, occlusion):
        """Shade with this ``core.model.occlusion.Occlusion`` from now on."""
        self.occlusion, self._cached = occlusion, None

    def face_shape(self, st):
        """(F,3) float64 cm: the face region of state st."""
        flat = (self.mean_face + self.id_face @ st.c.astype(np.float32)
                + self.ex_face @ st.e.astype(np.float32))
        return flat.reshape(-1, 3).astype(np.float64)

    # -- refresh: what is held fixed during an iteration ---------------------------------
    def refresh(self, st, level_weight):
        """The iteration's fixed terms for state st: the sampled skin vertices (seen, not
        grazing), their incident triangles, the outline's vertices, and the model's bases
        and albedo at every vertex these involve."""
        X = self.face_shape(st)
        pose = st.pose
        normals = vertex_normals(X, self.face_tri)
        zoom = min(1.0, 128.0 / max(pose.scale * 16.0, 1.0))
        seen = visible_vertices(pose.transform(X), self.face_tri, self.width, self.height,
                                None, tolerance=0.3, zoom=zoom)
        ok = seen[self.order] & (normals[self.order] @ pose.rotation[2] > self.config.min_cos)
        samples = self.order[ok][:self.config.samples] if self.config.image else self.order[:0]
        if self.n_eff is None:                     # the visible skin's area, foreshortened
            seen_n = normals[self.order[ok]] @ pose.rotation[2]
            self.n_eff = independent_residuals(
                (_vertex_areas(self.model, self.face_tri)[self.order[ok]] * seen_n).sum(),
                self.config.independent_cm)
        outline = None
        if self.outline is not None and self.config.outline:
            outline = (fixed_vertices(self.model) if self.config.outline_match == "fixed"
                       else outline_vertices(self.outline, X, normals, pose, self.model, seen))
        key = (samples.tobytes(), None if outline is None else outline.tobytes())
        if self._cached is not None and self._cached[0] == key:
            return dict(self._cached[1], point_weight=level_weight)
        fixed = self._fixed(samples, outline)
        self._cached = (key, fixed)
        return dict(fixed, point_weight=level_weight)

    def _fixed(self, samples, outline):
        """The model's bases, albedo and the normals' structure at the vertices that the
        samples (and the points) involve."""
        indptr, tris = self.incident
        counts = indptr[samples + 1] - indptr[samples]
        owner = np.repeat(np.arange(len(samples)), counts)
        first = np.repeat(indptr[samples] - np.cumsum(counts) + counts, counts)
        ring_tri = self.face_tri[tris[first + np.arange(counts.sum())]]         # (T,3)
        parts = [samples, ring_tri.reshape(-1), self.point_ids]
        if outline is not None:
            parts.append(outline)
        involved, inverse = np.unique(np.concatenate(parts), return_inverse=True)
        sizes = np.cumsum([len(p) for p in parts])
        local = np.split(inverse, sizes[:-1])
        B = np.transpose(self.model.identity[:, involved, :], (1, 2, 0)).astype(np.float64)
        D = np.transpose(self.model.expression[self.chosen][:, involved, :], (1, 2, 0)).astype(
            np.float64)
        a, U = self._albedo_rows(samples)
        deficit = None
        if self.occlusion is not None:
            mode = self.config.occlusion
            ambient = np.clip(self.occlusion.ambient[samples], 0.05, 1.0)
            factor = ambient if mode == "ambient" else (
                1.0 / ambient if mode == "relative" else np.ones(len(samples)))
            a, U = a * factor[:, None], U * factor[:, None, None]
            if mode != "ambient":
                deficit = self.occlusion.deficit[samples].astype(np.float64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        # The (sample, vertex) pairs of the ring's corners, sorted by sample.
        ring_local = local[1].reshape(-1, 3)
        keys = np.repeat(owner, 3) * len(involved) + ring_local.reshape(-1)
        uniq, pair_of = np.unique(keys, return_inverse=True)
        pairs = np.stack([uniq // len(involved), uniq % len(involved)], 1)
        pair_starts = np.flatnonzero(np.r_[True, pairs[1:, 0] != pairs[:-1, 0]]) if len(
            pairs) else np.zeros(0, np.int64)
        per = np.diff(np.r_[pair_starts, len(pairs)]) if len(pairs) else np.zeros(0, np.int64)
        slot = np.full((len(samples), max(int(per.max(initial=1)), 1)), len(pairs), np.int64)
        rank = np.arange(len(pairs)) - np.repeat(pair_starts, per)
        slot[pairs[:, 0], rank] = np.arange(len(pairs))
        M = np.concatenate([B, D], 2).astype(np.float32)
        Mz = np.concatenate([M, np.zeros((1,) + M.shape[1:], np.float32)])
        pv = np.r_[pairs[:, 1], len(M)][slot]                               # (n,R) vertex
        M_pad = Mz[pv].reshape(len(samples), 3 * slot.shape[1], M.shape[2])  # (n,3R,Ps)
        ratio = (ratio_pairs(self.model, samples, self.config.pair_cm,
                             self.config.pairs_per_sample, self.config.ratio_lips_cm)
                 if self.config.image_term == "ratio" else np.zeros((0, 2), np.int64))
        return dict(samples=samples, outline=outline, ratio_pairs=ratio,
                    involved=involved, mean=self.model.mean[involved].astype(np.float64),
                    B=B, D=D, at_samples=local[0], ring=local[1].reshape(-1, 3),
                    owner=owner, starts=starts, at_points=local[2],
                    at_outline=local[3] if outline is not None else None,
                    albedo_mean=a, albedo_modes=U, deficit=deficit, pairs=pairs, pair_of=pair_of,
                    pair_slot=slot, M_pad=M_pad)

    def _albedo_rows(self, ids):
        """(n,3) mean albedo and (n,3,Kb) its modes at model vertices ids."""
        r = self.rows[ids]
        inside = r >= 0
        a = np.tile(np.asarray(self.colour.skin, np.float64), (len(ids), 1))
        U = np.zeros((len(ids), 3, self.Kb))
        a[inside] = self.colour.mean[r[inside]]
        if self.Kb:
            U[inside] = np.transpose(self.colour.modes[:self.Kb, r[inside]], (1, 2, 0))
        return a, U

    # -- residuals and Jacobians ----------------------------------------------------------
    def terms(self, st, fixed, level, jacobian=True, term=None):
        """Residual blocks [(r (m,), weight (m,), J (m,P) or None[, robust cost])] and the
        prior's cost, for state st with the iteration's fixed parts; term: the image term,
        "colour" or "ratio" (None: the config's ``image_term``)."""
        cfg = self.config
        term = cfg.image_term if term is None else term
        pose = st.pose
        JR = _J @ pose.rotation
        X = fixed["mean"] + fixed["B"] @ st.c + fixed["D"] @ st.e            # (n_inv,3)
        blocks = []

        def point_block(q, at, eta):
            p = pose.project(X[at])
            scale = 1.0 / (self.point_scale * np.sqrt(eta))
            r = ((q - p) * scale).reshape(-1)
            Jm = None
            if jacobian:
                Jm = (self._dp(fixed["B"][at], fixed["D"][at], X[at], JR, pose.scale)
                      * scale).reshape(len(r), -1)
            return r, np.full(len(r), fixed["point_weight"]), Jm

        blocks.append(point_block(self.points, fixed["at_points"], cfg.eta))
        if fixed["outline"] is not None:
            blocks.append(point_block(self.outline, fixed["at_outline"], cfg.outline_eta))
        if cfg.image and len(fixed["samples"]) and term == "ratio":
            if len(fixed["ratio_pairs"]):
                blocks.append(ratio_block(self, st, fixed, level, X, JR, jacobian))
        elif cfg.image and len(fixed["samples"]):
            blocks.append(self._image_block(st, fixed, level, X, JR, jacobian))
        de = (st.e - self.e0) / cfg.expression_sd
        prior = float(st.c @ st.c + st.b @ st.b + 2.0 / cfg.expression_mean * st.e.sum()
                      + de @ de) + (0.0 if self.anchor is None else self.anchor.cost(st))
        return blocks, prior

    def _dp(self, B, D, X, JR, s):
        """(n,2,P) derivative of the projections of points X (n,3) with bases B, D."""
        o, P = self.offsets, self.offsets[-1]
        Jp = np.zeros((len(X), 2, P))
        Jp[:, :, o[0]:o[1]] = s * np.einsum("ij,njk->nik", JR, B)
        Jp[:, :, o[1]:o[2]] = s * np.einsum("ij,njk->nik", JR, D)
        Jp[:, :, o[3]:o[4]] = s * np.einsum("ij,njk->nik", JR, skew_columns(X))
        Jp[:, :, o[4]] = X @ JR.T
        Jp[:, :, o[5]:o[6]] = np.eye(2)
        return Jp

    def _normals(self, X, fixed, jacobian):
        """Unit normals (n,3), model axes, of the sampled vertices (area-weighted over their
        incident triangles, as ``vertex_normals``) and, if asked, their derivative by the
        shape's coefficients (n,3,K+E')."""
        ring, starts = fixed["ring"], fixed["starts"]
        v0, v1, v2 = X[ring[:, 0]], X[ring[:, 1]], X[ring[:, 2]]
        e1, e2 = v1 - v0, v2 - v0
        N = np.add.reduceat(np.cross(e1, e2), starts, axis=0)
        length = np.maximum(np.linalg.norm(N, axis=1), 1e-12)
        n = N / length[:, None]
        if not jacobian:
            return n, None
        # dN of a triangle = [e2 - e1]x d0 - [e2]x d1 + [e1]x d2 (d: a corner's displacement),
        # summed per (sample, vertex) pair, then applied to the vertices' bases.
        A = np.stack([_skew_matrix(e2 - e1), -_skew_matrix(e2), _skew_matrix(e1)], 1)
        pairs, pair_of = fixed["pairs"], fixed["pair_of"]
        Ap = np.zeros((len(pairs), 9))
        flat = A.reshape(-1, 9)
        for k in range(9):
            Ap[:, k] = np.bincount(pair_of, flat[:, k], len(pairs))
        # Per sample its pairs side by side (padded with a zero pair): one batched product.
        slot = fixed["pair_slot"]                                           # (n,R) pair or -1
        Ap = np.concatenate([Ap, np.zeros((1, 9))])[slot].reshape(len(slot), -1, 3, 3)
        Ap = np.transpose(Ap, (0, 2, 1, 3)).reshape(len(slot), 3, -1)     # (n,3,3R)
        dN = np.matmul(Ap.astype(np.float32), fixed["M_pad"]).astype(np.float64)  # (n,3,Ps)
        dn = (dN - n[:, :, None] * np.einsum("nj,njp->np", n, dN)[:, None]) / length[:, None,
                                                                                    None]
        return n, dn

    def appearance(self, st, fixed, level, X, JR, jacobian):
        """At the sampled vertices: the photo's colours I (n,3) and the model's a * shading
        (n,3), linear RGB, and, if asked, their derivatives dI, dm (n,3,P) by the parameters
        (else None)."""
        pose = st.pose
        R, s = pose.rotation, pose.scale
        at = fixed["at_samples"]
        Xs = X[at]
        n_model, dn = self._normals(X, fixed, jacobian)
        n_cam = n_model @ R.T
        basis = self.basis(n_model, R, fixed)                             # (n,9)
        shading = basis @ st.L                                            # (n,3)
        U = fixed["albedo_modes"]
        a = fixed["albedo_mean"] + (U @ st.b if self.Kb else 0.0)
        colour, grad = level.sample(pose.project(Xs), jacobian)
        if not jacobian:
            return colour, a * shading, None, None
        o, P = self.offsets, self.offsets[-1]
        Jp = self._dp(fixed["B"][at], fixed["D"][at], Xs, JR, s)          # (n,2,P)
        dI = np.einsum("ncj,njp->ncp", grad, Jp)                          # (n,3,P)
        dm = np.zeros_like(dI)
        dS = np.einsum("ic,nij->ncj", st.L, _dbasis(n_cam))               # (n,3,3) d shade/dn
        # The normals turn with the camera and change with the shape.
        dn_dw = np.einsum("ij,njk->nik", R, skew_columns(n_model))           # (n,3,3)
        dm[:, :, o[3]:o[4]] = a[:, :, None] * np.einsum("ncj,njk->nck", dS, dn_dw)
        if fixed.get("deficit") is not None:       # the deficit turns with the camera too
            dM = _dsh_rotation(R)                                          # (3,9,9)
            dE = np.einsum("nj,kij,ic->nck", fixed["deficit"], dM, st.L)  # (n,3,3)
            dm[:, :, o[3]:o[4]] += a[:, :, None] * dE
        dn_cam = np.einsum("ij,njp->nip", R, dn)                          # (n,3,Ps)
        dm[:, :, o[0]:o[2]] = a[:, :, None] * np.einsum("ncj,njp->ncp", dS, dn_cam)
        for ch in range(3):
            dm[:, ch, o[6] + ch * N_SH:o[6] + (ch + 1) * N_SH] = a[:, ch, None] * basis
        if self.Kb:
            dm[:, :, o[2]:o[3]] = U * shading[:, :, None]
        return colour, a * shading, dI, dm

    def _image_block(self, st, fixed, level, X, JR, jacobian):
        cfg = self.config
        colour, modelled, dI, dm = self.appearance(st, fixed, level, X, JR, jacobian)
        resid = (colour - modelled) / self.image_sigma                    # (n,3)
        wv, rho = robust(np.linalg.norm(resid, axis=1), cfg.huber, cfg.outlier)
        scale = self.image_weight / len(resid)
        Jm = None if dI is None else -((dI - dm) / self.image_sigma).reshape(resid.size, -1)
        return resid.reshape(-1), np.repeat(wv * scale, 3), Jm, float(rho.sum() * scale)

    def cost(self, st, fixed, level, term=None):
        blocks, prior = self.terms(st, fixed, level, jacobian=False, term=term)
        return _total(blocks, prior)

    def colours(self, st, fixed, level):
        """(observed (n,3), modelled (n,3)) linear RGB at the sampled vertices."""
        X = fixed["mean"] + fixed["B"] @ st.c + fixed["D"] @ st.e
        n_model, _ = self._normals(X, fixed, False)
        colour, _ = level.sample(st.pose.project(X[fixed["at_samples"]]), gradient=False)
        a = fixed["albedo_mean"] + (fixed["albedo_modes"] @ st.b if self.Kb else 0.0)
        return colour, a * (self.basis(n_model, st.pose.rotation, fixed) @ st.L)

    def basis(self, n_model, rotation, fixed):
        """(n,9) the shading's basis rows at the samples: B(R n) of their model-space normals
        (n,3), plus, with ``config.occlusion`` "transfer" or "relative", the occlusion's
        deficit turned into the camera's axes (``core.model.occlusion``; "ambient" and
        "relative" scale the albedo instead, ``fixed["albedo_mean"]``)."""
        B = sh_basis(n_model @ rotation.T)
        if fixed.get("deficit") is not None:
            B = B + fixed["deficit"] @ sh_rotation(rotation).T
        return B

    def light(self, st, fixed, level):
        """The least-squares light (9,3) for state st (the worst tenth of the vertices left
        out: hair, brows the mask missed, highlights)."""
        X = fixed["mean"] + fixed["B"] @ st.c + fixed["D"] @ st.e
        basis = self.basis(self._normals(X, fixed, False)[0], st.pose.rotation, fixed)
        colour, _ = level.sample(st.pose.project(X[fixed["at_samples"]]), gradient=False)
        a = fixed["albedo_mean"] + (fixed["albedo_modes"] @ st.b if self.Kb else 0.0)
        L = fit_lighting_basis(colour, a, basis)
        err = np.linalg.norm(colour - a * (basis @ L), axis=1)
        return fit_lighting_basis(colour, a, basis, (err <= np.percentile(err, 90)).astype(float))


def robust(norm, k, cut):
    """The truncated Huber norm of residual norms (n,) in sigmas, corners k < cut: (IRLS
    weights (n,), rho (n,)): quadratic to k, linear to cut, constant beyond (pulls nothing)."""
    w = np.where(norm <= k, 1.0, np.where(norm <= cut, k / np.maximum(norm, 1e-12), 0.0))
    rho = np.where(norm <= k, norm ** 2, np.where(norm <= cut, 2 * k * norm - k * k,
                                                  2 * k * cut - k * k))
    return w, rho


def _dsh_rotation(rotation, eps=1e-6):
    """(3,9,9): the derivative of ``sh_rotation(R @ rodrigues(w))`` by w at 0 (central
    differences; the fit's rotation step is R @ rodrigues(w))."""
    out = np.zeros((3, N_SH, N_SH))
    for k in range(3):
        w = np.zeros(3)
        w[k] = eps
        out[k] = (sh_rotation(rotation @ rodrigues(w)) - sh_rotation(rotation @ rodrigues(-w))) / (
            2 * eps)
    return out


def _skew_matrix(a):
    """(T,3) -> (T,3,3): [a]x, the matrix of the cross product a x ."""
    out = np.zeros(a.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def _vertex_areas(model, face_tri):
    """(F,) cm^2: a third of the incident face triangles' areas per face vertex, on the mean
    face.  Cached."""
    key = "synthesis_vertex_areas"
    if key not in model.cache:
        X = model.mean.astype(np.float64)
        t = face_tri
        area = 0.5 * np.linalg.norm(np.cross(X[t[:, 1]] - X[t[:, 0]], X[t[:, 2]] - X[t[:, 0]]),
                                    axis=1)
        model.cache[key] = np.bincount(t.reshape(-1), np.repeat(area / 3, 3),
                                       int(t.max()) + 1)
    return model.cache[key]


def _incidence(model, n_face, face_tri):
    """(indptr (F+1,), triangle ids): the face triangles incident to each face vertex."""
    key = "synthesis_incidence"
    if key not in model.cache:
        vert = face_tri.reshape(-1)
        tri = np.repeat(np.arange(len(face_tri)), 3)
        order = np.argsort(vert, kind="stable")
        indptr = np.concatenate([[0], np.cumsum(np.bincount(vert, minlength=n_face))])
        model.cache[key] = (indptr, tri[order])
    return model.cache[key]


def _total(blocks, prior):
    total = prior
    for blk in blocks:
        if len(blk) == 4:
            total += blk[3]
        else:
            r, w, _ = blk
            total += float((w * r * r).sum())
    return float(total)
