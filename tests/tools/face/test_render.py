"""Tests of the z-buffered software rasteriser (gem3d.tools.face.render)."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.face.render import (
    Camera,
    interpolate,
    rasterize,
    render,
    render_attributes,
    triangulate,
)

CAM = Camera(fx=100.0, fy=100.0, cx=31.5, cy=23.5, width=64, height=48)


def quad(x0: float, x1: float, y0: float, y1: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned rectangle at depth z, one quad facing the camera."""
    v = np.array([[x0, y0, z], [x0, y1, z], [x1, y1, z], [x1, y0, z]], np.float32)
    return v, np.array([[0, 1, 2, 3]], np.int32)


def grid(n: int, m: int, jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x m vertex grid over [-1, 1]^2 (z = 0) as quads, optionally jittered inside."""
    s, t = np.meshgrid(np.linspace(-1, 1, m), np.linspace(-1, 1, n))
    rng = np.random.default_rng(seed)
    inner = (np.abs(s) < 1) & (np.abs(t) < 1)
    step = 2.0 / (max(n, m) - 1)
    s = s + inner * rng.uniform(-jitter, jitter, s.shape) * step
    t = t + inner * rng.uniform(-jitter, jitter, t.shape) * step
    v = np.stack([s, t, np.zeros_like(s)], -1).reshape(-1, 3)
    k = np.arange(n * m).reshape(n, m)
    f = np.stack([k[:-1, :-1], k[1:, :-1], k[1:, 1:], k[:-1, 1:]], -1).reshape(-1, 4)
    return v, f.astype(np.int32)


def test_plane_constant_depth_and_exact_coverage() -> None:
    # x in [-10, 10] mm at z = 100 projects to columns [21.5, 41.5]: centres 22..41.
    v, f = quad(-10.0, 10.0, -8.0, 6.0, 100.0)
    r = rasterize(v, f, CAM)
    expected = np.zeros((48, 64), bool)
    expected[16:30, 22:42] = True  # rows: y in [15.5, 29.5]
    np.testing.assert_array_equal(r.mask, expected)
    assert np.all(r.depth[r.mask] == np.float32(100.0))
    assert np.all(np.isinf(r.depth[~r.mask]))
    assert np.all(r.triangle[~r.mask] == -1) and np.all(r.triangle[r.mask] >= 0)


def test_edges_through_pixel_centres_follow_top_left_rule() -> None:
    cam = Camera(fx=100.0, fy=100.0, cx=20.0, cy=20.0, width=40, height=40)
    v, f = quad(-10.0, 10.0, -5.0, 5.0, 100.0)  # columns 10..30, rows 15..25 exactly
    r = rasterize(v, f, cam)
    rows, cols = np.nonzero(r.mask)
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (10, 29, 15, 24)
    assert r.mask.sum() == 20 * 10


def test_watertight_no_holes_on_a_jittered_mesh() -> None:
    v, f = grid(13, 17, jitter=0.3)
    v = v * np.array([20.0, 15.0, 1.0]) + np.array([0.0, 0.0, 100.0])
    r = rasterize(v.astype(np.float32), f, CAM)
    # Every centre strictly inside the outer rectangle is covered, exactly as for one quad.
    one = rasterize(*quad(-20.0, 20.0, -15.0, 15.0, 100.0), CAM)
    np.testing.assert_array_equal(r.mask, one.mask)


def test_tilted_plane_matches_ray_plane_intersection() -> None:
    v, f = grid(9, 9)
    normal = np.array([0.3, -0.2, 1.0])
    normal /= np.linalg.norm(normal)
    v = v * 25.0
    v[:, 2] = 120.0 - (normal[0] * v[:, 0] + normal[1] * v[:, 1]) / normal[2]
    r = rasterize(v.astype(np.float32), f, CAM)
    assert r.mask.sum() > 1000
    d = CAM.rays(CAM.pixel_centres()[r.mask])
    p0 = v[0].astype(np.float32).astype(np.float64)
    z = (normal @ p0) / (d @ normal)
    np.testing.assert_allclose(r.depth[r.mask], z, rtol=2e-6)


def test_barycentrics_sum_to_one_and_reproject_to_pixel_centres() -> None:
    v, f = grid(5, 6, jitter=0.3, seed=1)
    v = v * 25.0
    v[:, 2] = 100.0 + 10.0 * np.sin(v[:, 0] / 7.0) + 0.2 * v[:, 1]
    v = v.astype(np.float32)
    r = rasterize(v, f, CAM)
    b = r.barycentric[r.mask]
    np.testing.assert_allclose(b.sum(1), 1.0, atol=1e-6)
    assert b.min() >= 0.0
    corners = v[r.triangles[r.triangle[r.mask]]].astype(np.float64)  # (n, 3, 3)
    points = (b[:, :, None] * corners).sum(1)
    np.testing.assert_allclose(CAM.project(points), CAM.pixel_centres()[r.mask], atol=1e-3)
    np.testing.assert_allclose(points[:, 2], r.depth[r.mask], rtol=1e-6)


@pytest.mark.parametrize("front_first", [True, False])
def test_nearer_triangle_wins_the_depth_test(front_first: bool) -> None:
    far = np.array([[-20, -15, 200], [20, -15, 200], [0, 15, 200]], np.float32)
    near = np.array([[-5, -5, 100], [5, -5, 100], [0, 5, 100]], np.float32)
    v = np.concatenate([near, far] if front_first else [far, near])
    f = np.array([[0, 1, 2], [3, 4, 5]], np.int32)
    r = rasterize(v, f, CAM)
    near_id = 0 if front_first else 1
    front = r.triangle == near_id
    assert front.sum() > 20
    assert np.all(r.depth[front] == 100.0)
    assert np.all(r.depth[r.mask & ~front] == 200.0)
    alone = rasterize(near, np.array([[0, 1, 2]]), CAM)
    np.testing.assert_array_equal(front, alone.mask)  # wins every pixel it covers


def test_non_square_pixels() -> None:
    cam = Camera(fx=1000.0, fy=500.0, cx=319.5, cy=119.5, width=640, height=240)
    np.testing.assert_allclose(
        cam.project(np.array([[100.0, 100.0, 1000.0], [0.0, 0.0, 500.0]])),
        [[419.5, 169.5], [319.5, 119.5]],
    )
    np.testing.assert_allclose(cam.rays(np.array([[419.5, 169.5]])), [[0.1, 0.1, 1.0]])
    v, f = quad(-50.0, 50.0, -50.0, 50.0, 1000.0)  # x in [269.5, 369.5], y in [94.5, 144.5]
    r = rasterize(v, f, cam)
    rows, cols = np.nonzero(r.mask)
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (270, 369, 95, 144)
    assert r.mask.sum() == 100 * 50


def test_checkerboard_texture_lands_where_expected() -> None:
    # 4 x 4 texel checker, texel (0, 0) (top-left, v near 1) white.
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[(np.add.outer(np.arange(4), np.arange(4)) % 2) == 0] = 255
    tex[0, 0] = (255, 0, 0)  # mark the top-left texel red
    v, f = quad(-16.0, 16.0, -16.0, 16.0, 100.0)  # 32 x 32 px, columns 15.5..47.5
    cam = Camera(fx=100.0, fy=100.0, cx=31.5, cy=31.5, width=64, height=64)
    # Corners (x0, y0) top-left, (x0, y1) bottom-left, (x1, y1), (x1, y0): v = 0 at bottom.
    uv = np.array([[0, 1], [0, 0], [1, 0], [1, 1]], np.float32)
    r = render(v, f, cam, uv=uv, texture=tex, shading=False, background=0.5)
    img = r.image
    # Each texel covers 8 x 8 pixels starting at column/row 16; look at cell centres.
    for ti in range(4):
        for tj in range(4):
            i, j = 16 + 8 * ti + 3, 16 + 8 * tj + 3  # away from bilinear blends
            np.testing.assert_allclose(img[i, j], tex[ti, tj] / 255.0, atol=0.13)
    np.testing.assert_allclose(img[19, 19], [1, 0, 0], atol=0.13)
    assert np.all(img[~r.mask] == 0.5)


def test_texture_lookup_is_bilinear_between_texel_centres() -> None:
    # A ramp along columns and one along rows: bilinear reproduces them exactly.
    wt, ht = 8, 5
    tex = np.zeros((ht, wt, 3), np.uint8)
    tex[..., 0] = 30 * np.arange(wt)[None, :]
    tex[..., 1] = 50 * np.arange(ht)[:, None]
    v, f = quad(-16.0, 16.0, -16.0, 16.0, 100.0)
    cam = Camera(fx=100.0, fy=100.0, cx=31.5, cy=31.5, width=64, height=64)
    uv = np.array([[0, 1], [0, 0], [1, 0], [1, 1]], np.float32)
    r = render(v, f, cam, uv=uv, texture=tex, shading=False)
    rows, cols = np.nonzero(r.mask)
    u, vv = (cols - 15.5) / 32.0, 1.0 - (rows - 15.5) / 32.0  # this pixel's uv
    col = np.clip(u * wt - 0.5, 0, wt - 1)  # continuous texel column, clamped at borders
    row = np.clip((1.0 - vv) * ht - 0.5, 0, ht - 1)
    np.testing.assert_allclose(r.image[r.mask][:, 0], 30 * col / 255.0, atol=1e-5)
    np.testing.assert_allclose(r.image[r.mask][:, 1], 50 * row / 255.0, atol=1e-5)


def test_lambert_shading_of_a_plane() -> None:
    v, f = quad(-10.0, 10.0, -10.0, 10.0, 100.0)
    light = np.array([0.0, -1.0, -1.0])
    r = render(v, f, CAM, light_dir=light, ambient=0.2)
    expected = 0.2 + 0.8 * np.sqrt(0.5)  # normal (0, 0, -1) turned to the camera
    np.testing.assert_allclose(r.image[r.mask], expected, rtol=1e-5)
    colours = np.array([[1.0, 0.0, 0.0]] * 2 + [[0.0, 0.0, 1.0]] * 2)
    r2 = render(v, f, CAM, vertex_colors=colours, shading=False)
    assert np.all(r2.image[r.mask][:, 1] == 0.0)
    np.testing.assert_allclose(r2.image[r.mask].sum(1), 1.0, rtol=1e-5)


def test_empty_scene_is_all_background() -> None:
    for v, f in [
        (np.zeros((0, 3), np.float32), np.zeros((0, 4), np.int32)),
        (quad(-10.0, 10.0, -10.0, 10.0, -100.0)),  # behind the camera
        (quad(500.0, 600.0, -10.0, 10.0, 100.0)),  # off screen
    ]:
        r = render(v, f, CAM, background=(0.1, 0.2, 0.3))
        assert not r.mask.any() and np.all(r.triangle == -1) and np.all(np.isinf(r.depth))
        np.testing.assert_allclose(r.image, np.broadcast_to([0.1, 0.2, 0.3], r.image.shape))


def test_quads_equal_their_two_triangles() -> None:
    v, f = grid(6, 7, jitter=0.3, seed=2)
    v = (v * 25.0 + np.array([0.0, 0.0, 100.0])).astype(np.float32)
    v[:, 2] += 5.0 * np.cos(v[:, 0] / 9.0)
    tris, tri_face = triangulate(f)
    np.testing.assert_array_equal(tris[0::2], f[:, [0, 1, 2]])
    np.testing.assert_array_equal(tris[1::2], f[:, [0, 2, 3]])
    rq = render(v, f, CAM)
    rt = render(v, tris, CAM)
    for name in ("image", "depth", "triangle", "barycentric", "mask"):
        np.testing.assert_array_equal(getattr(rq, name), getattr(rt, name))
    np.testing.assert_array_equal(rq.face[rq.mask], rq.triangle[rq.mask] // 2)
    assert np.all(rq.face[~rq.mask] == -1)


def test_attribute_interpolation_is_perspective_correct() -> None:
    v, f = grid(4, 4)
    v = v * 30.0
    v[:, 2] = 100.0 + 0.8 * v[:, 0]  # strongly tilted: affine interpolation would be off
    v = v.astype(np.float32)
    attrs = np.concatenate([v, 2.0 * v[:, :1] - v[:, 1:2] + 7.0], 1)  # xyz and a linear map
    out = render_attributes(v, f, CAM, attrs)
    r = rasterize(v, f, CAM)
    assert np.all(np.isnan(out[~r.mask]))
    points = CAM.rays(CAM.pixel_centres()[r.mask]) * r.depth[r.mask][:, None]
    got = out[r.mask]
    np.testing.assert_allclose(got[:, :3], points, atol=2e-3)
    np.testing.assert_allclose(got[:, 3], 2 * points[:, 0] - points[:, 1] + 7, atol=5e-3)
    scalar = interpolate(r, attrs[:, 3], fill=-1.0)
    assert scalar.shape == (48, 64) and np.all(scalar[~r.mask] == -1.0)
    np.testing.assert_allclose(scalar[r.mask], got[:, 3], rtol=1e-6)


def test_backface_culling() -> None:
    v, f = quad(-10.0, 10.0, -10.0, 10.0, 100.0)  # (b - a) x (c - a) = -z: faces us
    assert rasterize(v, f, CAM, cull_backfaces=True).mask.sum() == 400
    assert rasterize(v, f[:, ::-1], CAM, cull_backfaces=True).mask.sum() == 0
    assert rasterize(v, f[:, ::-1], CAM).mask.sum() == 400


def test_bad_input_says_what_was_expected() -> None:
    with pytest.raises(ValueError, match="faces"):
        rasterize(np.zeros((3, 3)), np.array([[0, 1, 5]]), CAM)
    with pytest.raises(ValueError, match="vertices"):
        rasterize(np.zeros((3, 2)), np.array([[0, 1, 2]]), CAM)


def test_depth_agrees_with_embree_ray_casting() -> None:
    pytest.importorskip("embreex")
    from gem3d.eval.bench_render import EmbreePeer, head_mesh

    v, f, _ = head_mesh(cols=15, rows=20)
    cam = Camera(fx=600.0, fy=300.0, cx=63.5, cy=47.5, width=128, height=96)
    r = rasterize(v, f, cam)
    peer = EmbreePeer(cam)
    peer.build(v, r.triangles)
    depth, tri = peer.cast()
    both = r.mask & (tri >= 0)
    assert both.sum() > 0.95 * r.mask.sum() > 2000
    np.testing.assert_allclose(r.depth[both], depth[both], atol=5e-3)
    assert (r.triangle[both] == tri[both]).mean() > 0.99
