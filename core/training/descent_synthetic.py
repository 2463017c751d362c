"""Synthetic training crops of model faces for the descent's inner steps (issue 18), exact by construction.

The faces are ``core.training.synthetic_crops.render_face``'s (identity, three observable
expressions, yaw up to 35 deg, the colour model's albedo, irises, the mouth's inside, a share
under a hard side light, backgrounds from the fit people's photos or noise, 140-560 px
pictures), the same faces the corner network's synthetic crops draw for a seed and index.

Targets: the 51 inner points (``core.landmarks.points.POINTS`` order) are the vertices of
``core/weights/point_vertices.json`` (``core.landmarks.vertices.measured_vertices``)
projected by the face's pose, with no noise.  That table holds, per point, the model vertex
whose image position faces68's annotation in the model's convention follows on average, so
these targets mean what the real training targets mean (``to_model_convention`` of faces68's
annotation); the model's own iBUG list (``MorphableModel.landmarks68``) lies elsewhere for 33
of the 51 points (the nose tip 3 mm higher, the brows 2.6-3.3 mm higher, ...), and training
on it would teach the steps two conventions at once.

Framing: as ``core.training.corners.training_set`` frames real faces, whose crops are the
shipped detector's square (``detector_square``, jittered by ``DETECTOR_JITTER``): the
detector is not run on the renders (it misses about a third of them, bench/corners.py
--sets synthetic), ``reference_square`` of the targets' six corners stands in, as it does
in ``build_crops`` where the detector misses a real face: the detector crop's median
geometry relative to the points (``face_square``), axis-aligned (the face's roll stays in
the crop, as in a detector crop), its centre and side jittered uniformly by ``POSITION`` x
side and ``SCALE`` (standard deviations 0.021 x side and 8%: the detector's own scatter on
faces68, 0.05 face extents and 7.5% in side, with ``DETECTOR_JITTER`` on top).  Grey,
200 x 200, crop px (``core.detection.crop``: x right, y down); a share ``MIRRORED`` flipped
left to right (``mirror_crops`` with ``POINTS_MIRROR``: the points swap sides).  Face i of
a seed is drawn from ``default_rng([seed, i])`` (the render, then its framing and mirror),
so a face does not depend on how many are drawn; cached outside the repository.

The nose's targets (``nose``, the trainer's ``--synthetic-nose``): "table" (the default)
as above; "model": the tip and the bridge (``MODEL_NOSE``, iBUG 27-30) on the model's own
vertices (``MorphableModel.landmarks68``) instead of the table's, the other 47 points as
before.  The table's tip and lower bridge are faces68's low nose (3.1 mm below the model's
tip vertex on the mean face); the james scan's 3D landmarks, which iBUG-marked photos
follow, put the tip 0.3 mm from the model's vertex and 3.5 mm above the table's (docs/
accuracy.md, session 18).  The crops and their cache are the "table" ones; only those four
targets are projected again (``retarget``: the faces' geometry replayed by
``synthetic_crops.face_geometry``, carried into each crop by the similarity, mirrored or
not, that maps the face's table targets exactly onto the cached crop's).
"""

import numpy as np

from .synthetic_crops import SyntheticCropConfig

__all__ = ["POSITION", "SCALE", "MIRRORED", "CACHE", "NOSE_RULES", "MODEL_NOSE",
           "descent_crops", "frame", "nose_vertices", "crop_map", "retarget"]

#: Uniform jitter of the reference square: centre by up to POSITION x side in x and y, side
#: by up to SCALE (relative).
POSITION, SCALE = 0.036, 0.14
#: Share of the crops flipped left to right.
MIRRORED = 0.5
#: Where the crops are cached (never in the repository: the backgrounds come from photos).
CACHE = "/tmp/likeness_synthetic_descent"
#: The rules for the nose's synthetic targets (``descent_crops``' ``nose``), the default first.
NOSE_RULES = ("table", "model")
#: The points (iBUG) whose targets ``nose="model"`` puts on the model's own vertices.
MODEL_NOSE = (27, 28, 29, 30)


def frame(image, points, rng):
    """The crop of one render (image (S, S, 3) uint8, points (51, 2) px, the six corners
    first): (grey (200, 200) uint8, points (51, 2) crop px, the FaceCrop)."""
    from ..detection.crop import crop_square
    from ..io.imageops import to_grey
    from .corner_data import reference_square
    centre, side = reference_square(points[:6], rng, POSITION, SCALE)
    crop = crop_square(image, centre, side)
    grey = np.clip(to_grey(crop.image) + 0.5, 0, 255).astype(np.uint8)
    return grey, crop.from_original(points), crop


def nose_vertices(model, ids, nose="table"):
    """The 51 target vertex ids (POINTS order) under the nose rule ``nose`` (``NOSE_RULES``):
    ``ids`` themselves for "table"; for "model" the points of ``MODEL_NOSE`` replaced by
    ``model.landmarks68`` of them."""
    from ..landmarks.points import POINTS
    if nose not in NOSE_RULES:
        raise ValueError(f"--synthetic-nose {nose!r}: known rules {NOSE_RULES}")
    out = np.array(ids, np.int64)
    if nose == "model":
        for i in MODEL_NOSE:
            out[POINTS.index(i)] = model.landmarks68[i]
    return out


def crop_map(original, crop, mirror, size=200, tol=1e-6):
    """The map from a face's original px to its crop's: original (K, 2) and crop (K, 2) the
    same points (the crop's perhaps flipped by ``mirror_crops`` with the permutation
    ``mirror``).  Returns a function (K, 2) original px -> (K, 2) crop px, the similarity
    (and flip) that carries ``original`` exactly onto ``crop``; raises ValueError when
    neither the plain nor the mirrored similarity fits within ``tol`` px."""
    a = original[:, 0] + 1j * original[:, 1]
    for flipped in (False, True):
        c = crop[list(mirror)] if flipped else crop
        c = c.copy()
        if flipped:
            c[:, 0] = size - 1 - c[:, 0]
        b = c[:, 0] + 1j * c[:, 1]
        A = np.stack([a, np.ones_like(a)], axis=1)
        (w, t), *_ = np.linalg.lstsq(A, b, rcond=None)
        if np.abs(A @ [w, t] - b).max() < tol:
            def apply(p, w=w, t=t, flipped=flipped):
                z = w * (p[:, 0] + 1j * p[:, 1]) + t
                q = np.stack([z.real, z.imag], axis=1)
                if flipped:
                    q[:, 0] = size - 1 - q[:, 0]
                    q = q[list(mirror)]
                return q
            return apply
    raise ValueError("the crop's points are not a similarity of the face's targets")


def retarget(points, seed, config, old_ids, new_ids, model, log=None):
    """Crop targets (n, 51, 2) of ``descent_crops`` made on ``old_ids`` -> the same crops'
    targets on ``new_ids`` (51,): face i's geometry replayed from ``default_rng([seed, i])``
    (``face_geometry``), both vertex sets projected, the new ones carried into the crop by
    ``crop_map`` of the old ones onto ``points[i]``; the points whose vertex does not change
    are returned as given, bit for bit."""
    from ..landmarks.points import POINTS_MIRROR
    from .synthetic_crops import face_geometry
    old_ids, new_ids = np.asarray(old_ids, np.int64), np.asarray(new_ids, np.int64)
    out = np.array(points, np.float64, copy=True)
    for i in range(len(out)):
        X, pose = face_geometry(model, np.random.default_rng([seed, i]), config)
        apply = crop_map(pose.project(X[old_ids]), out[i], POINTS_MIRROR)
        old, new = apply(pose.project(X[old_ids])), apply(pose.project(X[new_ids]))
        changed = (old != new).any(axis=1)            # in crop order (a mirror permutes)
        out[i, changed] = new[changed]
        if log and (i + 1) % 1000 == 0:
            log(f"retargeted {i + 1} of {len(out)}")
    return out


def descent_crops(n, seed=0, config=SyntheticCropConfig(), cache_dir=CACHE, log=None,
                  with_regions=False, vertices=None, nose="table"):
    """n synthetic crops: grey (n, 200, 200) uint8 and the 51 inner points' exact targets
    (n, 51, 2) crop px in ``POINTS`` order (the vertices of ``vertices``, None: the shipped
    point-vertex table, projected); face i from ``default_rng([seed, i])``.  With
    ``with_regions`` also the render's regions (n, 200, 200) uint8 in the crops (0
    background, 1 skin, 2 eyeball, 3 mouth's inside; nearest sample; not cached).  Cached
    under ``cache_dir`` (None: not), keyed by everything that makes them.  ``nose``
    (``NOSE_RULES``): "model" gives the same crops (the "table" ones, from their cache) with
    the targets of ``MODEL_NOSE`` on the model's own vertices (``retarget``)."""
    if nose != "table":
        from ..model.morphable_model import load_model
        from ..landmarks.vertices import measured_vertices
        model = load_model()
        ids = measured_vertices(model) if vertices is None else np.asarray(vertices, np.int64)
        new = nose_vertices(model, ids, nose)
        made = descent_crops(n, seed, config, cache_dir, log, with_regions, ids, "table")
        points = retarget(made[1], seed, config, ids, new, model, log)
        return (made[0], points) + tuple(made[2:])
    from ..landmarks.points import POINTS_MIRROR
    from ..landmarks.vertices import measured_vertices
    from ..model.morphable_model import load_model
    from .corner_data import mirror_crops
    from .synthetic_crops import drawn_crops, regions_in
    model = load_model()
    ids = measured_vertices(model) if vertices is None else np.asarray(vertices, np.int64)

    def one_crop(r, rng):
        target = r.face.pose.project(r.face.vertices[ids])
        g, p, crop = frame(r.image, target, rng)
        reg = regions_in(crop, r.regions) if with_regions else None
        if rng.random() < MIRRORED:
            g, p = (a[0] for a in mirror_crops(g[None], p[None], POINTS_MIRROR))
            reg = None if reg is None else reg[:, ::-1]
        return g, p, reg

    key = (n, seed, config, POSITION, SCALE, MIRRORED, ids.tolist(), "descent v1")
    return drawn_crops(n, seed, config, key, cache_dir, len(ids), one_crop, log,
                       "synthetic descent face", with_regions)

