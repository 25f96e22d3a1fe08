"""`gem3d publish` and `gem3d verify`: a self-contained, checksummed database folder."""

from __future__ import annotations

import click

from gem3d.dataset.publish import publish as publish_db
from gem3d.dataset.publish import verify as verify_dir

from .options import message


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
    manifest = publish_db(db, folder, withhold=withhold, key_path=key, license_text=license_text)
    message(f"published {db} to {folder} (manifest {manifest})")
    if withhold:
        message(f"answer key for split {withhold} written to {key}; keep it private")


@click.command()
@click.argument("folder", type=click.Path(file_okay=False))
def verify(folder: str) -> None:
    """Re-check a published FOLDER: sizes, checksums, schema, content id."""
    problems = verify_dir(folder)
    for line in problems:
        click.echo(line)
    if problems:
        raise click.ClickException(f"{len(problems)} problems; first: {problems[0]}")
    message(f"{folder}: intact")
