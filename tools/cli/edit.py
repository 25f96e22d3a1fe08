"""`gem3d edit DB --video ID --model model.h5 --map sadness=anger -o OUT`: a new expression."""

from __future__ import annotations

from pathlib import Path

import click

from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.video_camera import video_view
from gem3d.tools.edit.edit_file import write_edit_folder
from gem3d.tools.edit.editor import EditParams, edit_video
from gem3d.tools.edit.mapping import ExpressionMap, MappingError, read_map, swap_map
from gem3d.tools.manifold.model_file import read_model

from .options import message, progress
from .recognize import check_probe


def mapping_option(map_spec: str | None, map_file: str | None, gamma: float) -> ExpressionMap:
    """F from --map FROM=TO (Eq. 7) or --map-file F.json."""
    if (map_spec is None) == (map_file is None):
        raise click.UsageError("give either --map FROM=TO or --map-file F.json")
    try:
        return swap_map(map_spec, gamma) if map_spec else read_map(map_file)
    except MappingError as exc:
        hint = "--map" if map_spec else "--map-file"
        raise click.BadParameter(str(exc), param_hint=hint) from None


@click.command("edit")
@click.argument("db", type=click.Path(dir_okay=False))
@click.option("--video", "video_id", required=True, help="The probe video's id.")
@click.option("--model", "model_path", required=True, type=click.Path(dir_okay=False),
              help="A model file (gem3d train).")  # fmt: skip
@click.option("--map", "map_spec", metavar="FROM=TO",
              help="Eq. 7: swap the likelihoods of FROM and TO when p(FROM) > gamma.")  # fmt: skip
@click.option(
    "--map-file",
    type=click.Path(dir_okay=False),  # fmt: skip
    help="A general mapping function F (JSON: schemas/expression-map-1.json).",
)
@click.option("--gamma", type=float, default=0.5, show_default=True, help="Threshold of --map.")
@click.option("--blend", type=float, default=EditParams().blend, show_default=True,
              help="The previous output frame's share in an edited frame.")  # fmt: skip
@click.option("--crossfade", type=int, default=EditParams().crossfade, show_default=True,
              help="Frames an edit fades in over, and out after it ends.")  # fmt: skip
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder to write: edit.h5, frames/NNNN.png, edit.gif, edit.mp4.")  # fmt: skip
@click.option("--allow-unchanged", is_flag=True, help="Exit 0 even when F never fires.")
@click.option("--allow-other-db", is_flag=True, help="Use a model of another database.")
@click.option("--allow-train-subject", is_flag=True, help="Edit a training subject's video.")
def edit(
    db: str,
    video_id: str,
    model_path: str,
    map_spec: str | None,
    map_file: str | None,
    gamma: float,
    blend: float,
    crossfade: int,
    output: str,
    allow_unchanged: bool,
    allow_other_db: bool,
    allow_train_subject: bool,
) -> None:
    """Edit the expression of VIDEO of DB with a mapping function F (paper Sec. 5.3)."""
    mapping = mapping_option(map_spec, map_file, gamma)
    params = EditParams(blend=blend, crossfade=crossfade)
    if not 0 <= blend < 1 or crossfade < 0:
        raise click.BadParameter("--blend must be in [0, 1) and --crossfade at least 0")
    model = read_model(model_path)
    with GemFile(model_path) as m:
        model_id = m.content_id or ""
    with GemFile(db, ("database",)) as f:
        check_probe(f, video_id, model, allow_other_db, allow_train_subject)
        edited = edit_video(f, video_id, model, mapping, params)
        if not edited.fired.any():
            message(f"{video_id}: F never fired (no frame's trigger likelihood above gamma)")
            if not allow_unchanged:
                raise click.ClickException(f"{video_id}: nothing to edit (--allow-unchanged)")
        if video_view(f, video_id).default:
            message(f"{video_id}: no camera in the database: drawn by a default one facing it")
        with progress(total=1, desc="rendering", unit="video") as bar:
            write_edit_folder(output, edited, f, model_id, mapping, params)
            bar.update(1)
    fired = int(edited.fired.sum())
    click.echo(
        f"{video_id}: F fired on {fired} of {len(edited.fired)} frames, "
        f"{int(edited.changed.sum())} changed; training frames from "
        f"{', '.join(sorted({v for v in edited.source_video if v})) or 'none'}"
    )
    side = [Path(output) / n for n in ("edit.gif", "edit.mp4") if (Path(output) / n).exists()]
    message(f"edited video: {Path(output) / 'edit.h5'}; side by side: {', '.join(map(str, side))}")
    if len(side) == 1:
        message("no MP4: ffmpeg not found (the imageio-ffmpeg package provides one)")
