"""`gem3d eval`: accuracy against ground truth, and speed benchmarks, per pipeline stage."""

from __future__ import annotations

import importlib
import inspect
import json
from pathlib import Path

import click

# stage -> module with `run(**options) -> dict` and `format_report(result) -> str`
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
ACCURACY = {
    "capture": "gem3d.eval.accuracy_capture",
    "registration": "gem3d.eval.accuracy_registration",
    "scans": "gem3d.eval.accuracy_scans",
}


def _run(table: dict[str, str], stage: str, as_json: bool, **options) -> None:
    module = importlib.import_module(table[stage])
    result = module.run(**options)
    click.echo(json.dumps(result, indent=2) if as_json else module.format_report(result))


@click.group("eval")
def eval_group() -> None:
    """Score the pipeline's stages: accuracy against ground truth, and speed."""


@eval_group.command()
@click.argument("stage", type=click.Choice(sorted(BENCHMARKS)))
@click.option("--repeat", type=int, default=3, show_default=True, help="Timed repetitions.")
@click.option("--json", "as_json", is_flag=True, help="Results as JSON.")
def bench(stage: str, repeat: int, as_json: bool) -> None:
    """Time STAGE and report the ratio against a baseline measured in the same run."""
    _run(BENCHMARKS, stage, as_json, repeat=repeat)


@eval_group.command()
@click.argument("stage")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the synthetic data.")
@click.option("--json", "as_json", is_flag=True, help="Results as JSON.")
@click.option(
    "--figures",
    type=click.Path(file_okay=False),
    help="Also write the stage's figures (PNG) into this folder.",
)
def accuracy(stage: str, seed: int, as_json: bool, figures: str | None) -> None:
    """Measure STAGE against the simulator's ground truth."""
    if stage not in ACCURACY:
        known = ", ".join(sorted(ACCURACY)) or "none yet (capture and registration add theirs)"
        raise click.BadParameter(f"unknown stage {stage!r}; available: {known}", param_hint="STAGE")
    options = {"seed": seed}
    if figures is not None:
        run = importlib.import_module(ACCURACY[stage]).run
        if "figures" not in inspect.signature(run).parameters:
            raise click.BadParameter(f"stage {stage!r} draws no figures", param_hint="--figures")
        options["figures"] = Path(figures)
    _run(ACCURACY, stage, as_json, **options)
