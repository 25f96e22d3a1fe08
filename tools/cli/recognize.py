"""`gem3d recognize DB --video ID --model model.h5`: the posterior over expressions per frame."""

from __future__ import annotations

import click

from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.manifold.model_file import read_model
from gem3d.tools.manifold.training import TrainedManifold
from gem3d.tools.recognize.figure import posterior_image
from gem3d.tools.recognize.recognizer import decision, recognize_video

from .options import message


def check_probe(
    f: GemFile, video_id: str, model: TrainedManifold, allow_other_db: bool, allow_train: bool
) -> None:
    """Refuse a model of another database, or a video of a training subject, unless asked."""
    if model.database_content_id != f.content_id and not allow_other_db:
        raise click.ClickException(
            f"{f.path}: the model was trained on another database "
            f"({model.database_content_id[:19]}, this one is {str(f.content_id)[:19]});"
            " pass --allow-other-db to use it anyway"
        )
    subject = f.video(video_id).subject
    if subject in model.subjects and not allow_train:
        raise click.ClickException(
            f"{f.path}: {video_id}'s subject {subject} was in the model's training set;"
            " pass --allow-train-subject to recognise it anyway"
        )


@click.command("recognize")
@click.argument("db", type=click.Path(dir_okay=False))
@click.option("--video", "video_id", required=True, help="The probe video's id.")
@click.option("--model", "model_path", required=True, type=click.Path(dir_okay=False),
              help="A model file (gem3d train).")  # fmt: skip
@click.option("--csv", "as_csv", is_flag=True, help="The per-frame posterior as CSV.")
@click.option("--plot", type=click.Path(dir_okay=False), help="Draw the posterior (PNG).")
@click.option("--allow-other-db", is_flag=True, help="Use a model of another database.")
@click.option("--allow-train-subject", is_flag=True, help="Recognise a training subject.")
def recognize(
    db: str,
    video_id: str,
    model_path: str,
    as_csv: bool,
    plot: str | None,
    allow_other_db: bool,
    allow_train_subject: bool,
) -> None:
    """Recognise the expression along VIDEO of DB (paper Sec. 5.2): the posterior
    p(S_t | I_0:t) of the six expressions at every frame, and the video's decision."""
    model = read_model(model_path)
    with GemFile(db, ("database",)) as f:
        check_probe(f, video_id, model, allow_other_db, allow_train_subject)
        posterior, deformation = recognize_video(f, video_id, model)
    chosen = decision(posterior, deformation)
    if as_csv:
        click.echo("frame," + ",".join(EXPRESSIONS) + ",most_probable")
        for t, row in enumerate(posterior):
            values = ",".join(f"{p:.6f}" for p in row)
            click.echo(f"{t},{values},{EXPRESSIONS[int(row.argmax())]}")
    else:
        click.echo(f"{'frame':>5s} " + " ".join(f"{e[:9]:>9s}" for e in EXPRESSIONS))
        for t, row in enumerate(posterior):
            click.echo(f"{t:5d} " + " ".join(f"{p:9.3f}" for p in row))
        click.echo(f"decision: {chosen}")
    if plot is not None:
        write_png(plot, posterior_image(posterior, f"{video_id}: decision {chosen}"))
        message(f"posterior over the frames: {plot}")
    message(f"{video_id}: {chosen}")
