"""`gem3d build SOURCE -o DB`: register every video of a captures file or a folder of scans and
write a complete database."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import click

from gem3d.dataset.atomic import OutputError
from gem3d.dataset.errors import GemFileError
from gem3d.tools.build import consensus as agreed_neutrals
from gem3d.tools.build import neutral_scans
from gem3d.tools.build.database import BuildReport, VideoOutcome, build
from gem3d.tools.build.shards import shard_folder
from gem3d.tools.build.workers import ClusterError, require_dask
from gem3d.tools.capture.landmark_sets import CONVENTIONS
from gem3d.tools.capture.scan_units import FACTORS

from . import signals
from .options import is_quiet, message, output_option, progress

#: Flags the summary names the videos of (the rest it counts): wrong input a user must fix.
NAMED_REASONS = ("implausible_landmarks",)


class Bars:
    """Progress bars from build events: one per video (frames), one overall (videos)."""

    def __init__(self) -> None:
        self.overall: Any = None  # drawn once the source is checked and its videos counted
        self.videos: dict[str, Any] = {}
        self.slots: dict[str, int] = {}  # screen line of each running video's bar

    def __call__(self, event: tuple) -> None:
        kind = event[0]
        if kind == "plan":
            _, n_videos, notes = event
            if notes is not None:
                message(
                    f"annotations from {notes.path}: first-frame points of "
                    f"{len(notes.feature_points)} videos, {len(notes.neutrals)} neutral meshes"
                    + (f", a population of {len(notes.population)}" if notes.population else "")
                )
            self.overall = progress(total=n_videos, desc="videos", unit="video", position=0)
        elif kind == "video":
            _, vid, n_frames = event
            if vid in self.videos:  # started again (a Dask worker lost mid-video): a new bar
                self.videos.pop(vid).close()
                self.slots.pop(vid)
            if not self.videos:
                self.overall.set_postfix_str("")  # the first-frame fits are done
            taken = set(self.slots.values())
            slot = self.slots[vid] = next(i for i in range(1, len(taken) + 2) if i not in taken)
            self.videos[vid] = progress(
                total=n_frames, desc=vid, unit="frame", leave=False, position=slot
            )
        elif kind == "frames":
            _, vid, n = event
            if vid in self.videos:
                self.videos[vid].update(n)
        elif kind == "done":
            outcome: VideoOutcome = event[1]
            bar = self.videos.pop(outcome.video_id, None)
            self.slots.pop(outcome.video_id, None)
            if bar is not None:
                bar.close()
            if outcome.skipped:
                self.overall.write(f"skipped {outcome.video_id}: {outcome.skipped}")
            elif outcome.messages and not is_quiet():
                for line in outcome.messages:
                    if not line.endswith(": first_frame"):  # every video has one; summary counts it
                        self.overall.write(f"{outcome.video_id}: {line}")
            self.overall.update(1)
        elif kind == "reference":
            _, done, n = event
            self.overall.set_postfix_str(f"neutrals: first frames {done}/{n}")
        elif kind == "neutral":
            _, done, n = event
            self.overall.set_postfix_str(f"neutrals: Neutral folders {done}/{n}")
        elif kind == "assemble":
            self.overall.set_postfix_str(f"assembling {event[1]} shards")

    def close(self) -> None:
        for bar in self.videos.values():
            bar.close()
        if self.overall is not None:
            self.overall.close()


def kept_shards(output: str) -> str | None:
    """What a stopped build leaves for --resume ("N videos kept, ..."), or None when it
    leaves nothing worth resuming (no shard, no subject's consensus or Neutral folder's fit:
    its folder is removed)."""
    folder = shard_folder(output)
    if not folder.is_dir():
        return None
    n = len(list(folder.glob("*.h5")))
    agreed, scanned = folder / agreed_neutrals.FILE, folder / neutral_scans.FILE
    fitted = (agreed.is_file() and agreed_neutrals.read_consensus(agreed)) or (
        scanned.is_file() and neutral_scans.read_neutral_scans(scanned)
    )
    if not n and not fitted:
        shutil.rmtree(folder)
        return None
    return f"{n} video{'' if n == 1 else 's'} kept, continue with --resume"


def stopped(output: str, exc: BaseException) -> BaseException:
    """An interrupt or a full disk as one line naming OUTPUT and what was kept."""
    if signals.received() is not None:
        kept = kept_shards(output)
        note = f"interrupted; {kept}" if kept else signals.NOTHING_WRITTEN
        return signals.Interrupted(signals.received(), note)
    assert isinstance(exc, OutputError)
    kept = kept_shards(output)
    return OutputError(Path(output), exc.reason + (f"; {kept}" if kept else ""), code=exc.errno)


def summary(report: BuildReport) -> list[str]:
    """The lines the build ends with: what was written, flagged frames per reason, skips."""
    lines = [
        f"wrote {report.output} ({len(report.built) + len(report.reused)} videos, "
        f"{len(report.subjects)} subjects, {report.content_id[:19]}) in {report.seconds:.1f} s"
    ]
    if report.reused:
        lines.append(f"resumed: {len(report.reused)} videos from earlier shards")
    if report.flagged:
        counts = ", ".join(f"{name} {n}" for name, n in report.flagged.items())
        lines.append(f"flagged frames: {counts}")
        for name in NAMED_REASONS:
            vids = report.flagged_videos.get(name, [])
            if vids:
                more = f" and {len(vids) - 5} more" if len(vids) > 5 else ""
                lines.append(f"{name} in {', '.join(vids[:5])}{more} (their frames say why)")
    else:
        lines.append("flagged frames: none")
    for vid, why in report.skipped.items():
        lines.append(f"skipped {vid}: {why}")
    if report.shards is not None:
        lines.append(f"kept the shards in {report.shards}")
    else:
        lines.append("removed the shards folder")
    return lines


def scan_reading(source: str, units: str | None, landmark_set: str) -> Any:
    """The registration parameters of --units and --landmarks (`ScanOptions`; None: the
    defaults); UsageError when given for a source that is not a folder of scans."""
    if units is None and landmark_set == "auto":
        return None
    if not Path(source).is_dir():
        raise click.UsageError("--units and --landmarks are for a folder of scans")
    from gem3d.tools.register.scanned_video import ScanOptions

    return ScanOptions(units=units, landmarks=landmark_set)


@click.command("build")
@click.argument("source", metavar="SOURCE", type=click.Path())
@output_option
@click.option(
    "--workers", type=click.IntRange(min=1), default=1, show_default=True,
    help="Videos registered at once, in local processes (one BLAS thread each).",
)  # fmt: skip
@click.option(
    "--scheduler", metavar="ADDRESS", help="Run the videos on this Dask distributed scheduler."
)
@click.option(
    "--resume", is_flag=True,
    help="Finish a killed build: redo only missing shards (the same source and options only).",
)  # fmt: skip
@click.option("--keep-shards", is_flag=True, help="Keep DB.shards/ after assembling.")
@click.option(
    "--annotations", metavar="DIR", type=click.Path(),
    help="Hand annotations: VIDEO.json first-frame points, SUBJECT.obj|.ply neutral meshes,"
    " population/ meshes for the shape model.",
)  # fmt: skip
@click.option(
    "--consensus/--no-consensus", default=True, show_default=True,
    help="Start a subject's videos (two or more) from the neutral their first frames agree"
    " on, or each from its own first frame.",
)  # fmt: skip
@click.option(
    "--units", type=click.Choice(list(FACTORS)), default=None,
    help="Scans: the unit of the scans and landmarks, converted to mm on read (default: mm,"
    " and a scan that looks like m or cm is refused).",
)  # fmt: skip
@click.option(
    "--landmarks", "landmark_set", type=click.Choice(["auto", *CONVENTIONS]), default="auto",
    show_default=True,
    help="Scans: the landmark files' convention (iBUG-68 as 68 'x y z' lines or menpo LJSON,"
    " BU-4DFE's 83 points, gem3d's 22 named points); auto tells it from each file.",
)  # fmt: skip
def build_command(
    source: str,
    output: str,
    workers: int,
    scheduler: str | None,
    resume: bool,
    keep_shards: bool,
    annotations: str | None,
    consensus: bool,
    units: str | None,
    landmark_set: str,
) -> None:
    """Register every video of SOURCE (fit, pose, label) into a database.

    SOURCE is a captures file (decoded, smoothed, tracked, fitted) or a folder of per-frame
    scans of another scanner, SUBJECT/EXPRESSION/NNNN.ply|.obj|.wrl (with images and a camera,
    with 3D landmarks, or already in the generic model's topology). Each finished video goes
    to its own shard in OUTPUT.shards/; the database is assembled from the shards when all are
    done, and appears at OUTPUT only when complete.

    --annotations DIR adds a lab's hand annotations: VIDEO.json, a captured video's 22
    first-frame feature points (instead of the captures' own); SUBJECT.obj|.ply, a subject's
    neutral coarse mesh fitted by hand, which every video of the subject starts from;
    population/*.obj|.ply, neutral meshes of other faces to learn the neutral shape model
    from (instead of the synthetic population's).

    A scans folder's SUBJECT/Neutral/ (one frame or more of the subject's neutral face, any
    layout) is no video: it is fitted first, and every video of the subject starts from it
    and has its intensity measured against it (neutral source neutral_scan).

    Without a hand-fitted neutral or a Neutral folder, the videos of a subject filmed more
    than once start from the neutral their reference frames agree on: each is fitted alone
    first, and the fits are aligned and averaged (--no-consensus: each video from its own).

    Scans and landmarks are in mm unless --units says m or cm (each frame is checked against
    a face's size: a scan that looks like metres is refused, naming it). Landmarks may be
    gem3d's 22 named points, iBUG-68 (68 'x y z' lines, or menpo LJSON) or BU-4DFE's 83
    points, mapped to the 22 by the tables of gem3d.tools.capture.landmark_sets.
    """
    if scheduler is not None and workers != 1:
        raise click.UsageError("give either --workers or --scheduler, not both")
    params = scan_reading(source, units, landmark_set)
    try:
        if scheduler is not None:
            require_dask()
    except ClusterError as exc:
        raise click.ClickException(str(exc)) from None
    bars = Bars()
    try:
        report = build(
            source, output, workers_count=workers, scheduler=scheduler, resume=resume,
            keep_shards=keep_shards, annotations=annotations, consensus=consensus,
            params=params, events=bars,
        )  # fmt: skip
    except ClusterError as exc:
        raise click.ClickException(str(exc)) from None
    except BaseException as exc:
        if signals.received() is None and not (isinstance(exc, OutputError) and exc.no_space):
            if isinstance(exc, GemFileError):  # e.g. a Neutral folder that gives no neutral
                kept_shards(output)  # a shards folder with nothing to resume goes
            raise
        raise stopped(output, exc) from None
    finally:
        bars.close()
    for line in summary(report):
        message(line)
