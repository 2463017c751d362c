"""The face's outline (the 17 jaw-line points of the iBUG 68) matched to the model's
silhouette: dynamic correspondence.

A jaw-line point in a photo is where the face's surface turns away from the camera (its
occluding contour), not a fixed place on the skin: as the head turns, another vertex forms
the outline.  So, as eos does, each outline point is matched anew for every pose to the
model vertex of its own stretch of the jaw that lies on the current occluding contour
(camera-space normal about perpendicular to the view, seen) and projects nearest to it.

Coordinates: model cm (y up, +z front), image px (x right, y down).  Plain numpy.
"""

import numpy as np

__all__ = ["OUTLINE", "outline_candidates", "outline_vertices", "contour_patch"]

#: The iBUG 68 indices of the outline (jaw-line) points, subject's right ear to left ear.
OUTLINE = tuple(range(17))

#: How far (cm, on the mean face) from an outline point's fixed model vertex its contour
#: candidates may lie.
_RADIUS_CM = 4.5
#: |camera normal . view| below this is on the occluding contour.
_CONTOUR_COS = 0.3


def outline_candidates(model, radius=_RADIUS_CM):
    """Per outline point, the face-region vertices (int64 arrays) within ``radius`` cm of its
    fixed vertex (``model.landmarks68``) on the mean face: the stretch of the jaw it may be
    matched to.  Cached on the model."""
    key = ("outline_candidates", float(radius))
    if key not in model.cache:
        a, b = model.regions["face"]
        face = model.mean[a:b].astype(np.float64)
        out = []
        for j in OUTLINE:
            v = int(model.landmarks68[j])
            d = np.linalg.norm(face - model.mean[v], axis=1)
            out.append(a + np.flatnonzero(d < radius))
        model.cache[key] = tuple(out)
    return model.cache[key]


def contour_patch(model, radius=_RADIUS_CM):
    """The part of the face mesh that decides the outline candidates' normals: (vertices
    (m,) int64, model ids, sorted; triangles (T,3) int64 indices into them), every face
    triangle with a corner among the candidates of ``outline_candidates``.  Normals computed
    on the patch (``core.texture.rendering.vertex_normals``) equal the face mesh's at the
    candidates.  Cached on the model."""
    key = ("outline_patch", float(radius))
    if key not in model.cache:
        a, b = model.regions["face"]
        tri = model.triangles
        tri = tri[(tri >= a).all(1) & (tri < b).all(1)]
        wanted = np.zeros(model.n_vertices, bool)
        wanted[np.concatenate(outline_candidates(model, radius))] = True
        tri = tri[wanted[tri].any(1)]
        vertices, local = np.unique(tri, return_inverse=True)
        model.cache[key] = (vertices.astype(np.int64), local.reshape(-1, 3).astype(np.int64))
    return model.cache[key]


def outline_vertices(points, vertices, normals, pose, model, seen=None, contour_cos=_CONTOUR_COS):
    """(17,) int64: for each outline point (17,2) px, the model vertex it corresponds to now.

    vertices (N,3) cm and unit normals (N,3), model axes, of the current shape (all model
    vertices, or at least the face region's); pose: the current ``Pose``; seen (N,) bool or
    None: which vertices the z-buffer shows (None: all).  A point whose stretch has no
    contour vertex keeps its fixed vertex (``model.landmarks68``).
    """
    q = np.asarray(points, np.float64).reshape(-1, 2)
    facing = normals @ pose.rotation[2]                      # cosine with the view direction
    out = np.array([model.landmarks68[j] for j in OUTLINE], np.int64)
    for j, cand in enumerate(outline_candidates(model)):
        ok = np.abs(facing[cand]) < contour_cos
        if seen is not None:
            ok &= seen[cand]
        cand = cand[ok]
        if len(cand) == 0:
            continue
        p = pose.project(vertices[cand])
        out[j] = cand[np.argmin(((p - q[j]) ** 2).sum(1))]
    return out
