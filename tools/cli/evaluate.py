"""`gem3d eval`: the stage benchmarks and accuracy reports (`gem3d.eval.cli`), and scoring
methods on held-out subjects: `run`, `check`, `leaderboard`, `methods`."""

from __future__ import annotations

import json
from pathlib import Path

import click

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.reader import GemFile
from gem3d.eval import targets
from gem3d.eval.check import (
    AnswerKeyError,
    edit_problems,
    editing_scores,
    pairs_of,
    problems,
    read_key,
    rescore,
)
from gem3d.eval.cli import eval_group
from gem3d.eval.editing_metrics import WrongSubjectsFile
from gem3d.eval.leaderboard import (
    Entry,
    leaderboard_page,
    markdown,
    paired_markdown,
    paired_rows,
    table,
)
from gem3d.eval.method import MethodError
from gem3d.eval.methods import METHODS, method_class
from gem3d.eval.protocols import ProtocolError, protocol
from gem3d.eval.report import write_report
from gem3d.eval.results_file import ResultsError, read_results
from gem3d.eval.run import FoldError, PredictionError, run_protocol
from gem3d.tools.build.workers import ClusterError, require_dask
from gem3d.tools.manifold.model_file import read_model

from .options import message, progress


def parse_parameters(pairs: tuple[str, ...]) -> dict:
    """``--param key=value`` options as a dict, each value read as JSON where it parses."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"{pair!r} is not key=value", param_hint="--param")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


@eval_group.command("methods")
def methods_command() -> None:
    """List the methods known by name, with their parameters' defaults."""
    for name, cls in METHODS.items():
        click.echo(f"{name:20s} {cls.summary}")
        click.echo(f"{'':20s} {json.dumps(cls.defaults, sort_keys=True)}")


@eval_group.command("run")
@click.argument("db", type=click.Path(dir_okay=False))
@click.option("--method", "spec", required=True,
              help="A method's name (gem3d eval methods) or package.module:Class.")  # fmt: skip
@click.option("--protocol", "protocol_name", default="loso", show_default=True,
              help="loso, kfold-K, or split:NAME (a split stored in DB).")  # fmt: skip
@click.option("--param", "params", multiple=True, metavar="KEY=VALUE",
              help="Set one of the method's parameters (fixed for every fold).")  # fmt: skip
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The results file to write (JSON, schemas/results-1.json).")  # fmt: skip
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Folds run at once, in local processes (one BLAS thread each).")  # fmt: skip
@click.option("--scheduler", metavar="ADDRESS", help="Run the folds on this Dask scheduler.")
@click.option("--resume", is_flag=True, help="Finish a killed run: redo only unfinished folds.")
def run_command(
    db: str,
    spec: str,
    protocol_name: str,
    params: tuple[str, ...],
    output: str,
    workers: int,
    scheduler: str | None,
    resume: bool,
) -> None:
    """Fit METHOD on each fold's training subjects of DB and predict every held-out video."""
    if scheduler is not None and workers != 1:
        raise click.UsageError("give either --workers or --scheduler, not both")
    try:
        method = method_class(spec)(**parse_parameters(params))
    except (MethodError, ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc), param_hint="--method/--param") from None
    with GemFile(db, ("database",)) as f:
        try:
            drawn = protocol(f, protocol_name)
        except ProtocolError as exc:
            raise click.BadParameter(str(exc), param_hint="--protocol") from None
    bar = progress(total=len(drawn.folds), desc=f"{method.name} {drawn.name}", unit="fold")

    def on_event(event: tuple) -> None:
        if event[0] in ("done", "reused"):
            bar.update(1)

    try:
        if scheduler is not None:
            require_dask()
        results = run_protocol(db, method, spec, drawn, output, workers_count=workers,
                               scheduler=scheduler, resume=resume, on_event=on_event)  # fmt: skip
    except (ClusterError, PredictionError, FoldError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        bar.close()
    fit = sum(t["fit_s"] for t in results.timing.values())
    predict = sum(t["predict_s"] for t in results.timing.values())
    click.echo(
        f"{method.name} on {drawn.name} ({len(drawn.folds)} folds): {len(results.videos)} "
        f"held-out videos; fitting {fit:.1f} s, predicting {predict:.1f} s (summed over folds)"
    )
    message(f"results: {Path(output)}")


def check_submission(
    path: str, f: GemFile, key: dict | None, cache: dict | None = None,
    subjects: str | None = None,
) -> Entry:  # fmt: skip
    """A submission read, checked against the open database and rescored (the truths read
    once into `cache`, where given; edits scored against the truth the database or the
    `subjects` file it was built from gives)."""
    results = read_results(path)
    found = problems(results, f) + edit_problems(results, path, f)
    if found:
        raise click.ClickException(f"{path}: {found[0]}" + (
            f" (and {len(found) - 1} more problems)" if len(found) > 1 else ""))  # fmt: skip
    pairs = pairs_of(results, f, key, cache)
    try:
        editing = editing_scores(results, path, f, subjects)
    except WrongSubjectsFile as exc:
        raise click.BadParameter(str(exc), param_hint="--subjects") from None
    return Entry(path, results, rescore(pairs), editing, pairs)


def _open_key(key_path: str | None) -> dict | None:
    try:
        return None if key_path is None else read_key(key_path)
    except AnswerKeyError as exc:
        raise click.BadParameter(str(exc), param_hint="--key") from None


def database_options(command):
    """--db DB (the database submissions were made on), --key (its answer key) and
    --subjects (the subjects file it was built from, for the edits' truth)."""
    command = click.option(
        "--subjects", type=click.Path(dir_okay=False),
        help="The subjects file a database built from captures was made from: the edits' "
        "ground truth (a --direct database carries its own).",
    )(command)  # fmt: skip
    command = click.option(
        "--key", "key_path", type=click.Path(dir_okay=False),
        help="The answer key of a copy published with its test labels withheld.",
    )(command)  # fmt: skip
    return click.option(
        "--db", required=True, type=click.Path(dir_okay=False),
        help="The database (or its published copy) the submissions were made on.",
    )(command)  # fmt: skip


@eval_group.command("check")
@click.argument("results_file", type=click.Path(dir_okay=False))
@database_options
@click.option("--json", "as_json", is_flag=True, help="The scores as JSON.")
def check_command(
    results_file: str, db: str, key_path: str | None, subjects: str | None, as_json: bool
) -> None:
    """Validate a submission against DB and score it again from its posteriors."""
    key = _open_key(key_path)
    try:
        with GemFile(db, ("database",)) as f:
            entry = check_submission(results_file, f, key, subjects=subjects)
    except (ResultsError, AnswerKeyError) as exc:
        raise click.ClickException(str(exc)) from None
    s = entry.scores
    if as_json:
        doc = {"overall": s.overall, "intervals": s.intervals, "subjects": s.subjects,
               "editing": entry.editing}  # fmt: skip
        click.echo(json.dumps(doc, indent=2))
        return
    message(f"{results_file}: complete and consistent with {db}; rescored from its posteriors")
    click.echo(markdown(table([entry])))


@eval_group.command("leaderboard")
@click.argument("results_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@database_options
@click.option("--csv", "as_csv", is_flag=True, help="The table as CSV.")
@click.option("--html", "html_path", type=click.Path(dir_okay=False),
              help="Also write the leaderboard as an HTML page (columns sort).")  # fmt: skip
def leaderboard_command(
    results_files: tuple[str, ...], db: str, key_path: str | None, subjects: str | None,
    as_csv: bool, html_path: str | None,
) -> None:  # fmt: skip
    """Rescore every submission on DB and print them ranked by frame accuracy."""
    key = _open_key(key_path)
    try:
        with GemFile(db, ("database",)) as f:
            cache: dict = {}
            entries = [check_submission(p, f, key, cache, subjects) for p in results_files]
    except (ResultsError, AnswerKeyError) as exc:
        raise click.ClickException(str(exc)) from None
    protocols = {e.results.protocol.name for e in entries}
    if len(protocols) > 1:
        raise click.ClickException(
            f"the submissions ran different protocols ({', '.join(sorted(protocols))}): "
            "they are not comparable"
        )
    df = table(entries)
    click.echo(df.to_csv(index=False) if as_csv else markdown(df))
    paired = paired_rows(entries) if len(entries) > 1 else []
    if paired and not as_csv:
        click.echo("\nPaired bootstrap over subjects (95% intervals):\n")
        click.echo(paired_markdown(paired))
    if not as_csv:
        click.echo("\n" + targets.markdown(targets.targets(entries, paired), protocols.pop()))
    if html_path is not None:
        with atomic_path(html_path, overwrite=True) as tmp:
            tmp.write_text(leaderboard_page(entries, df, db, paired), "utf-8")
        message(f"leaderboard page: {html_path}")


@eval_group.command("report")
@click.argument("results_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@database_options
@click.option("--model", "model_path", type=click.Path(dir_okay=False),
              help="A model file (gem3d train) to draw the manifold of.")  # fmt: skip
@click.option("--examples", type=click.IntRange(min=1), default=3, show_default=True,
              help="Videos shown per featured method.")  # fmt: skip
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="The report's folder (index.html and its pictures).")  # fmt: skip
def report_command(
    results_files: tuple[str, ...], db: str, key_path: str | None, subjects: str | None,
    model_path: str | None, examples: int, output: str,
) -> None:  # fmt: skip
    """Write an HTML report of the rescored submissions: leaderboard, plots, edits."""
    key = _open_key(key_path)
    model = read_model(model_path) if model_path else None
    try:
        with GemFile(db, ("database",)) as f:
            with progress(total=len(results_files) + 1, desc="report", unit="step") as bar:
                entries, cache = [], {}
                for p in results_files:
                    entries.append(check_submission(p, f, key, cache, subjects))
                    bar.update(1)
                index = write_report(output, entries, f, model=model, examples=examples)
                bar.update(1)
    except (ResultsError, AnswerKeyError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(str(index))
