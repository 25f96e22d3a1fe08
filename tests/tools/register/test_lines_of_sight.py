"""A feature point's pull across its line of sight, and a share of it along."""

import numpy as np

from gem3d.tools.register.lines_of_sight import sight_pull


def test_a_sight_pull_holds_across_the_line_of_sight_and_a_share_along_it():
    points = np.array([[10.0, -20.0, 700.0], [0.0, 0.0, 650.0]])
    sight = points / np.linalg.norm(points, axis=1, keepdims=True)
    across = np.cross(sight, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(sight_pull(points, 1.0), np.broadcast_to(np.eye(3), (2, 3, 3)))
    for share in (0.0, 0.3):
        W = sight_pull(points, share)
        np.testing.assert_allclose(np.einsum("nab,nb->na", W, sight), share * sight, atol=1e-12)
        np.testing.assert_allclose(np.einsum("nab,nb->na", W, across), across, atol=1e-12)
