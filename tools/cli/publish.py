"""`gem3d publish` and `gem3d verify`: a self-contained, checksummed database folder."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import click

from gem3d.dataset.publish import Progress
from gem3d.dataset.publish import publish as publish_db
from gem3d.dataset.publish import verify as verify_dir

from .options import message, progress


@contextmanager
def hashing_bar() -> Iterator[Progress]:
    """A progress bar of the bytes hashed, drawn when hashing starts, and its callback."""
    bars: list[Any] = []

    def step(done: int, total: int) -> None:
        if not bars:
            bars.append(progress(total=total, desc="checksums", unit="B", unit_scale=True))
        bars[0].update(done)

    try:
        yield step
    finally:
        for bar in bars:
            bar.close()


@click.command()
@click.argument("db", type=click.Path(dir_okay=False))
@click.argument("folder", type=click.Path(file_okay=False))
@click.option(
    "--withhold-labels",
    "withhold",
    metavar="SPLIT",
    help="Publish SPLIT's test subjects without labels.",
)
@click.option(
    "--key", type=click.Path(dir_okay=False), help="Where to write the withheld answer key (JSON)."
)
@click.option(
    "--license",
    "license_text",
    default="not stated by the publisher",
    help="License line for the datasheet.",
)
def publish(db: str, folder: str, withhold: str | None, key: str | None, license_text: str) -> None:
    """Publish database DB into the new FOLDER: files, manifest.json, DATASHEET.md."""
    with hashing_bar() as step:
        manifest = publish_db(
            db, folder, withhold=withhold, key_path=key, license_text=license_text, progress=step
        )
    message(f"published {db} to {folder} (manifest {manifest})")
    if withhold:
        message(f"answer key for split {withhold} written to {key}; keep it private")


@click.command()
@click.argument("folder", type=click.Path(file_okay=False))
def verify(folder: str) -> None:
    """Re-check a published FOLDER: sizes, checksums, schema, content id."""
    with hashing_bar() as step:
        problems = verify_dir(folder, progress=step)
    for line in problems:
        click.echo(line)
    if problems:
        raise click.ClickException(f"{len(problems)} problems; first: {problems[0]}")
    message(f"{folder}: intact")
