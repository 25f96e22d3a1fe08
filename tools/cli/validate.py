"""`gem3d validate`: every schema violation of a file, exit 1 if any."""

from __future__ import annotations

import json

import click

from gem3d.dataset.errors import Severity
from gem3d.dataset.validate import validate_isolated

from .options import message


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option(
    "--against",
    type=click.Choice(["shipped", "cached", "current"]),
    default="shipped",
    show_default=True,
    help="Check against the schema of the file's version as shipped with gem3d (the copy "
    "cached in the file only for a version gem3d does not ship), that cached copy, or the "
    "schema this gem3d writes.",
)
@click.option(
    "--no-data",
    is_flag=True,
    help="Skip reading every chunk (no checksum/NaN scan, no content id recomputed).",
)
@click.option("--strict", is_flag=True, help="Warnings fail too.")
@click.option("--json", "as_json", is_flag=True, help="Issues as a JSON list.")
def validate(file: str, against: str, no_data: bool, strict: bool, as_json: bool) -> None:
    """Check FILE against the gem3d schema; print one line per issue.

    Reads every chunk and recomputes the content id (a file whose data changed after it was
    written fails), unless --no-data. Runs in a child process, so a crash inside libhdf5 on a
    damaged file is reported as an error instead of killing the command.
    """
    issues = validate_isolated(file, against=against, check_data=not no_data, check_id=not no_data)
    if as_json:
        click.echo(json.dumps([i.to_dict() for i in issues], indent=2))
    else:
        for issue in issues:
            click.echo(f"{file}:{issue.path}: {issue.severity}: {issue.reason}")
    errors = sum(i.severity is Severity.ERROR for i in issues)
    warnings = len(issues) - errors
    message(
        f"{file}: {'valid' if not errors else 'INVALID'} ({errors} errors, {warnings} warnings)"
    )
    if errors or (strict and warnings):
        click.get_current_context().exit(1)
