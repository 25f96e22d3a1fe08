import cv2
import numpy as np

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.register.frame_fit import mesh_laplacian
from gem3d.tools.register.skin_tracking import facing_camera, neighbour_outliers, ring2, track_skin
from gem3d.tools.register.tracking import track_points

K = PinholeIntrinsics(600.0, 300.0, 319.5, 119.5, 640, 240)  # a field: half the rows
DEPTH = 600.0


class Plane:
    """The surface z = DEPTH, everywhere valid."""

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        rays = K.pixel_rays(np.asarray(pixels, np.float64))
        return rays * (DEPTH / rays[:, 2:3])


def grid(n: int = 7, spacing: float = 12.0):
    """A (n x n) quad grid of vertices on the plane, centred on the optical axis."""
    xs = (np.arange(n) - (n - 1) / 2) * spacing
    x, y = np.meshgrid(xs, xs)
    vertices = np.column_stack([x.ravel(), y.ravel(), np.full(n * n, DEPTH)])
    i = np.arange(n * n).reshape(n, n)
    quads = np.column_stack(
        [i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()]
    )
    return vertices, quads


def textures(shifts: np.ndarray, seed: int = 0) -> list[np.ndarray]:
    """A smooth random pattern moved by `shifts` (T, 2) field pixels, RGB uint8."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (240, 640)).astype(np.float32), (0, 0), 2.0)
    base = cv2.normalize(base, None, 20, 235, cv2.NORM_MINMAX)
    out = []
    for dx, dy in shifts:
        moved = cv2.warpAffine(base, np.float32([[1, 0, dx], [0, 1, dy]]), (640, 240))
        out.append(np.repeat(moved.astype(np.uint8)[..., None], 3, axis=2))
    return out


def test_facing_camera_keeps_vertices_whose_normal_faces_the_eye():
    vertices = np.array([[0.0, 0.0, 600.0], [0.0, 0.0, 600.0], [0.0, 0.0, 600.0]])
    normals = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert facing_camera(vertices, normals, 0.3).tolist() == [True, False, False]


def test_neighbour_outliers_flag_only_the_track_that_disagrees():
    vertices, quads = grid()
    neighbours = ring2(mesh_laplacian(len(vertices), quads))
    motion = np.tile([2.0, 1.0], (len(vertices), 1)) + 0.1 * np.arange(len(vertices))[:, None] / 49
    motion[24] += (6.0, -4.0)  # caught on something else
    motion[3] = np.nan  # untracked: never flagged
    bad = neighbour_outliers(motion, neighbours, max_px=3.0, min_count=3)
    assert np.flatnonzero(bad).tolist() == [24]


def test_skin_points_follow_the_texture_onto_the_surface():
    vertices, quads = grid()
    shifts = np.array([[0.0, 0.0], [1.5, 0.5], [3.0, 1.0], [4.5, 1.5], [6.0, 2.0]])
    normals = np.tile([0.0, 0.0, -1.0], (len(vertices), 1))
    skip = np.zeros(len(vertices), bool)
    skip[[0, 10]] = True  # e.g. the feature points, tracked on their own
    surfaces = [Plane()] * len(shifts)
    images = textures(shifts)
    targets, sights = track_skin(
        lambda p: track_points(images, p)[0], surfaces, K, vertices, normals, 0,
        mesh_laplacian(len(vertices), quads), skip,
    )  # fmt: skip
    assert np.isnan(sights).all()  # no vertex is `sighted`
    assert targets.shape == (len(shifts), len(vertices), 3)
    assert np.isnan(targets[:, skip]).all()
    expected = np.stack([Plane().point_at(K.project(vertices) + s) for s in shifts])
    ok = np.isfinite(targets).all(axis=2)
    assert ok[:, ~skip].mean() > 0.95
    error = np.linalg.norm(targets - expected, axis=2)[ok]
    # 0.1 field px is 0.1 mm across and 0.2 mm down at 600 mm
    assert np.median(error) < 0.1 and error.max() < 0.5
    assert np.allclose(targets[0][~skip], vertices[~skip], atol=1e-6)


class PlaneWithHole(Plane):
    """The plane with no surface left of x = 0 (the stripes lost there)."""

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        points = super().point_at(pixels)
        points[points[:, 0] < 0] = np.nan
        return points


def _shifted_skin(surfaces, shift, sighted=True):
    vertices, quads = grid()
    normals = np.tile([0.0, 0.0, -1.0], (len(vertices), 1))
    skip = np.zeros(len(vertices), bool)
    tracks = track_skin(
        lambda p: np.stack([p, p + shift]), surfaces, K, vertices, normals, 0,
        mesh_laplacian(len(vertices), quads), skip, sighted=np.full(len(vertices), sighted),
    )  # fmt: skip
    return vertices, tracks


def test_skin_where_the_surface_has_a_hole_keeps_its_line_of_sight():
    """The grid's left half has no surface: its skin is still tracked (LK moves it 6 px
    right), as the line through the pixel it moved to; the right half is lifted as before."""
    shift = np.array([6.0, 2.0])
    vertices, (targets, sights) = _shifted_skin([PlaneWithHole()] * 2, shift)
    left = vertices[:, 0] < 0
    moved = Plane().point_at(K.project(vertices) + shift)  # where the skin went, on the plane
    assert np.isnan(targets[:, left]).all() and np.isnan(sights[:, ~left]).all()
    np.testing.assert_allclose(targets[1, ~left], moved[~left], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(sights[1, left], axis=1), 1.0)
    rays = moved[left] / np.linalg.norm(moved[left], axis=1, keepdims=True)
    np.testing.assert_allclose(sights[1, left], rays, atol=1e-9)


def test_skin_seen_at_the_reference_that_leaves_the_surface_keeps_its_line_of_sight():
    """The left half is on the surface at the reference and in a hole a frame later (stripes
    a fast motion left undecoded): there the line through the pixel it moved to, no point;
    the right half is lifted; skin not `sighted` gets no line."""
    shift = np.array([6.0, 2.0])
    vertices, (targets, sights) = _shifted_skin([Plane(), PlaneWithHole()], shift)
    left = vertices[:, 0] < 0
    moved = Plane().point_at(K.project(vertices) + shift)
    rays = moved[left] / np.linalg.norm(moved[left], axis=1, keepdims=True)
    np.testing.assert_allclose(sights[1, left], rays, atol=1e-9)
    assert np.isnan(sights[0]).all() and np.isnan(sights[1, ~left]).all()
    assert np.isnan(targets[1, left]).all() and np.isfinite(targets[:, ~left]).all()
    vertices, (targets, sights) = _shifted_skin([Plane(), PlaneWithHole()], shift, sighted=False)
    assert np.isnan(sights).all() and np.isnan(targets[1, left]).all()


def test_skin_the_surface_missed_is_not_the_neighbour_that_rejects_the_rest():
    """The left half has no surface at the reference and its tracks go wild (20 px), the right
    half's move 2 px: tracked as sighted, the wild ones do not get the right half's tracks
    rejected (they are judged among the surface's own skin alone)."""
    vertices, quads = grid()
    normals = np.tile([0.0, 0.0, -1.0], (len(vertices), 1))
    left = vertices[:, 0] < 0
    start = K.project(vertices)

    def track(p):
        moved = p + [2.0, 0.0]
        wild = np.isin(np.round(p[:, 0], 6), np.round(start[left, 0], 6))
        moved[wild] += [18.0, 9.0]
        return np.stack([p, moved])

    skip = np.zeros(len(vertices), bool)
    adjacency = mesh_laplacian(len(vertices), quads)
    alone, _ = track_skin(track, [PlaneWithHole()] * 2, K, vertices, normals, 0, adjacency, skip)
    both, sights = track_skin(
        track, [PlaneWithHole()] * 2, K, vertices, normals, 0, adjacency, skip,
        sighted=np.ones(len(vertices), bool),
    )  # fmt: skip
    np.testing.assert_array_equal(both[:, ~left], alone[:, ~left])
    assert np.isfinite(both[1, ~left]).all(axis=1).sum() >= 0.9 * (~left).sum()
