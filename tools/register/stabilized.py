"""Texture images seen from the reference frame's pose: the head's rigid motion undone.

A window tracked from image to image (Lucas-Kanade, optical flow) moves as one piece, but a
turning head moves each skin point by its depth: the nose tip further than the cheeks beside
it, a forehead's side less than its middle. The window's track lags the point, and frame
after frame the lag adds up (a 13 degree turn: 2 px on the forehead, in development quick
seed 1's S04_surprise, where the skin hardly moved). With every frame warped back
by the head's rigid motion, measured before the skin is tracked, the images differ only by
the skin's own motion, and a still point's track stays still.

The warp lifts every third pixel of the reference frame onto its range surface, moves that
point with the head and projects it into the later frame, and interpolates between; off the
surface it takes the nearest lifted pixel's displacement.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from gem3d.tools.capture.rig import PinholeIntrinsics

from .params import Surface

FIELD_ROW = 0.25  # texture row r sits at field-0 y = r + 0.25 (see `tracking`)
STRIDE = 3  # every STRIDE-th pixel of the reference lifted onto its surface


@dataclass(frozen=True)
class Stabilizer:
    """Every `STRIDE`-th pixel of the reference frame's texture lifted onto its range
    surface: `points` (h, w, 3), camera frame, each its own or, off the surface, its nearest
    lifted pixel's, which was lifted from the field-0 pixel `lifted_from` (h, w, 2) (the pixel
    itself on the surface); `shape` (H, W) is the texture's."""

    points: np.ndarray
    lifted_from: np.ndarray
    shape: tuple[int, int]
    intrinsics: PinholeIntrinsics

    @classmethod
    def at_reference(
        cls, surface: Surface, intrinsics: PinholeIntrinsics, shape: tuple[int, int]
    ) -> Stabilizer | None:
        """The stabilizer of a reference frame's `surface`, for texture images of `shape`
        (H, W); None where no pixel lies on it. Only every `STRIDE`-th pixel is lifted, and
        the displacements interpolated between: the surface is smooth, and lifting (and
        projecting, every frame) is most of the cost."""
        rows, cols = np.mgrid[0 : shape[0] : STRIDE, 0 : shape[1] : STRIDE].astype(np.float64)
        pixels = np.stack([cols, rows + FIELD_ROW], axis=2)
        points = surface.point_at(pixels.reshape(-1, 2)).reshape(*rows.shape, 3)
        off = ~np.isfinite(points).all(axis=2)
        if off.all():
            return None
        near = ndimage.distance_transform_edt(off, return_distances=False, return_indices=True)
        return cls(points[near[0], near[1]], pixels[near[0], near[1]], shape, intrinsics)

    def displacement(self, motion: np.ndarray) -> np.ndarray:
        """Where each lifted pixel's skin is seen after the head's rigid `motion` (4, 4) since
        the reference, as field-0 pixel offsets (h, w, 2) from the pixel."""
        moved = self.points @ motion[:3, :3].T + motion[:3, 3]
        seen = self.intrinsics.project(moved.reshape(-1, 3)).reshape(self.lifted_from.shape)
        return (seen - self.lifted_from).astype(np.float32)

    def image(self, texture: np.ndarray, shift: np.ndarray) -> np.ndarray:
        """A later frame's `texture` (H, W, 3) as seen from the reference pose, `shift` its
        `displacement`."""
        rows, cols = np.mgrid[0 : self.shape[0], 0 : self.shape[1]].astype(np.float32)
        full = cv2.remap(
            shift, cols / STRIDE, rows / STRIDE, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        map_x, map_y = cols + full[..., 0], rows + full[..., 1]
        return cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    @staticmethod
    def to_frame(pixels: np.ndarray, shift: np.ndarray | None) -> np.ndarray:
        """Pixels (m, 2) of a stabilized image, NaN rows kept, in the frame's own image, `shift`
        its `displacement` (None: the frame's motion is unknown, every row NaN)."""
        out = np.full(pixels.shape, np.nan)
        ok = np.isfinite(pixels).all(axis=1)
        if shift is None or not ok.any():
            return out
        at = [(pixels[ok, 1] - FIELD_ROW) / STRIDE, pixels[ok, 0] / STRIDE]
        for k in range(2):
            moved = ndimage.map_coordinates(shift[..., k], at, order=1, mode="nearest")
            out[ok, k] = pixels[ok, k] + moved
        return out


#: `track(images, pixels)`: pixels (m, 2) of the first image followed through the rest
#: (len(images), m, 2), NaN where lost
ImageTracker = Callable[[list[np.ndarray | None], np.ndarray], np.ndarray]


@dataclass(frozen=True)
class StabilizedVideo:
    """A video's texture images seen from its first frame's pose, and each frame's
    `Stabilizer.displacement` that carries tracks back (None for both where the frame has no
    texture or its motion is unknown)."""

    images: list[np.ndarray | None]
    shifts: list[np.ndarray | None]

    @classmethod
    def of(
        cls, textures: list[np.ndarray | None], stabilizer: Stabilizer, motion: np.ndarray
    ) -> StabilizedVideo:
        """`textures` stabilized by each frame's rigid `motion` (T, 4, 4) since the first
        (NaN where unknown: a frame the fit skips, whose image left unwarped would jump by
        the head's whole motion in the tracker's chain)."""
        usable = [
            x is not None and np.isfinite(m).all() for x, m in zip(textures, motion, strict=True)
        ]
        shifts = [
            stabilizer.displacement(m) if u else None for m, u in zip(motion, usable, strict=True)
        ]
        images = [
            stabilizer.image(x, d) if u else None
            for x, d, u in zip(textures, shifts, usable, strict=True)
        ]
        return cls(images, shifts)

    def of_others(
        self, textures: list[np.ndarray | None], stabilizer: Stabilizer
    ) -> StabilizedVideo:
        """Other images of the same frames, `textures` (None where these are), stabilized by
        the same displacements."""
        images = [
            None if d is None else stabilizer.image(x, d)
            for x, d in zip(textures, self.shifts, strict=True)
        ]
        return StabilizedVideo(images, self.shifts)

    def track(self, track: ImageTracker, pixels: np.ndarray) -> np.ndarray:
        """`track` run on the stabilized images, its tracks carried back into each frame's
        own image."""
        tracks = track(self.images, pixels)
        return np.stack(
            [Stabilizer.to_frame(p, d) for p, d in zip(tracks, self.shifts, strict=True)]
        )
