"""An analytic, non-symmetric surface the ICP tests match skin on (closed-form cases)."""

import numpy as np


class Bowl:
    """z = f(x, y), an asymmetric bowl 700 mm in front of the camera, matched along rays."""

    along_rays = True

    @staticmethod
    def height(x, y):
        return 700 + x**2 / 150 + y**2 / 300 + x * y / 500 + x**3 / 2e4

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        d = points / points[:, 2:]  # the ray through each point, z = 1
        z = points[:, 2].copy()
        with np.errstate(over="ignore", invalid="ignore"):  # rays that miss the bowl
            for _ in range(50):  # fixed point z = f(z d_x, z d_y) along the ray
                z = self.height(z * d[:, 0], z * d[:, 1])
        out = z[:, None] * d
        out[np.hypot(out[:, 0], out[:, 1]) > 80] = np.nan  # the scanner saw this much
        return out

    def normals(self, points: np.ndarray) -> np.ndarray:
        x, y = points[:, 0], points[:, 1]
        fx = 2 * x / 150 + y / 500 + 3 * x**2 / 2e4
        fy = 2 * y / 300 + x / 500
        n = np.column_stack([-fx, -fy, np.ones_like(x)])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def skin_on_bowl(rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """`n` points (n, 3) of the bowl within 50 mm of its axis in x and y."""
    xy = rng.uniform(-50, 50, (n, 2))
    return np.column_stack([xy, Bowl.height(xy[:, 0], xy[:, 1])])
