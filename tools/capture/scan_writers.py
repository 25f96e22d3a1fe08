"""Writing a scan folder's files: meshes (through pymeshlab), images, JSON, landmarks, the
first frame's annotation and the simulator's ground truth, each atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.atomic import atomic_path

from .scans import MESH_SUFFIXES


def write_scan_mesh(path: Path, V: np.ndarray, F: np.ndarray) -> Path:
    """Write a mesh (V (n, 3), F (m, 3|4)) through pymeshlab, format by suffix (.ply binary,
    .obj, .wrl), atomically."""
    import pymeshlab

    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{path}: a scan must be one of {', '.join(MESH_SUFFIXES)}")
    F = np.asarray(F)
    V = np.asarray(V, np.float64)
    if F.shape[1] == 3:
        mesh = pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32))
    else:
        faces = [np.asarray(f, np.uint32) for f in F]
        mesh = pymeshlab.Mesh(vertex_matrix=V, face_list_of_indices=faces)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(mesh)
    options: dict[str, Any] = {}
    if path.suffix.lower() == ".ply":
        options = {"binary": True, "save_vertex_color": False}
    with atomic_path(path, overwrite=True) as tmp:
        staged = tmp.with_suffix(path.suffix)
        try:
            ms.save_current_mesh(os.fspath(staged), **options)
            os.replace(staged, tmp)
        finally:
            staged.unlink(missing_ok=True)
    return path


def write_image(path: Path, image: np.ndarray) -> Path:
    """A frame's image (H, W, 3) uint8, by suffix (PNG fast-compressed), atomically."""
    from PIL import Image

    path = Path(path)
    options = {"compress_level": 1} if path.suffix.lower() == ".png" else {}
    with atomic_path(path, overwrite=True) as tmp:
        Image.fromarray(np.asarray(image, np.uint8)).save(
            tmp, format=Image.registered_extensions()[path.suffix.lower()], **options
        )
    return path


def write_json(path: Path, data: dict[str, Any]) -> Path:
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(data, indent=1) + "\n", "utf-8")
    return Path(path)


def write_landmarks(path: Path, names: tuple[str, ...], points: np.ndarray) -> Path:
    """A frame's landmark file (the format in the module docstring)."""
    lines = ["# gem3d landmarks: name x y z (mm, the scan's coordinates); nan where not found"]
    lines += [f"{n} {p[0]:.3f} {p[1]:.3f} {p[2]:.3f}" for n, p in zip(names, points, strict=True)]
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text("\n".join(lines) + "\n", "utf-8")
    return Path(path)


def write_annotation(
    path: Path, names: tuple[str, ...], points: np.ndarray, frame: int, source: str
) -> Path:
    pts = {
        n: [round(float(x), 3), round(float(y), 3)] for n, (x, y) in zip(names, points, strict=True)
    }
    return write_json(path, {"frame": int(frame), "source": source, "points": pts})


def write_truth(path: Path, truth: dict[str, np.ndarray]) -> Path:
    with atomic_path(path, overwrite=True) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **{k: np.asarray(v) for k, v in truth.items()})
    return Path(path)
