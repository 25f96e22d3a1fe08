"""`gem3d plot`: figures of what a stage made."""

from __future__ import annotations

import click

from gem3d.dataset.export import write_png
from gem3d.tools.manifold.figure import manifold_image
from gem3d.tools.manifold.model_file import read_model

from .options import message, output_option


@click.group("plot")
def plot() -> None:
    """Figures of trained models."""


@plot.command("manifold")
@click.argument("model", type=click.Path(dir_okay=False))
@output_option
@click.option(
    "--axes",
    default="anger,happiness,surprise",
    show_default=True,
    help="Three of the six embedded dimensions, by expression name.",
)
def manifold(model: str, output: str, axes: str) -> None:
    """Draw MODEL's embedded training frames on three axes, coloured as in the paper's Fig. 1
    (anger red, disgust green, fear blue, sadness cyan, happiness pink, surprise yellow)."""
    names = [a.strip() for a in axes.split(",")]
    try:
        image = manifold_image(read_model(model), names)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--axes") from None
    write_png(output, image)
    message(f"manifold of {model}: {output}")
