"""The head's occlusion (core.model.occlusion): a V-shaped crease against its hand-computed
ambient occlusion, a flat plane unoccluded, the basis's rotation, the shipped table."""

import numpy as np
import pytest

from core.model.camera import rotation_from_euler
from core.model.occlusion import directions_on_sphere, load_occlusion, occlusion_deficit
from core.texture.shading import sh_basis, sh_rotation


def _strip(ys, zs, length=60.0, cells=60):
    """A mesh extruded along x over [-length/2, length/2] from the profile (ys, zs) in the
    (y, z) plane: vertices (N,3), triangles (T,3) wound so the normals face +z."""
    xs = np.linspace(-length / 2, length / 2, cells + 1)
    V = np.array([[x, y, z] for x in xs for y, z in zip(ys, zs)], np.float64)
    m = len(ys)
    T = []
    for i in range(cells):
        for j in range(m - 1):
            a, b = i * m + j, i * m + j + 1
            c, d = (i + 1) * m + j, (i + 1) * m + j + 1
            T += [[a, c, b], [b, c, d]]
    return V, np.array(T, np.int64)


def _bottom(V, ys):
    """The vertex at x = 0 on the profile's point y = 0."""
    return int(np.flatnonzero((np.abs(V[:, 0]) < 1e-9) & (np.abs(V[:, 1]) < 1e-9))[0])


@pytest.mark.parametrize("alpha_deg", [30.0, 45.0, 60.0])
def test_a_crease_bottom_sees_sin_alpha_of_its_hemisphere(alpha_deg):
    # A long V of half-angle alpha about +z, walls w = 3 cm: a point on its axis at height
    # h (the vertex moved ``offset`` along its normal) sees the directions whose angle from
    # the normal in the cross-section is below beta = atan(w sin(alpha) / (w cos(alpha) - h)),
    # the walls' rims; their cosine-weighted share is sin(beta) (the view factor of a line
    # to a slot), the crease's length (40 cm) long enough for its open ends to add little.
    a, w, h = np.radians(alpha_deg), 3.0, 0.2
    s = np.linspace(-w, w, 49)                       # distance along each wall
    V, T = _strip(np.sin(a) * s, np.cos(a) * np.abs(s), length=40.0)
    k = _bottom(V, None)
    D = occlusion_deficit(V, T, [k], np.array([[0.0, 0.0, 1.0]]), directions=400,
                          resolution=1024, offset=h, tolerance=0.05)
    beta = np.arctan(w * np.sin(a) / (w * np.cos(a) - h))
    assert 1 + D[0, 0] == pytest.approx(np.sin(beta), abs=0.03)
    # Symmetric about the normal in y: no left-right part; it sees less from the side (x
    # is the open length, y the walls), so the x^2 - y^2 term goes positive.
    assert abs(D[0, 2]) < 0.02 and D[0, 7] > 0


def test_a_flat_plane_is_not_occluded():
    V, T = _strip(np.linspace(-6, 6, 25), np.zeros(25))
    k = _bottom(V, np.linspace(-6, 6, 25))
    D = occlusion_deficit(V, T, [k], np.array([[0.0, 0.0, 1.0]]), directions=256)
    assert np.abs(D).max() == 0.0


def test_directions_cover_the_sphere_evenly():
    d = directions_on_sphere(256)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.abs(d.mean(0)).max() < 0.01
    # The clamped cosine's integral over the sphere is pi.
    assert 4 * np.pi * np.maximum(d[:, 2], 0).mean() == pytest.approx(np.pi, rel=0.01)


def test_the_basis_turns_with_the_rotation():
    R = rotation_from_euler(20.0, -35.0, 10.0)
    n = np.random.default_rng(0).normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(sh_basis(n @ R.T), sh_basis(n) @ sh_rotation(R).T, atol=1e-10)


def test_the_shipped_table_darkens_the_eye_sockets_not_the_nose_tip(model):
    occ = load_occlusion(model)
    ao = occ.ambient
    assert occ.deficit.shape == (model.n_vertices, 9)
    assert ao[model.landmarks68[30]] > 0.97          # the nose tip: the open sky
    assert ao[model.landmarks68[39]] < 0.85          # the inner eye corner: the socket
    face = model.region_vertices("face")
    assert np.median(ao[face]) > 0.85 and ao[face].min() < 0.3
