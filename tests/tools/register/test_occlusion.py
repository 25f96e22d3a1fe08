"""Vertices hidden behind another part of the mesh get no surface point along their rays."""

import numpy as np

from gem3d.tools.register.frame_fit import mesh_laplacian, tangent_planes
from gem3d.tools.register.occlusion import hidden, near_vertices

LOWER_Z, UPPER_Z = 600.0, 590.0  # a lip and, 10 mm nearer the camera, the lip over it


def strip(top: float, z: float, start: int) -> tuple[np.ndarray, np.ndarray]:
    """A 5 x 3 grid of vertices 4 mm apart at depth z, its top row at height `top` (camera
    y, here up), and its quads (numbered from `start`), facing the camera."""
    x, y = np.meshgrid(np.arange(-8.0, 9.0, 4.0), top - np.arange(0.0, 9.0, 4.0))
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])
    quads = [
        [r * 5 + c, r * 5 + c + 1, (r + 1) * 5 + c + 1, (r + 1) * 5 + c]
        for r in range(2)
        for c in range(4)
    ]
    return vertices, np.asarray(quads) + start


class TwoLips:
    """The upper strip's rectangle in front, the lower one's behind, met along camera rays."""

    along_rays = True

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        out = np.full(points.shape, np.nan)
        for z, (y0, y1) in ((UPPER_Z, (-5.0, 6.0)), (LOWER_Z, (-9.0, 1.0))):
            hit = points * (z / points[:, 2:])
            inside = (np.abs(hit[:, 0]) <= 8.5) & (hit[:, 1] >= y0) & (hit[:, 1] <= y1)
            take = inside & np.isnan(out).any(axis=1)
            out[take] = hit[take]
        return out


def two_lips() -> tuple[np.ndarray, np.ndarray]:
    lower, lower_quads = strip(0.0, LOWER_Z, 0)
    upper, upper_quads = strip(5.0, UPPER_Z, 15)
    return np.concatenate([lower, upper]), np.concatenate([lower_quads, upper_quads])


def test_a_lip_behind_the_other_is_hidden_where_its_rays_meet_the_other():
    vertices, quads = two_lips()
    near = near_vertices(mesh_laplacian(len(vertices), quads))
    feet = TwoLips().project_onto(vertices)
    assert np.isfinite(feet).all()
    behind = hidden(vertices, feet, near, margin_mm=1.0)
    lower_rows = np.repeat([0.0, -4.0, -8.0], 5)
    # the lower strip's top two rows lie behind the upper one; its bottom row is seen
    np.testing.assert_array_equal(behind[:15], lower_rows > -5.0)
    assert not behind[15:].any()


def test_skin_off_its_own_surface_is_not_hidden():
    """A mesh 5 mm behind its own surface (a frame's first guess): each point is its own."""
    vertices, quads = strip(0.0, LOWER_Z + 5.0, 0)
    near = near_vertices(mesh_laplacian(len(vertices), quads))
    feet = vertices * (LOWER_Z / vertices[:, 2:])
    assert not hidden(vertices, feet, near, margin_mm=1.0).any()
    nowhere = np.full_like(vertices, np.nan)
    assert not hidden(vertices, nowhere, near, margin_mm=1.0).any()


def test_a_point_nearest_a_neighbour_within_two_rings_is_the_vertexs_own_skin():
    """Skin slid 4 mm sideways and 5 mm forward: each point lies nearer to the next vertex
    along than to its own, but that one is its neighbour, so none is hidden; counted as
    another part's (no rings), every one would be."""
    vertices, quads = strip(0.0, LOWER_Z, 0)
    feet = vertices + [4.0, 0.0, -5.0]
    near = near_vertices(mesh_laplacian(len(vertices), quads))
    assert not hidden(vertices, feet, near, margin_mm=1.0).any()
    no_rings = np.eye(len(vertices), dtype=bool)
    slid_onto_a_vertex = vertices[:, 0] < 8.0  # the last column's points pass the strip's end
    np.testing.assert_array_equal(
        hidden(vertices, feet, no_rings, margin_mm=1.0), slid_onto_a_vertex
    )


def test_rings_cover_every_vertex_even_one_no_face_uses():
    vertices, quads = strip(0.0, LOWER_Z, 0)
    near = near_vertices(mesh_laplacian(len(vertices) + 1, quads))
    assert near.shape == (16, 16)
    assert near[7, [1, 2, 3, 6, 8, 11, 12, 13, 5, 9]].all() and not near[7, 0]
    assert near[15, 15] and near.diagonal().all() and not near[15, :15].any()
    extra = np.vstack([vertices, [[0.0, 20.0, LOWER_Z]]])
    feet, _ = tangent_planes(TwoLips(), quads, 0.3, hidden_mm=1.0)(extra)
    assert feet.shape == extra.shape


def test_the_fits_tangent_planes_skip_hidden_vertices_only_when_asked():
    vertices, quads = two_lips()
    feet, _ = tangent_planes(TwoLips(), quads, 0.3, hidden_mm=1.0)(vertices)
    assert np.isnan(feet[:10]).all() and np.isfinite(feet[10:]).all()
    feet, _ = tangent_planes(TwoLips(), quads, 0.3)(vertices)
    assert np.isfinite(feet).all()
