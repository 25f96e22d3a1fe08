"""Tests of ray-plane triangulation against projector stripe-boundary planes."""

import dataclasses

import numpy as np
import pytest

from gem3d.tools.capture.rig import default_rig
from gem3d.tools.capture.triangulate import boundary_planes, camera_rays, intersect, triangulate


def _face_points(n: int = 200, seed: int = 0) -> np.ndarray:
    """Random points on a bumpy face-sized surface at 600-800 mm."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-75, 75, n)
    y = rng.uniform(-95, 95, n)
    z = 700 + rng.uniform(-100, 100, n) - 40 * np.exp(-(x**2 + y**2) / 5000)
    return np.column_stack([x, y, z])


def _distorted_rig():
    rig = default_rig()
    camera = dataclasses.replace(rig.camera, k1=-0.2, k2=0.08, p1=5e-4, p2=-3e-4, k3=0.01)
    return dataclasses.replace(rig, camera=camera)


@pytest.mark.parametrize("distorted", [False, True])
def test_recovers_synthetic_points_frame(distorted):
    rig = _distorted_rig() if distorted else default_rig()
    pts = _face_points()
    pixels = rig.camera.project(pts)
    columns = rig.project_to_projector(pts)[:, 0]
    rec = triangulate(rig, pixels, columns)
    assert rec.shape == pts.shape
    assert np.max(np.abs(rec - pts)) < 1e-6


@pytest.mark.parametrize("parity", [0, 1])
def test_recovers_synthetic_points_field(parity):
    rig = _distorted_rig()
    pts = _face_points(seed=parity + 1)
    field = rig.camera_field(parity)
    pixels = field.project(pts)
    assert np.all((pixels[:, 1] > -0.5) & (pixels[:, 1] < 239.5))
    rec = triangulate(rig, pixels, rig.project_to_projector(pts)[:, 0], parity=parity)
    assert np.max(np.abs(rec - pts)) < 1e-6
    # the same point seen in frame coordinates (row 2 r + parity)
    frame_px = pixels * [1, 2] + [0, parity]
    rec_frame = triangulate(rig, frame_px, rig.project_to_projector(pts)[:, 0])
    assert np.max(np.abs(rec_frame - pts)) < 1e-6


def test_boundary_column_plane_contains_projector_column():
    rig = default_rig()
    index = np.arange(rig.window_start, rig.window_start + rig.window_count - 1)
    columns = rig.boundary_column(index)
    planes = boundary_planes(rig, columns)
    assert planes.shape == (len(index), 4)
    assert np.allclose(np.linalg.norm(planes[:, :3], axis=1), 1)
    # the projector centre and points back-projected from each column lie on its plane
    assert np.allclose(planes[:, :3] @ rig.t + planes[:, 3], 0, atol=1e-9)
    for row in (0.0, 383.5, 767.0):
        ray = rig.projector.pixel_rays(np.column_stack([columns, np.full_like(columns, row)]))
        cam = 650 * ray @ rig.R.T + rig.t
        assert np.allclose(np.sum(planes[:, :3] * cam, axis=1) + planes[:, 3], 0, atol=1e-9)


def test_projector_distortion_plane_is_close():
    rig = default_rig()
    projector = dataclasses.replace(rig.projector, k1=0.02)
    rig = dataclasses.replace(rig, projector=projector)
    pts = _face_points(seed=5)
    rec = triangulate(rig, rig.camera.project(pts), rig.project_to_projector(pts)[:, 0])
    # least-squares plane approximation: about 0.1 mm worst case for k1 = 0.02
    assert np.nanmax(np.abs(rec - pts)) < 0.2


def test_near_parallel_and_behind_give_nan():
    rig = default_rig()
    plane = boundary_planes(rig, np.array([511.5]))[0]
    normal = plane[:3]
    # a ray lying (almost) in the plane through the camera centre: direction orthogonal to normal
    in_plane = np.cross(normal, [0.0, 1.0, 0.0])
    in_plane /= np.linalg.norm(in_plane)
    nearly = in_plane + 1e-5 * normal
    good = np.array([0.0, 0.0, 1.0])
    out = intersect(np.stack([in_plane, nearly, good, -good]), np.tile(plane, (4, 1)))
    assert np.all(np.isnan(out[:2]))
    assert np.all(np.isfinite(out[2])) and out[2, 2] == pytest.approx(700.0)
    assert np.all(np.isnan(out[3]))  # behind the camera
    # the threshold is configurable
    assert np.all(np.isfinite(intersect(nearly, plane, min_sin=1e-6)))


def test_intersect_broadcasts_and_camera_rays():
    rig = default_rig()
    rays = camera_rays(rig.camera, np.array([[319.5, 239.5], [100.0, 50.0]]))
    assert np.allclose(rays[0], [0, 0, 1])
    planes = boundary_planes(rig, np.array([511.5]))
    out = intersect(rays, planes)  # (2, 3) rays against (1, 4) plane
    assert out.shape == (2, 3) and np.allclose(out[0], [0, 0, 700])
