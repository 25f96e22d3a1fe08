"""`gem3d synth`: synthetic subjects (the embedded default), contact sheets, realism figures."""

from __future__ import annotations

from dataclasses import replace

import click

from gem3d.dataset.export import write_png

from .. import synth
from ..preview import contact_sheet
from ..synth_file import write_direct_database, write_subjects
from ..synth_stats import realism_report
from .options import message, output_option, progress, seed_option


@click.group("synth")
def synth_group() -> None:
    """Synthetic subjects performing expressions, with exact ground truth."""


@synth_group.command()
@output_option
@click.option(
    "--preset",
    type=click.Choice(sorted(synth.PRESETS)),
    default="quick",
    show_default=True,
    help="quick: 4 subjects, short videos; paper: 6 subjects (~2581 frames); large: 100 subjects.",
)
@seed_option
@click.option(
    "--direct", is_flag=True, help="Write a complete database straight from the ground truth."
)
@click.option(
    "--probes", type=click.IntRange(0, 20), help="Probe videos per subject (transitions, blends)."
)
def subjects(output: str, preset: str, seed: int, direct: bool, probes: int | None) -> None:
    """Generate subjects and their videos into a `subjects` file (or, --direct, a database)."""
    chosen = synth.PRESETS[preset]
    if probes is not None:
        chosen = replace(chosen, probes_per_subject=probes)
    plan = synth.Plan(chosen, seed)
    with progress(total=plan.n_videos(), desc=f"{preset} videos", unit="video") as bar:
        write = write_direct_database if direct else write_subjects
        content_id = write(output, plan, progress=bar.update)
    kind = "database" if direct else "subjects"
    message(f"wrote {output} ({kind}, {plan.n_videos()} videos, {content_id[:19]})")


@synth_group.command()
@click.argument("file", type=click.Path(dir_okay=False))
@output_option
def preview(file: str, output: str) -> None:
    """Render a contact sheet: subjects x expressions at apex, textured."""
    write_png(output, contact_sheet(file))
    message(f"wrote {output}")


@synth_group.command()
@click.argument("file", type=click.Path(dir_okay=False))
def stats(file: str) -> None:
    """Print the realism figures next to those of a face model built from real scans."""
    click.echo(realism_report(file).format())
