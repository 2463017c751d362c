"""The renderer on scenes small enough to compute by hand."""

import numpy as np

from core.texture.rendering import depth_buffer, rasterize, render_lit, visible_vertices
from core.texture.shading import sh_basis


def _triangle():
    # Right triangle with legs of 10 px from (2, 2); depth 1 everywhere; facing the camera.
    screen = np.array([[2.0, 2.0, 1.0], [12.0, 2.0, 1.0], [2.0, 12.0, 1.0]])
    return screen, np.array([[0, 1, 2]])


def test_one_lit_triangle():
    screen, tri = _triangle()
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    albedo = np.tile([0.5, 0.4, 0.2], (3, 1))
    L = np.zeros((9, 3))
    L[0] = [0.6, 0.7, 0.8]          # ambient per channel
    L[3] = [0.2, 0.1, 0.4]          # light from the viewer (z)
    L[8] = [0.05, 0.0, 0.0]         # 3 z^2 - 1 = 2 for n = z
    image, raster = render_lit(screen, tri, normals, albedo, L, 16, 16, background=-1.0)
    # Pixel centres (x, y) with x, y >= 2 and (x - 2) + (y - 2) <= 10: 1 + 2 + ... + 11.
    assert raster.mask.sum() == 66
    expected = np.array([0.5 * (0.6 + 0.2 + 0.1), 0.4 * (0.7 + 0.1), 0.2 * (0.8 + 0.4)])
    np.testing.assert_allclose(image[3, 3], expected, atol=1e-6)
    np.testing.assert_allclose(image[raster.mask], np.tile(expected, (66, 1)), atol=1e-6)
    assert (image[11, 11] == -1.0).all() and (image[1, 5] == -1.0).all()


def test_shading_varies_with_the_normal_per_pixel():
    screen, tri = _triangle()
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    L = np.zeros((9, 3))
    L[1] = 1.0                      # light from the right (x)
    image, raster = render_lit(screen, tri, normals, np.ones((3, 3)), L, 16, 16)
    # At the first vertex the normal is z: no x light; halfway to the second it is (1,0,1)/|.|.
    assert abs(image[2, 2, 0]) < 1e-6
    n = np.array([0.5, 0.0, 0.5]) / np.linalg.norm([0.5, 0.0, 0.5])
    np.testing.assert_allclose(image[2, 7, 0], sh_basis(n) @ L[:, 0], atol=1e-6)


def test_visibility_behind_a_nearer_triangle():
    screen, tri = _triangle()
    # A second, larger triangle in front (depth 5) covering the first one's corner (2, 2).
    front = np.array([[0.0, 0.0, 5.0], [8.0, 0.0, 5.0], [0.0, 8.0, 5.0]])
    allv = np.concatenate([screen, front])
    tris = np.array([[0, 1, 2], [3, 4, 5]])
    seen = visible_vertices(allv, tris, 16, 16, vertex_ids=[0, 1, 2], tolerance=0.1)
    assert seen.tolist() == [False, True, True]
    # Outside the picture is not seen.
    moved = allv.copy()
    moved[1, 0] = 40.0
    assert not visible_vertices(moved, tris, 16, 16, vertex_ids=[1])[0]


def test_rasterize_keeps_the_nearest_fragment():
    screen, tri = _triangle()
    far = screen.copy()
    far[:, 2] = -3.0
    r = rasterize(np.concatenate([far, screen]), np.array([[0, 1, 2], [3, 4, 5]]), 16, 16)
    assert (r.triangle[r.mask] == 1).all()


def _box_depth_buffer(screen, triangles, width, height):
    """The plain reference: every pixel centre of each triangle's bounding box tested
    with its barycentric weights (all >= -1e-9), the largest depth kept."""
    depth = np.full((height, width), -np.inf)
    for i0, i1, i2 in np.asarray(triangles):
        p0, p1, p2 = screen[i0], screen[i1], screen[i2]
        area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1])
        if abs(area) <= 1e-12:
            continue
        xs, ys = (p0[0], p1[0], p2[0]), (p0[1], p1[1], p2[1])
        y0, y1 = max(int(np.ceil(min(ys))), 0), min(int(np.floor(max(ys))), height - 1)
        x0, x1 = max(int(np.ceil(min(xs))), 0), min(int(np.floor(max(xs))), width - 1)
        for y in range(y0, y1 + 1):
            for x in range(x0, x1 + 1):
                dx, dy = x - p0[0], y - p0[1]
                b1 = (dx * (p2[1] - p0[1]) - dy * (p2[0] - p0[0])) / area
                b2 = ((p1[0] - p0[0]) * dy - (p1[1] - p0[1]) * dx) / area
                b0 = 1.0 - b1 - b2
                if min(b0, b1, b2) >= -1e-9:
                    depth[y, x] = max(depth[y, x], b0 * p0[2] + b1 * p1[2] + b2 * p2[2])
    return depth.astype(np.float32)


def test_the_depth_buffer_is_the_per_box_reference_and_the_rasterisers_depth():
    # Random triangles (some degenerate, some reaching past the picture, some wound either
    # way) and the fitted-head-sized case of many small ones: the same depths, pixel for
    # pixel, within float32 rounding, as the per-box reference and as rasterize's.
    rng = np.random.default_rng(6)
    screen = np.column_stack([rng.random((90, 2)) * 50 - 8, rng.random(90) * 10])
    tri = rng.integers(0, 90, (70, 3))
    tri[:3, 1] = tri[:3, 0]                                  # degenerate
    small = np.column_stack([rng.random((3000, 2)) * 38, rng.random(3000) * 5])
    small_tri = np.arange(3000).reshape(-1, 3)
    small[small_tri[:, 1]] = small[small_tri[:, 0]] + rng.normal(0, 1.5, (1000, 3))
    small[small_tri[:, 2]] = small[small_tri[:, 0]] + rng.normal(0, 1.5, (1000, 3))
    for s, t in ((screen, tri), (small, small_tri)):
        want = _box_depth_buffer(s, t, 40, 30)
        got = depth_buffer(s, t, 40, 30)
        assert got.dtype == np.float32 and got.shape == (30, 40)
        assert np.array_equal(np.isfinite(got), np.isfinite(want))
        seen = np.isfinite(want)
        assert seen.sum() > 50 and (~seen).sum() > 10
        np.testing.assert_allclose(got[seen], want[seen], rtol=0, atol=1e-5)
        np.testing.assert_allclose(rasterize(s, t, 40, 30).depth[seen], want[seen],
                                   rtol=0, atol=1e-5)
    assert np.isinf(depth_buffer(screen, tri[:0], 8, 8)).all()
