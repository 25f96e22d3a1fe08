"""`gem3d demo`: the main job on the embedded default, end to end, as far as it exists."""

from __future__ import annotations

import shutil
from pathlib import Path

import click

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.errors import Severity
from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.dataset.summary import frames_table, summary
from gem3d.dataset.validate import validate_isolated
from gem3d.eval import targets
from gem3d.eval.leaderboard import leaderboard_page, markdown, paired_markdown, paired_rows, table
from gem3d.eval.methods import METHODS
from gem3d.eval.protocols import protocol
from gem3d.eval.report import write_report
from gem3d.eval.run import FoldError, parts_folder, run_protocol
from gem3d.tools.build.database import build
from gem3d.tools.build.workers import job_runner
from gem3d.tools.capture.captures_file import decode_video, simulate_captures
from gem3d.tools.edit.edit_file import write_edit_folder
from gem3d.tools.edit.editor import EditParams, edit_video
from gem3d.tools.edit.mapping import swap_map
from gem3d.tools.face.overlay import depth_overlay
from gem3d.tools.manifold.figure import manifold_image
from gem3d.tools.manifold.model_file import read_model, write_model
from gem3d.tools.manifold.training import train
from gem3d.tools.recognize.recognizer import recognize_video
from gem3d.tools.synth import population
from gem3d.tools.synth.preview import contact_sheet
from gem3d.tools.synth.stats import realism_report
from gem3d.tools.synth.subjects_file import write_subjects

from .build import Bars
from .build import summary as build_summary
from .evaluate import check_submission
from .export import fit_picture
from .info import render_summary
from .options import message, progress, seed_option

#: the paper's method and the baselines (its ablations: `gem3d eval run --method NAME`)
DEMO_METHODS = ("gem3d", "nn-raw", "pca-linear")


def _check(path: Path) -> None:
    issues = validate_isolated(path)
    for issue in issues:
        message(str(issue))
    errors = [i for i in issues if i.severity is Severity.ERROR]
    if errors:
        raise click.ClickException(f"{path}: {len(errors)} validation errors")
    message(f"{path}: valid")


def decode_summary(captures: Path, overlay: Path) -> str:
    """Decode every video; save the middle frame of the first one as an overlay image."""
    lines = [f"{'video':34s} {'frames':>6s} {'with geometry':>13s} {'points/frame':>12s}"]
    with GemFile(captures) as f:
        for i, vid in enumerate(f.videos):
            frames = list(decode_video(f, vid))
            ok = [x for x in frames if x.ok]
            mean = sum(len(x.points) for x in ok) / max(len(ok), 1)
            lines.append(f"{vid:34s} {len(frames):6d} {len(ok):13d} {mean:12.0f}")
            if i == 0:
                middle = frames[len(frames) // 2]
                write_png(
                    overlay, depth_overlay(middle.texture, middle.pixels, middle.points[:, 2])
                )
    message(f"decoded texture with its range points coloured by depth: {overlay}")
    return "\n".join(lines)


@click.command()
@click.option("--out", type=click.Path(file_okay=False), default="demo-output", show_default=True)
@click.option("--preset", type=click.Choice(["quick", "paper"]), default="quick", show_default=True,
              help="quick: 4 subjects, short videos; paper: the paper's 6 subjects.")  # fmt: skip
@seed_option
def demo(out: str, preset: str, seed: int) -> None:
    """Synthesise the quick preset (contact sheet, realism figures), film it with the
    simulated scanner, decode the captures (texture with range points by depth), build the
    database from them (registration, two workers), validate and summarise it, and train the
    generalized expression manifold with one subject held out (model file, manifold plot),
    and edit the held-out video it recognises most surely to another expression (Eq. 7; an
    edit file and a GIF); then score the paper's method and the baselines
    leave-one-subject-out, print the leaderboard and write its page and the report.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    plan = population.Plan(population.PRESETS[preset], seed)
    subjects, captures = folder / "subjects.h5", folder / "captures.h5"
    database, sheet = folder / "database.h5", folder / "contact-sheet.png"
    for path in (subjects, captures, database):
        path.unlink(missing_ok=True)
    with progress(total=plan.n_videos(), desc="synthesising", unit="video") as bar:
        write_subjects(subjects, plan, progress=bar.update)
    _check(subjects)
    write_png(sheet, contact_sheet(subjects))
    message(f"contact sheet (subjects x expressions at apex): {sheet}")
    click.echo(realism_report(subjects).format())
    with progress(total=plan.n_videos(), desc="filming", unit="video") as bar:
        simulate_captures(subjects, captures, progress=bar.update)
    _check(captures)
    click.echo("")
    click.echo(decode_summary(captures, folder / "decoded-points.png"))
    bars = Bars()
    try:
        report = build(captures, database, workers_count=2, events=bars)
    finally:
        bars.close()
    for line in build_summary(report):
        message(line)
    _check(database)
    fitted = folder / "registered-fit.png"
    with GemFile(database) as f:
        first = next(iter(f.videos))
        write_png(
            fitted, fit_picture(f, first, int(f.video(first)["labels"].attrs["apex_frame"]))[0]
        )
        message(f"fitted coarse mesh and tracked points of {first} at its apex: {fitted}")
        click.echo("")
        click.echo(render_summary(summary(f), frames_table(f)))
        click.echo("")
        click.echo(train_summary(f, folder))
        click.echo(edit_summary(f, folder))
    click.echo("")
    click.echo(evaluation_summary(database, subjects, folder))


def evaluation_summary(database: Path, subjects: Path, folder: Path) -> str:
    """Leave-one-subject-out: the paper's method and the baselines run (two workers), rescored
    (the edits against the truth of the `subjects` file the database was built from), ranked;
    the leaderboard page and the report written. Returns the leaderboard."""
    results = folder / "results"
    if results.exists():
        shutil.rmtree(results)
    with GemFile(database) as f:
        drawn = protocol(f, "loso")
    paths: list[Path] = []
    bar = None

    def on_event(event: tuple) -> None:
        if event[0] in ("done", "reused") and bar is not None:
            bar.update(1)

    with job_runner(None, 2, on_event) as run:  # one pool of two workers for every method
        for name, cls in ((n, METHODS[n]) for n in DEMO_METHODS if n in METHODS):
            paths.append(results / f"{name}.json")
            with progress(total=len(drawn.folds), desc=f"eval {name}", unit="fold") as bar:
                try:
                    run_protocol(database, cls(), name, drawn, paths[-1], runner=run,
                                 on_event=on_event)  # fmt: skip
                except FoldError as exc:
                    message(f"not on the leaderboard: {exc}")
                    shutil.rmtree(parts_folder(paths.pop()), ignore_errors=True)
    if not paths:
        return "no method ran through the protocol: nothing to rank"
    report, page = folder / "report", folder / "leaderboard.html"
    if report.exists():
        shutil.rmtree(report)
    with GemFile(database) as f:
        cache: dict = {}
        entries = [check_submission(str(p), f, None, cache, str(subjects)) for p in paths]
        df = table(entries)
        paired = paired_rows(entries)
        with atomic_path(page, overwrite=True) as tmp:
            tmp.write_text(leaderboard_page(entries, df, str(database), paired), "utf-8")
        with progress(total=1, desc="report", unit="page") as bar:
            index = write_report(report, entries, f, model=read_model(folder / "model.h5"))
            bar.update(1)
    message(f"leaderboard page: {page}")
    message(f"report: {index}")
    return (
        f"Leaderboard, leave-one-subject-out on {database} ({len(drawn.folds)} folds):\n\n"
        f"{markdown(df)}\n\nPaired bootstrap over subjects (95% intervals):\n\n"
        f"{paired_markdown(paired)}\n\n"
        f"{targets.markdown(targets.targets(entries, paired), drawn.name)}\n\nreport: {index}"
    )


def edit_summary(f: GemFile, folder: Path) -> str:
    """Edit the held-out subject's most confidently recognised basic video to another
    expression (Eq. 7: its expression and the other swapped); save the edit and its GIF."""
    model = read_model(folder / "model.h5")
    held = [v for v in sorted(f.videos) if f.video(v).subject in model.held_out]
    peaks = {}
    for vid in held:
        video = f.video(vid)
        if video.attrs.get("kind") == "basic":
            posterior, _ = recognize_video(f, vid, model)
            peaks[vid] = float(posterior[:, EXPRESSIONS.index(video.expression)].max())
    video = max(peaks, key=peaks.get)
    source = f.video(video).expression
    target = "sadness" if source == "anger" else "anger"
    out = folder / "edit"
    if out.exists():
        shutil.rmtree(out)
    mapping = swap_map(f"{source}={target}", 0.5)
    with progress(total=1, desc="editing", unit="video") as bar:
        edited = edit_video(f, video, model, mapping)
        with GemFile(folder / "model.h5") as m:
            write_edit_folder(out, edited, f, m.content_id, mapping, EditParams(), frames=False)
        bar.update(1)
    side = ", ".join(str(out / n) for n in ("edit.gif", "edit.mp4") if (out / n).exists())
    message(f"{video} edited to {target}, input | edited mesh | edited image: {side}")
    return (
        f"edited {video} ({source} -> {target}, gamma 0.5; the held-out video recognised most"
        f" surely, peak p({source}) {peaks[video]:.2f}): F fired on {int(edited.fired.sum())} of"
        f" {len(edited.fired)} frames; GIF {out / 'edit.gif'}"
    )


def train_summary(f: GemFile, folder: Path) -> str:
    """Train the manifold with the last subject held out; save the model and its plot."""
    model, picture = folder / "model.h5", folder / "manifold.png"
    model.unlink(missing_ok=True)
    held_out = sorted(f.subjects)[-1]
    subjects = [s for s in sorted(f.subjects) if s != held_out]
    with progress(total=1, desc="training", unit="video") as bar:

        def step(stage: str, done: int, total: int) -> None:
            if stage == "transfer":
                bar.total = total
                bar.update(done - bar.n)

        trained = train(f, subjects, progress=step)
    write_model(model, trained, f)
    _check(model)
    write_png(picture, manifold_image(trained))
    message(f"the generalized expression manifold on three of its six axes: {picture}")
    return (
        f"trained {model} on {', '.join(subjects)} ({held_out} held out): "
        f"{len(trained.videos)} videos, {len(trained.embedding.embedding_)} embedded points, "
        f"{trained.params.n_clusters} clusters"
    )
