"""`gem3d eval`: accuracy against ground truth, and speed benchmarks, per pipeline stage."""

from __future__ import annotations

import importlib
import inspect
import json
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import click

# stage -> module with `run(**options) -> dict`, `format_report(result) -> str` and
# `headline(result) -> list[dict]` (rows of figure, value, target, ratio, met)
BENCHMARKS = {
    "build": "gem3d.eval.bench_build",
    "capture": "gem3d.eval.bench_capture",
    "dataset": "gem3d.eval.bench_dataset",
    "edit": "gem3d.eval.bench_edit",
    "embed": "gem3d.eval.bench_embed",
    "recognize": "gem3d.eval.bench_recognize",
    "registration": "gem3d.eval.bench_registration",
    "render": "gem3d.eval.bench_render",
    "transfer": "gem3d.eval.bench_transfer",
}
TABLE_COLUMNS = ("stage", "figure", "value", "target", "ratio", "met")
DEFAULT_REPEAT = 3  # timed repetitions of a single stage's benchmark
ACCURACY = {
    "capture": "gem3d.eval.accuracy_capture",
    "registration": "gem3d.eval.accuracy_registration",
    "scans": "gem3d.eval.accuracy_scans",
}


def _run(module: ModuleType, run: Callable[..., dict], as_json: bool, **options) -> None:
    """Run a stage's report and print it (JSON, or the module's text form); a ValueError (e.g.
    a database with nothing to score) is one line, no traceback."""
    try:
        result = run(**options)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(json.dumps(result, indent=2) if as_json else module.format_report(result))


def _one_line(exc: BaseException) -> str:
    """An exception as one line: its type, and its message's first and last lines (a failed
    subprocess's message ends with the error it died of)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    text = lines[0] if len(lines) == 1 else f"{lines[0]} ... {lines[-1]}"
    return f"{type(exc).__name__}: {text}"


def stage_rows(stage: str, options: dict) -> list[dict]:
    """One stage's headline rows, each with "stage"; if its benchmark (or its headline) raises,
    one row saying so, with "error" set, so that the other stages still run."""
    try:
        module = importlib.import_module(BENCHMARKS[stage])
        rows = module.headline(module.run(**options))
    except Exception as exc:  # noqa: BLE001 - any failure of one stage is reported, not raised
        message = _one_line(exc)
        rows = [{"figure": "benchmark", "value": f"failed: {message}", "target": "",
                 "ratio": "", "met": None, "error": message}]  # fmt: skip
    return [{"stage": stage, **row} for row in rows]


def _cell(row: dict, column: str) -> str:
    value = row[column]
    if column == "met":
        value = {True: "met", False: "MISSED", None: ""}[value]
    return " ".join(str(value).split()).replace("|", "\\|")


def markdown_table(rows: list[dict]) -> str:
    """The rows as a Markdown table: stage | figure | value | target | ratio | met."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    lines += ["| " + " | ".join(_cell(row, c) for c in TABLE_COLUMNS) + " |" for row in rows]
    return "\n".join(lines)


def bench_all(options: dict) -> tuple[list[dict], float]:
    """Every stage's headline rows, in BENCHMARKS' order, and the seconds the whole run took;
    progress on stderr."""
    start = time.perf_counter()
    rows: list[dict] = []
    for k, stage in enumerate(BENCHMARKS, 1):
        click.echo(f"[{k}/{len(BENCHMARKS)}] {stage} benchmark ...", err=True)
        began = time.perf_counter()
        found = stage_rows(stage, options)
        status = "failed" if any("error" in row for row in found) else "done"
        click.echo(f"[{k}/{len(BENCHMARKS)}] {stage}: {status} in "
                   f"{time.perf_counter() - began:.1f} s", err=True)  # fmt: skip
        rows += found
    return rows, time.perf_counter() - start


@click.group("eval")
def eval_group() -> None:
    """Score the pipeline's stages: accuracy against ground truth, and speed."""


@eval_group.command()
@click.argument("stage", required=False, type=click.Choice(sorted(BENCHMARKS)))
@click.option(
    "--repeat",
    type=int,
    help=f"Timed repetitions [default: {DEFAULT_REPEAT} for one STAGE; for all, each "
    "benchmark's own].",
)
@click.option("--json", "as_json", is_flag=True, help="Results as JSON.")
@click.pass_context
def bench(ctx: click.Context, stage: str | None, repeat: int | None, as_json: bool) -> None:
    """Time STAGE and report the ratio against a baseline measured in the same run.

    Without STAGE, run every stage's benchmark and print one table of their headline figures
    (value, target, ratio to the baseline, whether the target is met); exits 1 if any failed.
    """
    if stage is not None:
        module = importlib.import_module(BENCHMARKS[stage])
        _run(module, module.run, as_json, repeat=DEFAULT_REPEAT if repeat is None else repeat)
        return
    rows, seconds = bench_all({} if repeat is None else {"repeat": repeat})
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        click.echo(f"total: {seconds:.1f} s", err=True)
    else:
        click.echo(markdown_table(rows))
        click.echo(f"\ntotal: {seconds:.1f} s for {len(BENCHMARKS)} stages")
    failed = sorted({row["stage"] for row in rows if "error" in row})
    if failed:
        click.echo(f"failed: {', '.join(failed)}", err=True)
        ctx.exit(1)


def _seed_list(ctx: click.Context, param: click.Parameter, value: str | None) -> list[int]:
    """--seeds 0,1,2 -> [0, 1, 2]."""
    if value is None:
        return []
    try:
        return [int(x) for x in value.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"{value!r} is not a comma-separated list of integers") from None


def _entry(module: ModuleType, name: str, stage: str, what: str, hint: str) -> Callable[..., dict]:
    """The stage module's function `name`, or a usage error saying the stage has none."""
    if not hasattr(module, name):
        raise click.BadParameter(f"stage {stage!r} {what}", param_hint=hint)
    return getattr(module, name)


@eval_group.command()
@click.argument("stage")
@click.argument("databases", nargs=-1, type=click.Path(exists=True, dir_okay=False))
@click.option("--seed", type=int, help="Seed of the synthetic data.  [default: 0]")
@click.option(
    "--seeds",
    callback=_seed_list,
    help="Several seeds, comma-separated (0,1,2): each scored, and the spread.",
)
@click.option("--json", "as_json", is_flag=True, help="Results as JSON.")
@click.option(
    "--figures",
    type=click.Path(file_okay=False),
    help="Also write the stage's figures (PNG) into this folder.",
)
def accuracy(
    stage: str,
    databases: tuple[str, ...],
    seed: int | None,
    seeds: list[int],
    as_json: bool,
    figures: str | None,
) -> None:
    """Measure STAGE against the simulator's ground truth.

    Without DATABASES, synthesise data of --seed (or of each of --seeds) and score it; with
    DATABASES (registration), score those built databases' every video and frame against the
    ground truth they carry, and with two or more the spread between them. With DATABASES of
    scans (scans), report each scanned video's fit residuals against its own scans and
    landmarks, ground truth or not (and its errors against the truth where it has some).
    """
    if stage not in ACCURACY:
        known = ", ".join(sorted(ACCURACY)) or "none yet (capture and registration add theirs)"
        raise click.BadParameter(f"unknown stage {stage!r}; available: {known}", param_hint="STAGE")
    module = importlib.import_module(ACCURACY[stage])
    if databases and (seed is not None or seeds):
        raise click.BadParameter("a database is scored as built: no seed", param_hint="--seed")
    if seed is not None and seeds:
        raise click.BadParameter("give --seed or --seeds, not both", param_hint="--seeds")
    if databases:
        run = _entry(module, "run_databases", stage, "scores no database", "DATABASES")
        options: dict = {"databases": [Path(d) for d in databases]}
    elif seeds:
        run = _entry(module, "run_seeds", stage, "has no --seeds form", "--seeds")
        options = {"seeds": seeds}
    else:
        run, options = module.run, {"seed": 0 if seed is None else seed}
    if figures is not None:
        if "figures" not in inspect.signature(run).parameters:
            raise click.BadParameter(f"stage {stage!r} draws no figures", param_hint="--figures")
        options["figures"] = Path(figures)
    _run(module, run, as_json, **options)
