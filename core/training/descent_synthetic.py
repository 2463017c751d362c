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
"""

import numpy as np

from .synthetic_crops import SyntheticCropConfig

__all__ = ["POSITION", "SCALE", "MIRRORED", "CACHE", "descent_crops", "frame"]

#: Uniform jitter of the reference square: centre by up to POSITION x side in x and y, side
#: by up to SCALE (relative).
POSITION, SCALE = 0.036, 0.14
#: Share of the crops flipped left to right.
MIRRORED = 0.5
#: Where the crops are cached (never in the repository: the backgrounds come from photos).
CACHE = "/tmp/likeness_synthetic_descent"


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


def descent_crops(n, seed=0, config=SyntheticCropConfig(), cache_dir=CACHE, log=None,
                  with_regions=False, vertices=None):
    """n synthetic crops: grey (n, 200, 200) uint8 and the 51 inner points' exact targets
    (n, 51, 2) crop px in ``POINTS`` order (the vertices of ``vertices``, None: the shipped
    point-vertex table, projected); face i from ``default_rng([seed, i])``.  With
    ``with_regions`` also the render's regions (n, 200, 200) uint8 in the crops (0
    background, 1 skin, 2 eyeball, 3 mouth's inside; nearest sample; not cached).  Cached
    under ``cache_dir`` (None: not), keyed by everything that makes them."""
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

