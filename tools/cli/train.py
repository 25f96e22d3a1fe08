"""`gem3d train DB -o model.h5`: the generalized expression manifold of a fold's subjects."""

from __future__ import annotations

from typing import Any

import click

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.tools.manifold.model_file import write_model
from gem3d.tools.manifold.training import TrainingParams, train

from .options import message, output_option, progress

DEFAULTS = TrainingParams()


def training_subjects(
    f: GemFile, split: str | None, fold: str | None, holdout: str | None
) -> list[str]:
    """The training subjects a split's fold or a holdout list leaves."""
    if (split is None) == (holdout is None):
        raise click.UsageError("give either --split NAME --fold FOLD or --holdout S1[,S2...]")
    if holdout is not None:
        held = [s.strip() for s in holdout.split(",") if s.strip()]
        unknown = [s for s in held if s not in f.subjects]
        if unknown or not held:
            known = ", ".join(sorted(f.subjects))
            raise click.BadParameter(
                f"{f.path}: no subject {unknown[0] if unknown else holdout!r} (subjects: {known})",
                param_hint="--holdout",
            )
        subjects = [s for s in sorted(f.subjects) if s not in held]
    else:
        if fold is None:
            raise click.UsageError("--split needs --fold FOLD")
        path = f"splits/{split}/{fold}/train"
        if path not in f.h5:
            raise GemFileError(f.path, f"no fold {fold!r} in split {split!r}", f"/{path}")
        subjects = sorted(f[path][()])
    if not subjects:
        raise click.BadParameter("no subject is left to train on", param_hint="--holdout")
    return subjects


@click.command("train")
@click.argument("db", type=click.Path(dir_okay=False))
@output_option
@click.option("--split", help="Train on this split's fold (with --fold).")
@click.option("--fold", help="The fold of --split whose training subjects are used.")
@click.option("--holdout", metavar="S1[,S2...]", help="Train on every subject but these.")
@click.option(
    "--sigma",
    type=float,
    default=DEFAULTS.sigma,
    show_default=True,
    help="Temporal weight of deformation transfer, relative to mean diag(Am'Am).",
)
@click.option(
    "--length",
    type=int,
    default=DEFAULTS.length,
    show_default=True,
    help="Points each training video is resampled to.",
)
@click.option(
    "--neighbors",
    type=int,
    default=DEFAULTS.n_neighbors,
    show_default=True,
    help="k of the geodesic neighbour graph.",
)
@click.option(
    "--components",
    type=int,
    default=DEFAULTS.n_components,
    show_default=True,
    help="Principal components distances are taken in (0: none).",
)
@click.option(
    "--clusters",
    type=int,
    default=DEFAULTS.n_clusters,
    show_default=True,
    help="K-means clusters of the probabilistic model.",
)
@click.option(
    "--seed",
    type=int,
    default=DEFAULTS.seed,
    show_default=True,
    help="Seed of K-means and the PCA.",
)
def train_command(
    db: str,
    output: str,
    split: str | None,
    fold: str | None,
    holdout: str | None,
    sigma: float,
    length: int,
    neighbors: int,
    components: int,
    clusters: int,
    seed: int,
) -> None:
    """Train the generalized expression manifold on DB's training subjects (paper Sec. 4-5.1).

    The standard model averages the training subjects' neutrals; every training video's
    local deformation is transferred onto it, resampled, embedded by Lipschitz embedding with
    geodesic distance, and the probabilistic model is learned on that manifold. Held-out
    subjects are never read.
    """
    params = TrainingParams(
        sigma=sigma, length=length, n_neighbors=neighbors,
        n_components=components or None, n_clusters=clusters, seed=seed,
    )  # fmt: skip
    with GemFile(db, ("database",)) as f:
        subjects = training_subjects(f, split, fold, holdout)
        message(f"training on {len(subjects)} subjects: {', '.join(subjects)}")
        bars: dict[str, Any] = {}

        def step(stage: str, done: int, total: int) -> None:
            if stage not in bars:
                bars[stage] = progress(total=total, desc=stage, unit="video" if total > 1 else "")
            bars[stage].update(done - bars[stage].n)

        try:
            trained = train(f, subjects, params, progress=step)
        except ValueError as exc:
            raise click.ClickException(f"{db}: {exc}") from None
        finally:
            for bar in bars.values():
                bar.close()
        trained.split, trained.fold = split, fold
        parts = getattr(trained.embedding, "n_parts_", 1)
        if parts > 1:
            message(
                f"the {params.n_neighbors}-nearest-neighbour graph fell into {parts} parts, "
                "joined at their nearest points (as Isomap does); more training subjects or "
                "a larger n_neighbors keep it whole"
            )
        content_id = write_model(output, trained, f)
    message(
        f"wrote {output} ({len(trained.videos)} videos, {len(trained.embedding.embedding_)}"
        f" points, {params.n_clusters} clusters, solver {trained.solver}, {content_id[:19]})"
    )
