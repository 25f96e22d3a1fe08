"""`gem3d curate`: drop, rename, merge, split and migrate, never touching the input unless asked."""

from __future__ import annotations

import click

from gem3d.dataset import curate as ops
from gem3d.dataset import migrate as migration
from gem3d.dataset import splits
from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import check_id

from .options import curation_output, message, output_option, resolve_output, seed_option


def _report(messages: list[str]) -> None:
    for line in messages:
        message(line)


@click.group()
def curate() -> None:
    """Edit a gem3d file into a new one (or --in-place, atomically)."""


@curate.command("drop-video")
@click.argument("file", type=click.Path(dir_okay=False))
@click.argument("video")
@curation_output
def drop_video(file: str, video: str, output: str | None, in_place: bool) -> None:
    """Remove VIDEO from FILE."""
    _report(ops.drop_video(file, resolve_output(file, output, in_place), video, in_place=in_place))


@curate.command("drop-subject")
@click.argument("file", type=click.Path(dir_okay=False))
@click.argument("subject")
@curation_output
def drop_subject(file: str, subject: str, output: str | None, in_place: bool) -> None:
    """Remove SUBJECT, its videos, and the splits that name it."""
    _report(
        ops.drop_subject(file, resolve_output(file, output, in_place), subject, in_place=in_place)
    )


@curate.command("rename-subject")
@click.argument("file", type=click.Path(dir_okay=False))
@click.argument("old")
@click.argument("new")
@curation_output
def rename_subject(file: str, old: str, new: str, output: str | None, in_place: bool) -> None:
    """Rename subject OLD to NEW everywhere (videos, splits)."""
    _report(
        ops.rename_subject(
            file, resolve_output(file, output, in_place), old, new, in_place=in_place
        )
    )


@curate.command()
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@output_option
def merge(a: str, b: str, output: str) -> None:
    """Merge files A and B of the same kind into a new file; sessions keep their calibration."""
    _report(ops.merge(a, b, output))


@curate.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--name", required=True, help="Split name, e.g. holdout or loso.")
@click.option("--holdout", "test", help="Comma-separated test subjects (one train/test fold).")
@click.option("--loso", is_flag=True, help="Leave-one-subject-out: one fold per subject.")
@click.option("--kfold", type=int, help="K folds of shuffled subjects.")
@seed_option
@curation_output
def split(
    file: str,
    name: str,
    test: str | None,
    loso: bool,
    kfold: int | None,
    seed: int,
    output: str | None,
    in_place: bool,
) -> None:
    """Add a named train/test subject split to a database."""
    if sum([test is not None, loso, kfold is not None]) != 1:
        raise click.UsageError("give exactly one of --holdout S1,S2 / --loso / --kfold K")
    try:
        check_id(name, "split")
    except ValueError as exc:
        raise GemFileError(file, f"--name: {exc}", "/splits") from None
    with GemFile(file, ("database",)) as f:
        subjects = sorted(f.subjects)
    option = f"--holdout {test}" if test is not None else "--loso" if loso else f"--kfold {kfold}"
    try:
        if test is not None:
            folds, kind = (
                splits.holdout(subjects, [s.strip() for s in test.split(",") if s.strip()]),
                "holdout",
            )
        elif loso:
            folds, kind = splits.leave_one_subject_out(subjects), "leave_one_subject_out"
        else:
            folds, kind = splits.kfold(subjects, kfold, seed), "kfold"
    except ValueError as exc:  # one line naming the file and the option, not a usage text
        raise GemFileError(file, f"{option}: {exc}", "/subjects") from None
    out = resolve_output(file, output, in_place)
    _report(
        ops.add_split(
            file, out, name, kind, folds, seed=seed if kind == "kfold" else None, in_place=in_place
        )
    )


@curate.command()
@click.argument("file", type=click.Path(dir_okay=False))
@output_option
def migrate(file: str, output: str) -> None:
    """Rewrite FILE of an older schema major version in the current schema."""
    message(f"migrated: content id {migration.upgrade(file, output)}")
