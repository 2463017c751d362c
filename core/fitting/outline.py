"""The face's outline (the 17 jaw-line points of the iBUG 68) matched to the model's
silhouette: dynamic correspondence.

A jaw-line point in a photo is where the face's surface turns away from the camera (its
occluding contour), not a fixed place on the skin: as the head turns, another vertex forms
the outline.  So, as eos does, each outline point is matched anew for every pose to the
model vertex of its own stretch of the jaw that lies on the current occluding contour
(camera-space normal about perpendicular to the view, seen) and projects nearest to it.

The "edge" rule (``mode="edge"``): the annotated outline is the face's visible edge, which
is the occluding contour only where the face turns away (the cheek of a turned face's far
side); on the near side and at the chin it is the jaw's lower edge, a line on the skin (the
ICT face region runs on down the neck, so the jaw's underside and the neck, not the jaw line,
are what turn edge-on there).  So the candidates of "edge" are the stretch's contour vertices
on the face's side of the jaw line (``jaw_line``: the mean face's mesh path through the
model's fixed outline vertices) or less than ``_BENEATH_CM`` beneath it (the rounded jaw's
own edge; nothing deeper: no underside or neck vertex), and the
jaw line's own vertices of the stretch that do not face away; each point takes the one that
projects nearest (on the jaw line it slides along the line, as eos's contour does).

The "level" rule (``mode="level"``): the point's own position plays no part; each takes
the stretch's occluding-contour vertex at its fixed vertex's level along the jaw (the
contour vertex across the jaw from the fixed vertex, ``level_vertices``), so it keeps the
fixed vertex's hold along the jaw and slides only across it, onto the silhouette.

The far side (``far_side``, ``ContourPatch(far=...)``): the fixed vertices for the chin and
the near side, the rule above only for the far half of the jaw (the side turned away from
the camera, by the current pose's yaw), and only once |yaw| exceeds a threshold.

Coordinates: model cm (y up, +z front), image px (x right, y down).  Plain numpy.
"""

import numpy as np

from ..model.camera import euler_from_rotation
from ..texture.rendering import vertex_normals as _vertex_normals

__all__ = ["OUTLINE", "OUTLINE_MATCHES", "outline_candidates", "outline_vertices",
           "contour_patch", "jaw_line", "edge_candidates", "ContourPatch", "far_side",
           "FAR_HALVES", "fixed_vertices", "level_vertices", "TURN_POINTS", "turn_variance"]

#: The correspondence rules of ``outline_vertices``.
OUTLINE_MATCHES = ("contour", "edge", "level")

#: The iBUG 68 indices of the outline (jaw-line) points, subject's right ear to left ear.
OUTLINE = tuple(range(17))

#: The outline's far halves by the sign of the yaw (degrees, ``euler_from_rotation``): yaw
#: above 0 turns the subject's left side (points 10-16) away, below 0 the right (0-6); the
#: chin's middle points 7-9 are in neither.
FAR_HALVES = {1: tuple(range(10, 17)), -1: tuple(range(0, 7))}

#: How far (cm, on the mean face) from an outline point's fixed model vertex its contour
#: candidates may lie.
_RADIUS_CM = 4.5
#: How far (cm) beneath the jaw line the "edge" rule still takes a contour vertex.
_BENEATH_CM = 1.0
#: |camera normal . view| below this is on the occluding contour.
_CONTOUR_COS = 0.3
#: The "level" rule's strip (cm, half-width along the jaw) about the fixed vertex's level:
#: about one mesh edge (the jaw line's median edge is 0.48 cm on the mean face).
_LEVEL_CM = 0.5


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
        tri = model.region_triangles("face")
        wanted = np.zeros(model.n_vertices, bool)
        wanted[np.concatenate(outline_candidates(model, radius))] = True
        tri = tri[wanted[tri].any(1)]
        vertices, local = np.unique(tri, return_inverse=True)
        model.cache[key] = (vertices.astype(np.int64), local.reshape(-1, 3).astype(np.int64))
    return model.cache[key]


def jaw_line(model):
    """(L,) int64: the jaw line on the skin, the model vertices of the shortest path over the
    mean face's edges (face region) from fixed outline vertex 0 through 1, 2, ... to 16
    (``model.landmarks68[:17]``), in order, each once.  Cached on the model."""
    key = ("jaw_line",)
    if key not in model.cache:
        import heapq
        tri = model.region_triangles("face")
        e = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]),
                              1), axis=0)
        X = model.mean.astype(np.float64)
        w = np.linalg.norm(X[e[:, 0]] - X[e[:, 1]], axis=1)
        neighbours = {}
        for (u, v), d in zip(e.tolist(), w.tolist()):
            neighbours.setdefault(u, []).append((v, d))
            neighbours.setdefault(v, []).append((u, d))
        fixed = [int(model.landmarks68[j]) for j in OUTLINE]
        path = [fixed[0]]
        for u, v in zip(fixed[:-1], fixed[1:]):          # Dijkstra from u to v
            dist, before, heap = {u: 0.0}, {}, [(0.0, u)]
            while heap:
                d, x = heapq.heappop(heap)
                if x == v:
                    break
                if d > dist[x]:
                    continue
                for y, step in neighbours[x]:
                    if d + step < dist.get(y, np.inf):
                        dist[y], before[y] = d + step, x
                        heapq.heappush(heap, (d + step, y))
            step, x = [], v
            while x != u:
                step.append(x)
                x = before[x]
            path.extend(step[::-1])
        _, first = np.unique(path, return_index=True)
        model.cache[key] = np.asarray(path, np.int64)[np.sort(first)]
    return model.cache[key]


def edge_candidates(model, radius=_RADIUS_CM, beneath=None):
    """Per outline point, the "edge" rule's candidates on the mean face: (above, line), two
    int64 arrays of model vertices: ``above`` the stretch's vertices (``outline_candidates``)
    not beneath the jaw line (beyond its nearest line vertex, along the surface direction
    tangent x normal there signed away from the nose tip, by more than ``beneath`` cm; None:
    ``_BENEATH_CM``), ``line`` the jaw line's vertices within the stretch.  Cached."""
    beneath = _BENEATH_CM if beneath is None else float(beneath)
    key = ("edge_candidates", float(radius), beneath)
    if key not in model.cache:
        X = model.mean.astype(np.float64)
        line = jaw_line(model)
        L = X[line]
        tangent = np.gradient(L, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        normal = _vertex_normals(X, model.region_triangles("face"))[line]
        away = np.cross(tangent, normal)
        away /= np.linalg.norm(away, axis=1, keepdims=True)
        nose = X[model.landmarks68[30]]
        away *= np.sign(((L - nose) * away).sum(1, keepdims=True))
        on_line = np.zeros(model.n_vertices, bool)
        on_line[line] = True
        out = []
        for j, cand in enumerate(outline_candidates(model, radius)):
            d = np.linalg.norm(X[cand][:, None] - L[None], axis=2)
            k = np.argmin(d, axis=1)
            under = ((X[cand] - L[k]) * away[k]).sum(1) > beneath
            out.append((cand[~under & ~on_line[cand]], cand[on_line[cand]]))
        model.cache[key] = tuple(out)
    return model.cache[key]


def outline_vertices(points, vertices, normals, pose, model, seen=None, contour_cos=_CONTOUR_COS,
                     mode="contour", beneath=None):
    """(17,) int64: for each outline point (17,2) px, the model vertex it corresponds to now.

    vertices (N,3) cm and unit normals (N,3), model axes, of the current shape (all model
    vertices, or at least the face region's); pose: the current ``Pose``; seen (N,) bool or
    None: which vertices the z-buffer shows (None: all); mode: "contour" (the stretch's
    occluding-contour vertices) or "edge" (the contour above the jaw line, or less than
    ``beneath`` cm beneath it, and the jaw line itself: ``edge_candidates``) or "level"
    (``level_vertices``: the contour vertex at the fixed vertex's level; ``points`` unused).
    A point whose stretch has no candidate keeps its fixed vertex (``model.landmarks68``).
    """
    if mode not in OUTLINE_MATCHES:
        raise ValueError(f"outline_vertices: mode is one of {OUTLINE_MATCHES}; got {mode!r}")
    if mode == "level":
        return level_vertices(vertices, normals, pose, model, seen, contour_cos)
    q = np.asarray(points, np.float64).reshape(-1, 2)
    facing = normals @ pose.rotation[2]                      # cosine with the view direction
    out = fixed_vertices(model)
    stretches = (outline_candidates(model) if mode == "contour"
                 else edge_candidates(model, beneath=beneath))
    for j, cand in enumerate(stretches):
        if mode == "contour":
            ok = np.abs(facing[cand]) < contour_cos
        else:
            above, line = cand
            cand = np.concatenate([above, line])
            ok = np.r_[np.abs(facing[above]) < contour_cos, facing[line] > -contour_cos]
        if seen is not None:
            ok &= seen[cand]
        cand = cand[ok]
        if len(cand) == 0:
            continue
        p = pose.project(vertices[cand])
        out[j] = cand[np.argmin(((p - q[j]) ** 2).sum(1))]
    return out


def level_vertices(vertices, normals, pose, model, seen=None, contour_cos=_CONTOUR_COS,
                   band=_LEVEL_CM):
    """(17,) int64: per outline point, the occluding-contour vertex of its stretch
    (``outline_candidates``, |normal . view| < contour_cos, seen) at its fixed vertex's
    level along the jaw, for the current shape and pose; no photo point enters.

    The measure, in the image: the jaw's direction at point j is t_j, the unit direction from
    the projection of fixed vertex j-1 to that of j+1 (j to j+1 at point 0, j-1 to j at 16);
    a candidate's level is t_j . (p - p_j) / scale (cm along the jaw from the fixed vertex's
    projection p_j; where the jaw runs upright, as on the sides, the difference in image
    height).  Of the candidates within ``band`` cm of level 0 the outermost is taken (largest
    n_j . p, n_j perpendicular to t_j and pointing away from the mean of the 17 fixed
    vertices' projections: the silhouette at that level); none there: the candidate of the
    smallest |level|; none at all: the fixed vertex.  vertices (N,3) cm, normals (N,3)
    unit, model axes, at least at the stretches' vertices; seen (N,) bool or None (all)."""
    out = fixed_vertices(model)
    P = pose.project(vertices[out])                                     # (17,2) px
    middle = P.mean(0)
    facing = normals @ pose.rotation[2]
    last = len(OUTLINE) - 1
    for j, cand in enumerate(outline_candidates(model)):
        ok = np.abs(facing[cand]) < contour_cos
        if seen is not None:
            ok &= seen[cand]
        cand = cand[ok]
        if len(cand) == 0:
            continue
        t = P[min(j + 1, last)] - P[max(j - 1, 0)]
        t /= max(np.linalg.norm(t), 1e-12)
        n = np.array([-t[1], t[0]])
        if n @ (P[j] - middle) < 0:
            n = -n
        d = pose.project(vertices[cand]) - P[j]
        level = np.abs(d @ t) / pose.scale
        inside = level <= band
        out[j] = (cand[inside][np.argmax(d[inside] @ n)] if inside.any()
                  else cand[np.argmin(level)])
    return out


def fixed_vertices(model):
    """(17,) int64, a new array: the outline points' fixed model vertices
    (``model.landmarks68`` of ``OUTLINE``)."""
    return np.array(model.landmarks68[list(OUTLINE)], np.int64)


#: The outline points ``turn_variance`` weighs down, by name.
TURN_POINTS = ("far", "near", "sides", "all")


def turn_variance(pose, start, width, points="far"):
    """(17,) float: the factor on each outline point's variance for the current pose's yaw
    (degrees, ``euler_from_rotation``): 1 + ((|yaw| - start)_+ / width)^2 for the points
    ``points`` names ("far": the half turned away, ``FAR_HALVES`` by the yaw's sign; "near":
    the other half; "sides": both halves, not the chin's 7-9; "all"), 1 for the others and
    for all at |yaw| <= start.  Smooth in the yaw (the factor and its slope are continuous
    at ``start``); start, width degrees, width > 0."""
    if points not in TURN_POINTS:
        raise ValueError(f"turn_variance: points is one of {TURN_POINTS}; got {points!r}")
    yaw = euler_from_rotation(pose.rotation)[1]
    factor = np.ones(len(OUTLINE))
    grow = 1.0 + (max(abs(yaw) - start, 0.0) / width) ** 2
    side = 1 if yaw > 0 else -1
    which = {"far": FAR_HALVES[side], "near": FAR_HALVES[-side],
             "sides": FAR_HALVES[1] + FAR_HALVES[-1], "all": OUTLINE}[points]
    factor[list(which)] = grow
    return factor


def far_side(pose, threshold):
    """The outline points (a tuple of indices into ``OUTLINE``) on the side of the jaw
    turned away from the camera (``FAR_HALVES``) when the pose's |yaw| exceeds ``threshold``
    degrees; () at or under it, or when threshold is None."""
    if threshold is None:
        return ()
    yaw = euler_from_rotation(pose.rotation)[1]
    if abs(yaw) <= threshold:
        return ()
    return FAR_HALVES[1 if yaw > 0 else -1]


class ContourPatch:
    """The outline candidates' patch of the face mesh (``contour_patch``) with the model's
    bases there (the first K identity modes, the expression shapes ``chosen`` (indices)),
    for ``outline_vertices`` on the current shape: ``match(outline (17,2) px, c (K,),
    e (len(chosen),), pose)`` -> (17,) int64 model vertices, by rule ``mode`` ("contour",
    "edge" or "level", ``outline_vertices``); with ``far``
    (degrees, not None) only the points ``far_side(pose, far)`` names go by the rule, every
    other on its fixed vertex (``model.landmarks68``)."""

    def __init__(self, model, K, chosen, mode="contour", beneath=None, far=None):
        self.model, self.mode, self.beneath, self.far = model, mode, beneath, far
        self.vertices, self.triangles = contour_patch(model)
        key = ("outline_patch_bases", K, tuple(chosen))
        if key not in model.cache:
            v = self.vertices
            model.cache[key] = (
                model.mean[v].astype(np.float64).reshape(-1),
                model.identity[:K, v, :].reshape(K, -1).T.astype(np.float64),       # (3m,K)
                model.expression[:, v, :][chosen].reshape(len(chosen), 3 * len(v)).T.astype(
                    np.float64))
        self.mean, self.B, self.D = model.cache[key]

    def match(self, outline, c, e, pose):
        """(17,) vertices of the outline's points on the current occluding contour (with
        ``far``, of the far side's points; the others' fixed vertices)."""
        if self.far is None:
            return self._match(outline, c, e, pose)
        far = list(far_side(pose, self.far))
        ids = fixed_vertices(self.model)
        if far:
            ids[far] = self._match(outline, c, e, pose)[far]
        return ids

    def _match(self, outline, c, e, pose):
        X = (self.mean + self.B @ c + self.D @ e).reshape(-1, 3)
        full = np.zeros((self.model.n_vertices, 3))
        normals = np.zeros((self.model.n_vertices, 3))
        full[self.vertices] = X
        normals[self.vertices] = _vertex_normals(X, self.triangles)
        return outline_vertices(outline, full, normals, pose, self.model, mode=self.mode,
                                beneath=self.beneath)
