"""The `edit` file: an edited video's meshes, images and provenance (no pickle); and the
folder an edit is published in: that file, its frames as PNG and a GIF."""

from __future__ import annotations

import json
import os
from dataclasses import asdict

import numpy as np

from gem3d.dataset.atomic import atomic_dir
from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile
from gem3d.dataset.writer import create
from gem3d.tools.capture.video_camera import video_view

from .animation import write_gif, write_mp4
from .editor import EditedVideo, EditParams
from .mapping import ExpressionMap
from .render import edited_images, strip


def mapping_json(mapping: ExpressionMap) -> str:
    """F as declared data (schemas/expression-map-1.json)."""
    return json.dumps(
        {
            "format": "gem3d-expression-map/1",
            "mix": mapping.mix.tolist(),
            "triggers": list(mapping.triggers),
            "gamma": mapping.gamma,
        }
    )


def write_edit(
    path: str | os.PathLike,
    edited: EditedVideo,
    images: np.ndarray | None,
    database: GemFile,
    model_content_id: str,
    mapping: ExpressionMap,
    params: EditParams,
) -> str:
    """Write an edited video as an `edit` file (its meshes alone where `images` is None);
    returns its content id."""
    with create(path, "edit", description=f"gem3d edit of {edited.video_id}") as out:
        database.h5.copy(database.h5["model"], out.h5, name="model")
        out.write("/edit/dense", edited.dense)
        if images is not None:
            out.write("/edit/image", images)
        out.write("/edit/fired", edited.fired)
        out.write("/edit/changed", edited.changed)
        out.write("/edit/posterior", edited.posterior)
        out.write("/edit/target", edited.target)
        out.write("/edit/cluster", edited.cluster)
        out.write("/edit/source_video", edited.source_video)
        out.write("/edit/source_frame", edited.source_frame)
        out.set_attrs(
            "/edit",
            video=edited.video_id,
            subject=database.video(edited.video_id).subject,
            database_content_id=database.content_id or "",
            model_content_id=model_content_id,
            mapping=mapping_json(mapping),
            parameters=json.dumps(asdict(params)),
            **({"meshes_only": True} if images is None else {}),
        )
        out.h5.attrs["source_ids"] = np.array(
            [c for c in (database.content_id, model_content_id) if c], dtype=object
        )
    return out.content_id


def write_edit_folder(
    folder: str | os.PathLike,
    edited: EditedVideo,
    database: GemFile,
    model_content_id: str,
    mapping: ExpressionMap,
    params: EditParams,
    *,
    frames: bool = True,
) -> str:
    """Render an edit and write the new `folder` atomically: ``edit.h5``, ``frames/NNNN.png``
    (unless ``frames=False``), ``edit.gif`` and, where ffmpeg exists, ``edit.mp4`` (input |
    edited mesh | edited image)."""
    video = edited.video_id
    inputs, images = edited_images(database, video, edited.dense, edited.changed)
    strips = strip(inputs, edited.dense, images, video_view(database, video))
    with atomic_dir(folder) as tmp:
        content_id = write_edit(
            tmp / "edit.h5", edited, images, database, model_content_id, mapping, params
        )
        if frames:
            (tmp / "frames").mkdir()
            for t, image in enumerate(images):
                write_png(tmp / "frames" / f"{t:04d}.png", image)
        write_gif(tmp / "edit.gif", strips)
        write_mp4(tmp / "edit.mp4", strips)
    return content_id
