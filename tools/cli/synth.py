"""`gem3d synth`: synthetic subjects (the embedded default), contact sheets, realism figures,
and per-frame scans of them as other scanners would give."""

from __future__ import annotations

from dataclasses import replace

import click

from gem3d.dataset.export import write_png
from gem3d.tools.capture.scans import LAYOUTS
from gem3d.tools.synth import population
from gem3d.tools.synth.preview import contact_sheet
from gem3d.tools.synth.scan_sim import FORMATS
from gem3d.tools.synth.stats import realism_report
from gem3d.tools.synth.subjects_file import write_direct_database, write_subjects

from .options import message, output_option, progress, seed_option


@click.group("synth")
def synth_group() -> None:
    """Synthetic subjects performing expressions, with exact ground truth."""


@synth_group.command()
@output_option
@click.option(
    "--preset",
    type=click.Choice(sorted(population.PRESETS)),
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
    chosen = population.PRESETS[preset]
    if probes is not None:
        chosen = replace(chosen, probes_per_subject=probes)
    plan = population.Plan(chosen, seed)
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
@click.argument("subjects_file", metavar="SUBJECTS", type=click.Path(dir_okay=False))
@click.option(
    "-o", "--output", type=click.Path(file_okay=False), required=True,
    help="Folder to write (must not exist, or be empty).",
)  # fmt: skip
@click.option(
    "--layout", type=click.Choice(LAYOUTS), default="textured", show_default=True,
    help="textured: meshes, images, camera, first-frame annotation; landmarks: meshes and 3D "
    "feature points per frame; registered: meshes in the generic model's topology.",
)  # fmt: skip
@click.option(
    "--format", "fmt", type=click.Choice(FORMATS), default="ply", show_default=True,
    help="Mesh file format (read back through pymeshlab).",
)  # fmt: skip
@click.option(
    "--videos", multiple=True, metavar="ID",
    help="Subjects-file video to scan (repeat; default: every basic video).",
)  # fmt: skip
@click.option(
    "--topology", type=click.Choice(["dense", "coarse"]), default="dense", show_default=True,
    help="registered layout: the generic model's dense or coarse vertices.",
)  # fmt: skip
@click.option("--no-truth", is_flag=True, help="Write no ground_truth.npz beside the scans.")
@seed_option
def scans(
    subjects_file: str, output: str, layout: str, fmt: str, videos: tuple[str, ...],
    topology: str, no_truth: bool, seed: int,
) -> None:  # fmt: skip
    """Write per-frame scans of the videos of SUBJECTS in a SUBJECT/EXPRESSION/NNNN.<format>
    folder layout (BU-4DFE-like names), for `gem3d build FOLDER`."""
    from gem3d.dataset.reader import GemFile
    from gem3d.tools.synth.scan_sim import ScanParams, simulate_scans

    with GemFile(subjects_file, ("subjects",)) as f:
        total = len(videos) or sum(v.attrs.get("kind") == "basic" for v in f.videos.values())
    with progress(total=total, desc=f"{layout} scans", unit="video") as bar:
        result = simulate_scans(
            subjects_file, output, layout=layout, fmt=fmt, videos=list(videos) or None,
            params=ScanParams(topology=topology), seed=seed, truth=not no_truth,
            progress=bar.update,
        )  # fmt: skip
    message(
        f"wrote {output} ({layout}, .{fmt}, {len(result.videos)} videos, {result.frames} frames)"
    )


@synth_group.command()
@click.argument("file", type=click.Path(dir_okay=False))
def stats(file: str) -> None:
    """Print the realism figures next to those of a face model built from real scans."""
    click.echo(realism_report(file).format())
