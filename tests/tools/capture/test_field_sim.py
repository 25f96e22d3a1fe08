"""Tests of the structured-light capture simulator (gem3d.tools.capture.field_sim)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from gem3d.eval.capture_scores import visible_boundaries
from gem3d.tools.capture.field_sim import (
    CaptureParams,
    field_times,
    simulate_fields,
    simulate_video,
    srgb_to_linear,
)
from gem3d.tools.capture.rig import default_rig
from gem3d.tools.face.render import Camera, interpolate, rasterize
from gem3d.tools.face.render import triangulate as split_quads
from gem3d.tools.synth import surfaces

RIG = default_rig()
CLEAN = CaptureParams().noiseless()
LIN = (np.arange(256) / 255.0) ** (1.0 / CaptureParams().gamma)  # decode the camera gamma


def _static(surface: surfaces.Surface) -> tuple[np.ndarray, np.ndarray]:
    return surface.vertices, surface.vertices


@pytest.fixture(scope="module")
def plane():
    return surfaces.plane(200.0, 160.0, center=(0.0, 0.0, 700.0))


def test_fields_shape_and_determinism(plane) -> None:
    albedo = surfaces.checker_albedo(plane.uv)
    a = simulate_fields(RIG, _static(plane), plane.faces, albedo, seed=3)
    b = simulate_fields(RIG, _static(plane), plane.faces, albedo, seed=3)
    c = simulate_fields(RIG, _static(plane), plane.faces, albedo, seed=4)
    assert a.shape == (2, 240, 640, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    g1, g2 = np.random.default_rng(9), np.random.default_rng(9)
    v1 = [simulate_fields(RIG, _static(plane), plane.faces, seed=g1) for _ in range(2)]
    v2 = [simulate_fields(RIG, _static(plane), plane.faces, seed=g2) for _ in range(2)]
    assert np.array_equal(v1[1], v2[1]) and not np.array_equal(v1[0], v1[1])


def test_pattern_alternates_with_frame_index(plane) -> None:
    f0 = simulate_fields(RIG, _static(plane), plane.faces, frame_index=0, params=CLEAN)
    f1 = simulate_fields(RIG, _static(plane), plane.faces, frame_index=1, params=CLEAN)
    f2 = simulate_fields(RIG, _static(plane), plane.faces, frame_index=2, params=CLEAN)
    assert np.array_equal(f0, f2)
    assert not np.array_equal(f0, f1)


def test_pattern_plus_complement_is_white_lit_albedo(plane) -> None:
    albedo = surfaces.checker_albedo(plane.uv, cells=5)
    fields, truth = simulate_fields(RIG, _static(plane), plane.faces, albedo, params=CLEAN,
                                    return_truth=True)  # fmt: skip
    intr = RIG.camera_field(0)
    cam = Camera(intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height)
    alb = interpolate(rasterize(plane.vertices, plane.faces, cam), albedo, fill=0.0)
    lit = truth.fields[0].lit & truth.fields[1].lit
    inner = lit.copy()
    for axis in (0, 1):  # away from the cells' edges (camera blur) and the plane's rim
        for shift in (-2, 2):
            inner &= np.roll(lit, shift, axis)
    edge = np.zeros_like(inner)
    for axis in (0, 1):
        step = np.any(np.abs(np.diff(alb, axis=axis)) > 0.01, axis=-1)
        pad = [(0, 1) if a == axis else (0, 0) for a in range(2)]
        edge |= np.pad(step, pad)
    for shift in (-2, -1, 1, 2):
        edge |= np.roll(edge, shift, 0) | np.roll(edge, shift, 1)
    inner &= ~edge
    safe = np.where(alb > 0, alb, 1.0)
    white = (LIN[fields[0]] + LIN[fields[1]]) / safe
    single = LIN[fields[0]] / safe
    assert inner.sum() > 10_000
    both = inner[:, 1:] & inner[:, :-1]
    for c in range(3):
        ratio = white[..., c][inner]
        # only the smooth falloff of the light (cosine, distance) is left
        assert np.std(ratio) / np.mean(ratio) < 0.1
        step = np.abs(np.diff(white[..., c], axis=1))[both] / np.mean(ratio)
        assert np.percentile(step, 99) < 0.02  # no stripes in the sum (8-bit steps only)
        one = np.abs(np.diff(single[..., c], axis=1))[both] / np.mean(single[..., c][inner])
        assert np.percentile(one, 99) > 0.3  # a single field is all stripes
    # the albedo's light/dark cells differ by ~1.7x in every channel of the sum
    light, dark = np.asarray((0.75, 0.55, 0.45)), np.asarray((0.45, 0.30, 0.25))
    raw = LIN[fields[0]] + LIN[fields[1]]
    is_light = np.all(np.abs(alb - light) < 1e-3, axis=-1) & inner
    is_dark = np.all(np.abs(alb - dark) < 1e-3, axis=-1) & inner
    measured = raw[is_light].mean(0) / raw[is_dark].mean(0)
    assert np.allclose(measured, light / dark, rtol=0.05)


def test_no_light_where_nothing_or_not_lit(plane) -> None:
    small = surfaces.plane(60.0, 60.0, center=(0.0, 0.0, 700.0), n=11)
    fields, truth = simulate_fields(RIG, _static(small), small.faces, params=CLEAN,
                                    return_truth=True)  # fmt: skip
    # clear of the camera's blur of the object
    empty = ~binary_dilation(truth.fields[0].surface, np.ones((7, 7), bool))
    assert empty.sum() > 100_000
    assert fields[0][empty].max() == 0 and fields[1][empty].max() == 0
    assert np.all(np.isnan(truth.fields[0].column[empty]))
    assert np.all(np.isnan(truth.fields[0].depth[empty]))
    ambient_off = CaptureParams(ambient=0.0).noiseless()
    # turned away from the projector: seen by the camera, never lit
    away = surfaces.plane(60.0, 60.0, center=(0.0, 0.0, 700.0), yaw_deg=75.0, n=11)
    f_away, t_away = simulate_fields(RIG, _static(away), away.faces, params=ambient_off,
                                     return_truth=True)  # fmt: skip
    seen = t_away.fields[0].surface
    assert seen.sum() > 500 and not t_away.fields[0].lit[seen].any()
    assert f_away[:, seen].max() == 0


def test_shadow_of_an_occluder() -> None:
    back = surfaces.plane(320.0, 240.0, center=(0.0, 0.0, 800.0), n=33)
    blocker = surfaces.plane(40.0, 40.0, center=(0.0, 0.0, 650.0), n=5)
    scene = back + blocker
    fields, truth = simulate_fields(RIG, _static(scene), scene.faces, params=CLEAN,
                                    return_truth=True)  # fmt: skip
    t0 = truth.fields[0]
    on_back = t0.surface & (np.abs(t0.depth - 800.0) < 1.0)
    r, c = np.nonzero(on_back)
    rays = RIG.camera_field(0).pixel_rays(np.stack([c, r], 1).astype(float))
    x = rays * t0.depth[r, c, None]
    # the segment from the point to the projector centre crosses z = 650 inside the blocker?
    s = (650.0 - x[:, 2]) / (RIG.t[2] - x[:, 2])
    y = x + s[:, None] * (RIG.t - x)
    margin = 1.5  # mm: one shadow-map texel either side of the shadow's edge
    deep = 4.0  # mm: clear of the camera's blur of the shadow's edge
    inside = np.all(np.abs(y[:, :2]) < 20.0 - margin, axis=1)
    outside = np.any(np.abs(y[:, :2]) > 20.0 + margin, axis=1)
    assert inside.sum() > 1500  # the shadow is in view, left of the blocker
    assert not t0.lit[r[inside], c[inside]].any()
    assert t0.lit[r[outside], c[outside]].all()
    # in the shadow only the room light: pattern and complement fields agree
    in_deep = np.all(np.abs(y[:, :2]) < 20.0 - deep, axis=1)
    sr, sc = r[in_deep], c[in_deep]
    assert np.all(fields[0][sr, sc] == fields[1][sr, sc]) and fields[0][sr, sc].min() > 0
    lr, lc = r[outside], c[outside]
    contrast = np.abs(LIN[fields[0][lr, lc]] - LIN[fields[1][lr, lc]]).max(axis=-1)
    assert np.median(contrast) > 0.1


def test_truth_column_is_the_projection_of_the_surface() -> None:
    dome = surfaces.bumpy_sheet()
    _, truth = simulate_fields(RIG, _static(dome), dome.faces, params=CLEAN, return_truth=True)
    for parity, t in enumerate(truth.fields):
        r, c = np.nonzero(t.lit)
        pix = np.stack([c, r], 1).astype(float)
        pts = RIG.camera_field(parity).pixel_rays(pix) * t.depth[r, c, None]
        u = RIG.project_to_projector(pts)[:, 0]
        assert np.max(np.abs(u - t.column[r, c])) < 1e-2


def test_motion_between_fields_and_reference_truth() -> None:
    ball = surfaces.sphere(60.0, center=(0.0, 0.0, 700.0), n_lat=25, n_lon=49)
    v1 = ball.vertices + np.array([0.0, 0.0, 5.0])  # 5 mm farther in field 1
    fields, truth = simulate_fields(RIG, (ball.vertices, v1), ball.faces, params=CLEAN,
                                    return_truth=True)  # fmt: skip
    z0, z1, zr = (t.depth[120, 320] for t in (*truth.fields, truth.reference))
    assert z1 - z0 == pytest.approx(5.0, abs=0.05)
    assert zr == pytest.approx((z0 + z1) / 2, abs=0.05)
    assert [t.frame_row_offset for t in truth.fields] == [0, 1]
    assert truth.reference.frame_row_offset == 0.5
    assert truth.fields[1].time == pytest.approx(1 / 60)
    assert field_times(3) == pytest.approx((0.1, 0.1 + 1 / 60))


def test_triangles_quads_and_textures_agree(plane) -> None:
    tris, _ = split_quads(plane.faces)
    a = simulate_fields(RIG, _static(plane), plane.faces, params=CLEAN)
    b = simulate_fields(RIG, _static(plane), tris, params=CLEAN)
    assert np.array_equal(a, b)
    grey = np.full((8, 8, 3), 188, np.uint8)  # sRGB 188 -> linear ~0.5
    c = simulate_fields(RIG, _static(plane), plane.faces, uv=plane.uv, texture=grey,
                        params=CLEAN)  # fmt: skip
    d = simulate_fields(RIG, _static(plane), plane.faces,
                        np.full((len(plane.vertices), 3), float(srgb_to_linear(np.uint8(188)))),
                        params=CLEAN)  # fmt: skip
    assert np.abs(c.astype(int) - d).max() <= 1


def test_visible_boundaries_of_a_plane(plane) -> None:
    _, truth = simulate_fields(RIG, _static(plane), plane.faces, params=CLEAN, return_truth=True)
    vis = visible_boundaries(RIG, truth.reference)
    window = RIG.window()
    assert np.all((vis.index >= window.start) & (vis.index < window.start + window.count - 1))
    per_row = np.bincount(vis.row, minlength=240)
    covered = per_row[per_row > 0]
    # 200 mm across at 700 mm: ~37 stripe boundaries per row, each once
    assert 30 <= np.median(covered) <= 42 and len(covered) > 150
    r = vis.row == int(np.median(vis.row))
    assert np.all(np.diff(vis.index[r]) == 1) and np.all(np.diff(vis.x[r]) > 5)
    # the true column crosses the boundary's column at x
    col = truth.reference.column[vis.row[r][0]]
    x, idx = vis.x[r][0], vis.index[r][0]
    j = int(np.floor(x))
    u = col[j] + (x - j) * (col[j + 1] - col[j])
    assert u == pytest.approx(RIG.boundary_column(idx), abs=1e-6)


def test_video_and_parameters() -> None:
    ball = surfaces.sphere(70.0, n_lat=17, n_lon=33)
    move = surfaces.RigidMotion(velocity=(0.0, 0.0, 60.0))
    frames = list(simulate_video(RIG, lambda t: move.at(ball.vertices, t), ball.faces, 3,
                                 seed=1, return_truth=True))  # fmt: skip
    assert len(frames) == 3 and [t.pattern for _, t in frames] == [0, 1, 0]
    dz = frames[2][1].reference.depth[120, 320] - frames[0][1].reference.depth[120, 320]
    assert dz == pytest.approx(60.0 * 2 / 30, abs=0.05)
    with pytest.raises(ValueError):
        CaptureParams(crosstalk=((1, 0), (0, 1)))
    with pytest.raises(ValueError):
        simulate_fields(RIG, ball.vertices, ball.faces)  # one mesh, not two
    still = (ball.vertices, ball.vertices)  # motion blur of a still mesh changes nothing
    blur = CaptureParams(motion_blur_samples=3).noiseless()
    assert np.array_equal(simulate_fields(RIG, still, ball.faces, params=blur),
                          simulate_fields(RIG, still, ball.faces, params=CLEAN))  # fmt: skip
    noisy = CaptureParams().with_noise_scale(2.0)
    assert noisy.full_well == pytest.approx(CaptureParams().full_well / 4)
