"""The real head scan of the tests (menpo3d's "james", BSD 3-clause: tests/data/menpo3d-james
holds its LICENSE.txt and AUTHORS.txt) laid out as a `landmarks`-layout scans folder.

`james_folder(root)` writes ``root/J001/Happy/0000.obj`` with its landmarks as
``0000.ljson`` (menpo LJSON, as shipped), ``0000.landmarks.txt`` as 68 ``x y z`` lines in
iBUG order or as the 22 named points; `scale` rescales the scan and its landmarks (0.001:
metres) and `permutation` reorders the points (wrong landmarks); `frames` repeats the scan
(a face held still) and `folder` names another folder than Happy (``Neutral``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from gem3d.tools.face.point_triangle import point_triangle_distance

DATA = Path(__file__).parent / "data" / "menpo3d-james"
MESH = DATA / "james.obj"
LJSON = DATA / "james.ljson"
SUBJECT, EXPRESSION_FOLDER, VIDEO = "J001", "Happy", "J001_happiness"


def ibug_points() -> np.ndarray:
    """The scan's 68 iBUG points (68, 3), mm, in iBUG order (read by the LJSON's labels)."""
    from gem3d.tools.capture.landmark_sets import ibug_from_ljson

    return ibug_from_ljson(json.loads(LJSON.read_text("utf-8")))


def write_obj(path: Path, scale: float = 1.0, mesh_scale: float | None = None) -> None:
    """The scan as shipped, its vertices multiplied by `mesh_scale` (default `scale`)."""
    factor = scale if mesh_scale is None else mesh_scale
    lines = []
    for line in MESH.read_text("utf-8").splitlines():
        if line.startswith("v "):
            x, y, z = (float(v) * factor for v in line.split()[1:4])
            line = f"v {x:.9g} {y:.9g} {z:.9g}"
        elif line.startswith("mtllib"):
            continue  # its material names the texture image, not needed here
        lines.append(line)
    path.write_text("\n".join(lines) + "\n", "utf-8")


def james_folder(
    root: Path,
    landmarks: str = "ljson",
    *,
    scale: float = 1.0,
    mesh_scale: float | None = None,
    permutation: np.ndarray | None = None,
    frames: int = 1,
    folder: str = EXPRESSION_FOLDER,
) -> Path:
    """A scans folder of the real scan, `frames` copies of it in SUBJECT/`folder` (returns
    `root`).

    landmarks : "ljson" (the file as shipped; with `scale` or `permutation`, rewritten),
        "ibug68" (68 ``x y z`` lines in iBUG order) or "gem3d22" (the 22 named points by the
        iBUG-68 table)
    scale : factor on the landmarks (and the scan unless `mesh_scale` says otherwise)
    permutation : order of the iBUG points written (a wrong set: shuffled, mirrored)
    """
    from gem3d.tools.capture.landmark_sets import to_features
    from gem3d.tools.face.layout import FEATURE_NAMES

    video = Path(root) / SUBJECT / folder
    video.mkdir(parents=True, exist_ok=True)
    write_obj(video / "0000.obj", scale, mesh_scale)
    points = ibug_points() * scale
    if permutation is not None:
        points = points[np.asarray(permutation)]
    if landmarks == "ljson" and scale == 1.0 and permutation is None:
        (video / "0000.ljson").write_bytes(LJSON.read_bytes())
    elif landmarks == "ljson":
        doc = json.loads(LJSON.read_text("utf-8"))
        group = doc["groups"]["LJSON"]
        shipped = np.array(group["landmarks"]["points"])
        for label in group["labels"]:  # each part's points where the file keeps them
            shipped[label["mask"]] = points[_part(label["label"])]
        group["landmarks"]["points"] = shipped.tolist()
        (video / "0000.ljson").write_text(json.dumps(doc), "utf-8")
    elif landmarks == "ibug68":
        text = "".join(f"{x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in points)
        (video / "0000.landmarks.txt").write_text("# iBUG-68\n" + text, "utf-8")
    elif landmarks == "gem3d22":
        features = to_features(points, "ibug68")
        text = "".join(
            f"{n} {x:.9g} {y:.9g} {z:.9g}\n"
            for n, (x, y, z) in zip(FEATURE_NAMES, features, strict=True)
        )
        (video / "0000.landmarks.txt").write_text(text, "utf-8")
    else:
        raise ValueError(f"unknown landmarks {landmarks!r}")
    for first in list(video.glob("0000.*")):
        for k in range(1, frames):
            shutil.copy(first, video / f"{k:04d}{first.name[4:]}")
    return Path(root)


def _part(label: str) -> np.ndarray:
    from gem3d.tools.capture.landmark_sets import LJSON_PARTS

    return np.asarray(LJSON_PARTS[label])


def surface_distance(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Distance (m,) of each point (m, 3) to a triangle mesh: the exact point-to-triangle
    distance over the triangles around its 8 nearest vertices (plenty on a scan's spacing)."""
    from scipy.spatial import cKDTree

    V, F = np.asarray(vertices, np.float64), np.asarray(triangles, np.int64)
    p = np.asarray(points, np.float64)
    incident = [[] for _ in range(len(V))]
    for f, tri in enumerate(F):
        for v in tri:
            incident[v].append(f)
    _, near = cKDTree(V).query(p, k=8)
    out = np.empty(len(p))
    for i, vs in enumerate(near):
        faces = np.unique(np.concatenate([incident[v] for v in vs if incident[v]] or [[0]]))
        tri = V[F[faces]]
        out[i] = point_triangle_distance(np.broadcast_to(p[i], (len(tri), 3)), tri).min()
    return out


def james_database(root: Path) -> Path:
    """The real scan's one-frame database (`gem3d build` of `james_folder`): root/james.h5."""
    from gem3d.tools.build.database import build

    return build(james_folder(Path(root) / "scans"), Path(root) / "james.h5").output
