"""`gem3d schema`: the file schema as a Markdown reference (or its JSON document)."""

from __future__ import annotations

import click

from gem3d.dataset.h5file import cached_schema, open_h5
from gem3d.dataset.schema import current_schema
from gem3d.dataset.schema_doc import schema_markdown


@click.command()
@click.argument("file", required=False, type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="The schema document as JSON.")
def schema(file: str | None, as_json: bool) -> None:
    """Print the schema this gem3d writes, or the one cached in FILE."""
    if file is None:
        s = current_schema()
    else:
        with open_h5(file) as f:
            s = cached_schema(f)
    click.echo(s.to_json() if as_json else schema_markdown(s))
