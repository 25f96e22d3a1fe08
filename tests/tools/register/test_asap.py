"""As-similar-as-possible fitting: closed-form cases (similarities cost nothing, a strip laid on
a cylinder keeps its lengths along it)."""

import numpy as np
from scipy.spatial.transform import Rotation

from gem3d.tools.register.asap import AsapFit, AsapParams


def grid(nx: int, ny: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat quad grid in the plane z = 0, centred on the origin: vertices, quads."""
    x, y = np.meshgrid((np.arange(nx) - (nx - 1) / 2) * step, (np.arange(ny) - (ny - 1) / 2) * step)
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    k = np.arange(nx * ny).reshape(ny, nx)
    quads = np.column_stack(
        [k[:-1, :-1].ravel(), k[:-1, 1:].ravel(), k[1:, 1:].ravel(), k[1:, :-1].ravel()]
    )
    return vertices, quads


def no_surface(x: np.ndarray):
    return np.full(x.shape, np.nan), np.full(x.shape, np.nan)


def test_the_local_step_recovers_a_similarity():
    rest, quads = grid(5, 4, 10.0)
    rest[:, 2] = 0.01 * rest[:, 0] ** 2  # curved, so every vertex's frame is determined
    R = Rotation.from_rotvec([0.2, -0.4, 0.3]).as_matrix()
    moved = 1.3 * rest @ R.T + [5.0, -2.0, 300.0]
    rotations = AsapFit(quads, len(rest)).rotations(rest, moved)
    np.testing.assert_allclose(rotations, np.broadcast_to(1.3 * R, rotations.shape), atol=1e-9)


def test_handles_moved_by_a_similarity_move_the_whole_mesh_with_them():
    rest, quads = grid(6, 5, 8.0)
    rest[:, 2] = 0.02 * rest[:, 1] ** 2
    R = Rotation.from_rotvec([0.1, 0.3, -0.2]).as_matrix()
    moved = 0.9 * rest @ R.T + [1.0, 2.0, 3.0]
    handles = np.full(rest.shape, np.nan)
    corners = [0, 5, 24, 29]
    handles[corners] = moved[corners]
    out = AsapFit(quads, len(rest))(
        rest, handles, np.full(len(rest), 10.0), no_surface, AsapParams(iterations=100)
    )
    np.testing.assert_allclose(out, moved, atol=1e-3)


def test_a_strip_laid_on_a_cylinder_keeps_its_proportions_along_it():
    """A flat strip, its middle column held, drawn onto a cylinder of radius 50 mm around the
    y axis: it wraps with its columns evenly spaced along the arc, as on the strip (dropping
    the vertices straight onto the cylinder crowds them toward the edges)."""
    radius = 50.0
    rest, quads = grid(13, 3, 6.0)  # 72 mm wide: +-0.72 rad around the cylinder
    middle = np.flatnonzero(np.isclose(rest[:, 0], 0.0))
    handles = np.full(rest.shape, np.nan)
    handles[middle] = rest[middle]

    def cylinder(x: np.ndarray):
        axis = np.column_stack([x[:, 0], np.zeros(len(x)), x[:, 2] + radius])
        normals = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        return normals * radius - [0.0, 0.0, radius] + [0.0, 1.0, 0.0] * x[:, 1:2], normals

    def arc_steps(x: np.ndarray) -> np.ndarray:
        row = x[np.isclose(rest[:, 1], 0.0)]  # the middle row, left to right
        return np.diff(np.arctan2(row[:, 0], row[:, 2] + radius))

    out = AsapFit(quads, len(rest))(
        rest, handles, np.full(len(rest), 10.0), cylinder, AsapParams(iterations=100)
    )
    assert np.abs(np.hypot(out[:, 0], out[:, 2] + radius) - radius).max() < 0.2  # on it
    steps, dropped = arc_steps(out), arc_steps(cylinder(rest)[0])
    assert steps.std() / steps.mean() < 0.04
    assert dropped.std() / dropped.mean() > 0.1


def test_a_handle_with_a_weight_matrix_pulls_only_along_its_directions():
    """A flat grid, two corners held, a third corner's handle 6 mm away along x and y but
    weighted along y only (w e_y e_y^T): it moves toward y alone, as far as a scalar handle
    pulled along y alone moves it; along x it keeps the rest position."""
    rest, quads = grid(4, 4, 10.0)
    fit = AsapFit(quads, len(rest))
    held, pulled = [0, 3], 15
    handles = np.full(rest.shape, np.nan)
    handles[held] = rest[held]
    scalar = np.full(len(rest), 10.0)
    matrices = scalar[:, None, None] * np.eye(3)
    matrices[pulled] = 10.0 * np.diag([0.0, 1.0, 0.0])
    params = AsapParams(iterations=30)
    diagonal = handles.copy()
    diagonal[pulled] = rest[pulled] + [6.0, 6.0, 0.0]
    along_y = handles.copy()
    along_y[pulled] = rest[pulled] + [0.0, 6.0, 0.0]
    out = fit(rest, diagonal, matrices, no_surface, params)
    reference = fit(rest, along_y, scalar, no_surface, params)
    np.testing.assert_allclose(out, reference, atol=1e-4)  # the solver's tolerance
    assert out[pulled, 1] - rest[pulled, 1] > 1.0
    np.testing.assert_allclose(
        fit(rest, handles, np.tile(10.0 * np.eye(3), (len(rest), 1, 1)), no_surface, params),
        fit(rest, handles, scalar, no_surface, params),
    )  # a weight matrix w I is the scalar weight w
