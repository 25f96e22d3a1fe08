"""Options and helpers shared by the gem3d commands, defined once."""

from __future__ import annotations

import sys
from collections.abc import Iterable

import click
from tqdm import tqdm

quiet_option = click.option("-q", "--quiet", is_flag=True, help="No progress bars or messages.")
output_option = click.option(
    "-o",
    "--output",
    "output",
    type=click.Path(dir_okay=False),
    required=True,
    help="File to write.",
)
seed_option = click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")


def curation_output(fn):
    """-o OUT or --in-place: curation never changes its input unless asked to."""
    fn = click.option("--in-place", is_flag=True, help="Replace the input (atomically).")(fn)
    return click.option("-o", "--output", type=click.Path(dir_okay=False), help="File to write.")(
        fn
    )


def resolve_output(path: str, output: str | None, in_place: bool) -> str:
    if in_place and output:
        raise click.UsageError("give either -o/--output or --in-place, not both")
    if not in_place and not output:
        raise click.UsageError("give -o/--output FILE, or --in-place to replace the input")
    return path if in_place else output


def is_quiet() -> bool:
    ctx = click.get_current_context(silent=True)
    while ctx is not None:
        if isinstance(ctx.obj, dict) and ctx.obj.get("quiet"):
            return True
        ctx = ctx.parent
    return False


def message(text: str) -> None:
    """A message for the user on stderr (silenced by --quiet)."""
    if not is_quiet():
        click.echo(text, err=True)


class Bar(tqdm):
    """A progress bar that a failure or an interrupt clears (on a terminal), leaving the
    screen to the one line that says what happened."""

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None:
            self.leave = False
        super().__exit__(exc_type, exc, tb)


def progress(items: Iterable | None = None, **kwargs) -> tqdm:
    """A progress bar on stderr (silenced by --quiet); pass `total=` to update it by hand."""
    return Bar(items, file=sys.stderr, disable=is_quiet(), dynamic_ncols=True, **kwargs)
