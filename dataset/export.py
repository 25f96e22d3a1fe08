"""Exporting what users look at: meshes as PLY/OBJ (through pymeshlab), images as PNG."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image

from .atomic import atomic_path

MESH_FORMATS = (".ply", ".obj")


def write_mesh(
    path: str | os.PathLike, V: np.ndarray, F: np.ndarray, *, overwrite: bool = True
) -> Path:
    """Write a mesh (V (n, 3) vertices, F (m, 3|4) faces) as PLY or OBJ by the file's suffix.

    OBJ keeps quads as polygons; PLY gets each quad as two triangles (meshlab's PLY writer).
    """
    import pymeshlab  # heavy: loaded only when exporting

    path = Path(path)
    if path.suffix.lower() not in MESH_FORMATS:
        raise ValueError(f"{path}: mesh format must be one of {', '.join(MESH_FORMATS)}")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3 or not np.isfinite(V).all():
        raise ValueError(f"{path}: vertices must be finite, of shape (n, 3), not {V.shape}")
    if (
        F.ndim != 2
        or F.shape[1] not in (3, 4)
        or F.min(initial=0) < 0
        or F.max(initial=0) >= len(V)
    ):
        raise ValueError(f"{path}: faces must be (m, 3|4) indices into the {len(V)} vertices")
    mesh = pymeshlab.Mesh(vertex_matrix=V, face_list_of_indices=[f.astype(np.uint32) for f in F])
    polygonal = {"save_polygonal": True} if path.suffix.lower() == ".obj" else {}
    return _save(mesh, path, overwrite, **polygonal)


def _save(mesh, path: Path, overwrite: bool, **options) -> Path:
    """Save a pymeshlab mesh atomically (meshlab picks the format by the file's suffix)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(mesh)
    with atomic_path(path, overwrite=overwrite) as tmp:
        staged = tmp.with_suffix(path.suffix)
        try:
            ms.save_current_mesh(str(staged), **options)
            os.replace(staged, tmp)
        finally:
            staged.unlink(missing_ok=True)
    return path


def write_points(path: str | os.PathLike, points: np.ndarray, *, overwrite: bool = True) -> Path:
    """Write a point cloud (n, 3) as PLY (through pymeshlab), e.g. a frame's range points."""
    import pymeshlab

    path = Path(path)
    points = np.asarray(points, dtype=np.float64)
    if (
        path.suffix.lower() != ".ply"
        or points.ndim != 2
        or points.shape[1] != 3
        or not np.isfinite(points).all()
    ):
        raise ValueError(f"{path}: expected finite (n, 3) points and a .ply file")
    return _save(pymeshlab.Mesh(vertex_matrix=points), path, overwrite)


def write_png(path: str | os.PathLike, image: np.ndarray, *, overwrite: bool = True) -> Path:
    """Write an (H, W, 3) uint8 image (or (H, W) grey) as PNG."""
    path = Path(path)
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise ValueError(
            f"{path}: expected a uint8 (H, W[, 3]) image, not {image.dtype} {image.shape}"
        )
    with atomic_path(path, overwrite=overwrite) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
    return path
