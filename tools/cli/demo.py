"""`gem3d demo`: the main job on the embedded default, end to end, as far as it exists."""

from __future__ import annotations

from pathlib import Path

import click

from gem3d.dataset.errors import Severity
from gem3d.dataset.example import write_example
from gem3d.dataset.reader import GemFile
from gem3d.dataset.summary import frames_table, summary
from gem3d.dataset.validate import validate_isolated

from .info import render_summary
from .options import message, seed_option


@click.command()
@click.option("--out", type=click.Path(file_okay=False), default="demo-output", show_default=True)
@seed_option
def demo(out: str, seed: int) -> None:
    """Write a small database, validate it and print its summary.

    Later stages (synthesis, capture, registration, training, editing, evaluation) join the
    demo as they land.
    """
    folder = Path(out)
    db = folder / "example-database.h5"
    message(f"writing an example database (format example, random data) to {db}")
    write_example(
        db, "database", n_subjects=3, n_expressions=6, n_frames=8, seed=seed, overwrite=True
    )
    issues = validate_isolated(db)
    errors = [i for i in issues if i.severity is Severity.ERROR]
    for issue in issues:
        message(str(issue))
    if errors:
        raise click.ClickException(f"{db}: {len(errors)} validation errors")
    message(f"{db}: valid")
    with GemFile(db) as f:
        click.echo(render_summary(summary(f), frames_table(f)))
