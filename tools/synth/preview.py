"""A contact sheet: every subject (rows) at the apex of every expression (columns), textured."""

from __future__ import annotations

import os

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.face import scene
from gem3d.tools.face.render import Camera, render

TILE = (240, 200)  # rows, columns of one face in the sheet


def _camera() -> Camera:
    return Camera(
        fx=750.0,
        fy=750.0,
        cx=(TILE[1] - 1) / 2,
        cy=(TILE[0] - 1) / 2 - 28,
        width=TILE[1],
        height=TILE[0],
    )


def face_tile(
    head_vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray | None = None,
    albedo: np.ndarray | None = None,
    colors: np.ndarray | None = None,
) -> np.ndarray:
    """One frontal, shaded face (TILE) from head-frame vertices (Vd, 3): textured by `albedo`
    at `uv`, or coloured per vertex (Vd, 3) in 0..1, or white."""
    vertices = scene.world_to_camera(head_vertices)
    kw = {"uv": uv, "texture": albedo} if albedo is not None else {"vertex_colors": colors}
    image = render(
        vertices, faces, _camera(), background=0.12, **kw
    ).image  # dark behind eyes, mouth
    return np.clip(np.round(image * 255), 0, 255).astype(np.uint8)


def contact_sheet(path: str | os.PathLike) -> np.ndarray:
    """The labelled sheet (H, W, 3) uint8 of a subjects file (a database renders untextured)."""
    with GemFile(path, ("subjects", "database")) as f:
        faces = f["model/dense/faces"].read()
        uv = f["model/dense/uv"].read()
        subjects = sorted(f.subjects)
        sheet = np.full(
            (TILE[0] * len(subjects), TILE[1] * (len(EXPRESSIONS) + 1), 3), 255, np.uint8
        )
        apex = {}
        for video in f.videos.values():
            a = video.attrs
            if a.get("kind") == "basic" and "labels" in video:
                apex[(a["subject"], a["expression"])] = (
                    video,
                    int(video["labels"].attrs["apex_frame"]),
                )
        for i, s in enumerate(subjects):
            node = f.subjects[s]
            albedo = node["texture/albedo"].read() if f.kind == "subjects" else None
            columns = [node["neutral/dense"].read()]
            for e in EXPRESSIONS:
                if (s, e) not in apex:
                    columns.append(None)
                    continue
                video, t = apex[(s, e)]
                V = video["dense"][t].astype(np.float64)
                if f.kind != "subjects":
                    R, tr = video["pose/rotation"][t], video["pose/translation"][t]
                    V = (V - tr) @ R
                columns.append(V)
            for j, V in enumerate(columns):
                if V is not None:
                    sheet[i * TILE[0] : (i + 1) * TILE[0], j * TILE[1] : (j + 1) * TILE[1]] = (
                        face_tile(V, faces, uv, albedo)
                    )
    return label_sheet(sheet, subjects)


SHEET_COLUMNS = ("neutral", *EXPRESSIONS)


def label_sheet(
    sheet: np.ndarray, rows: list[str], columns: tuple[str, ...] = SHEET_COLUMNS
) -> np.ndarray:
    """The sheet of TILEs with column names on top and row names (subject ids) on the left."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=12)  # smaller sizes all but drop the spaces
    header = 18
    margin = max(36, int(max(map(font.getlength, rows), default=0)) + 8)
    out = Image.new("RGB", (sheet.shape[1] + margin, sheet.shape[0] + header), "white")
    out.paste(Image.fromarray(sheet), (margin, header))
    draw = ImageDraw.Draw(out)
    for j, name in enumerate(columns):
        draw.text((margin + j * TILE[1] + 6, 2), name, fill="black", font=font)
    for i, name in enumerate(rows):
        draw.text((3, header + i * TILE[0] + TILE[0] // 2), name, fill="black", font=font)
    return np.asarray(out)
