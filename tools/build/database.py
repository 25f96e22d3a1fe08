"""Building a database: register every video into a shard, assemble the shards.

The source is a captures file (structured-light raw fields) or a folder of per-frame scans of
another scanner (`gem3d.tools.capture.scans`); `gem3d.tools.build.sources` hides which. Videos are
independent. Each is registered and written to its own shard (`<DB>.shards/<video>.h5`,
atomically) by a worker that opens the source itself, so a worker holds one registered video
at a time and a kill never corrupts finished work. The database is then assembled from the
shards into a temporary file, validated in full and renamed into place only when valid
(`gem3d.tools.build.checks`, which also checks the source before the first video);
`resume=True` redoes only the videos whose shard is missing, and only when the shards folder
records the same source and parameters (`gem3d.tools.build.identity`). Before that, the
subjects of a scans folder with a Neutral folder have it fitted into their neutral
(`gem3d.tools.build.neutral_scans`), and, with the default registration, every other fitted
video's reference frame is fitted alone and each subject's fits agree on the neutral its
videos start from (`gem3d.tools.build.consensus`); both are kept in the shards folder for a
resume. The same workers (one pool of local processes, or the Dask cluster) fit the neutrals
and the reference frames, then register the videos, the longest first.

A build gives the same bytes (and content id) whatever runs it: in this process, in local
workers or on Dask, every process computes with one BLAS/OpenMP thread (`workers`), the
consensus neutrals are averaged in video order and the database is assembled in the source's
order, never in the order the videos finished.

Progress goes to an optional event sink, as tuples: ``("plan", n_videos, annotations)`` once
the source (opened once, to check, plan and assemble) and the annotations are checked,
``("neutral", done, n_subjects)`` as each Neutral folder is fitted,
``("reference", done, n_videos)`` as each reference frame is fitted (the consensus),
``("video", video_id, n_frames)`` when a video starts, ``("frames", video_id, n)`` as frames
get done, ``("done", VideoOutcome)`` when it is finished or skipped, ``("assemble", n_shards)``.
"""

from __future__ import annotations

import inspect
import os
import shutil
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import current_schema
from gem3d.dataset.splits import leave_one_subject_out
from gem3d.dataset.writer import create
from gem3d.tools.register.annotations import Annotations
from gem3d.tools.register.registered import RegisteredVideo

from . import checks, identity, neutral_scans, workers
from . import consensus as agreed
from .shards import shard_folder, shard_path, write_shard
from .sources import Source, open_source

Register = Callable[..., RegisteredVideo]
Events = Callable[[tuple], None]
UNUSABLE = "no valid first frame"


@dataclass(frozen=True)
class VideoOutcome:
    """What became of one video in a build (small: sent back from the workers)."""

    video_id: str
    n_frames: int = 0
    skipped: str | None = None  # why the video is unusable, if it is
    messages: tuple[str, ...] = ()
    seconds: float = 0.0


@dataclass
class BuildReport:
    """The result of a build."""

    output: Path
    content_id: str
    built: list[str] = field(default_factory=list)  # registered in this run
    reused: list[str] = field(default_factory=list)  # shards of an earlier run (resume)
    skipped: dict[str, str] = field(default_factory=dict)  # unusable video -> why
    flagged: dict[str, int] = field(default_factory=dict)  # frame_reason name -> frames
    flagged_videos: dict[str, list[str]] = field(default_factory=dict)  # name -> its videos
    subjects: list[str] = field(default_factory=list)
    shards: Path | None = None  # the shards folder, if kept
    seconds: float = 0.0


def default_register() -> Register:
    """The registration of Sec. 3.2 (`gem3d.tools.register.captured_video.register_video`)."""
    from gem3d.tools.register.captured_video import register_video

    return register_video


def default_scan_register() -> Register:
    """The registration of scanned videos (`register.scanned_video.register_scan_video`)."""
    from gem3d.tools.register.scanned_video import register_scan_video

    return register_scan_video


def _default_for(kind: str) -> Register:
    return default_register() if kind == "captures" else default_scan_register()


def default_reference(kind: str) -> agreed.Reference:
    """The reference-frame fit paired with a source kind's default registration, for the
    subjects' consensus neutrals."""
    if kind == "captures":
        from gem3d.tools.register.captured_video import register_reference

        return register_reference
    from gem3d.tools.register.scanned_video import register_scan_reference

    return register_scan_reference


def is_unusable(exc: BaseException) -> bool:
    """A registration failure that makes the video unusable (skipped) rather than the build."""
    return isinstance(exc, GemFileError | ValueError) and UNUSABLE in str(exc)


def _takes(register: Register, keyword: str) -> bool:
    try:
        return keyword in inspect.signature(register).parameters
    except (TypeError, ValueError):
        return False


def build_video(
    source_path: str,
    video_id: str,
    shard: str,
    register: Register | None = None,
    params: Any = None,
    annotations: str | None = None,
    consensus: dict[str, np.ndarray] | None = None,
    scanned: neutral_scans.ScannedNeutral | None = None,
) -> VideoOutcome:
    """Register one video and write its shard (a worker's job: paths in, a summary out).

    Parameters
    ----------
    source_path : the captures file or scans folder, opened here
    video_id : the video to register
    shard : the shard file to write
    register : ``register(handle, video_id, params) -> RegisteredVideo``, the handle being
        the open captures `GemFile` or `ScanFolder` (None: the default for the source);
        when it takes a ``progress`` keyword, it is called with the number of frames just
        registered and drives the video's bar, otherwise writing the shard does
    params : registration parameters, passed on
    annotations : an annotations folder (`gem3d.tools.register.annotations`), read here and passed
        on as ``annotations=`` (the register must take that keyword)
    consensus : the subject's agreed neutral (`gem3d.tools.build.consensus`), by subject, passed on
        in those annotations
    scanned : the subject's neutral fitted from its Neutral folder
        (`gem3d.tools.build.neutral_scans`): passed on in those annotations, and the shard's
        neutral where the registration started from it
    """
    start = time.perf_counter()
    with open_source(source_path) as source:
        register = register or _default_for(source.kind)
        n_frames = source.n_frames(video_id)
        workers.report(("video", video_id, n_frames))

        def step(n: int) -> None:
            workers.report(("frames", video_id, int(n)))

        kwargs: dict[str, Any] = {"progress": step} if _takes(register, "progress") else {}
        if annotations is not None or consensus or scanned is not None:
            notes = Annotations() if annotations is None else Annotations.read(annotations)
            notes.consensus = consensus or {}
            if scanned is not None:
                notes.neutral_scans = {source.subject_of(video_id): scanned.meshes()}
            kwargs["annotations"] = notes
        try:
            reg = register(source.handle, video_id, params, **kwargs)
        except (GemFileError, ValueError) as exc:
            if not is_unusable(exc):
                raise
            return VideoOutcome(video_id, n_frames, skipped=str(exc))
        write_shard(
            shard, source, reg, progress=None if "progress" in kwargs else step,
            neutral=scanned.neutral if reg.neutral_source == neutral_scans.SOURCE else None,
        )  # fmt: skip
        messages = tuple(reg.messages)
        del reg
    return VideoOutcome(video_id, n_frames, messages=messages, seconds=time.perf_counter() - start)


def _plan(
    source: Source, notes: Annotations | None
) -> tuple[list[str], str, dict[str, str], dict[str, int]]:
    """The checked source's videos, kind, and each video's subject and frames (annotations
    that do not match the source raise GemFileError here, before any work)."""
    if notes is not None:
        notes.check(source.videos, source.subjects, source.kind)
    videos = source.videos
    subject_of = {v: source.subject_of(v) for v in videos}
    return videos, source.kind, subject_of, {v: source.n_frames(v) for v in videos}


def _partials(folder: Path, name: str = "*") -> list[Path]:
    return sorted(folder.glob(f".{name}.*.partial"))


def _scanned_neutrals(
    source: Path,
    folder: Path,
    subjects: list[str],
    params: Any,
    annotations: Path | None,
    run: Callable[..., Any],
    emit: Events,
) -> dict[str, neutral_scans.ScannedNeutral]:
    """The `subjects`' neutrals fitted from their Neutral folders, kept in the shards folder."""
    folder_arg = None if annotations is None else str(annotations)
    jobs = [(str(source), s, params, folder_arg) for s in subjects]
    found: dict[str, neutral_scans.ScannedNeutral] = {}
    for subject, neutral in run(neutral_scans.neutral_job, jobs):
        found[subject] = neutral
        emit(("neutral", len(found), len(jobs)))
    neutral_scans.write_neutral_scans(folder / neutral_scans.FILE, found)
    return found


def _agreed_neutrals(
    source: Path,
    folder: Path,
    subject_of: dict[str, str],
    reference: agreed.Reference,
    params: Any,
    annotations: Path | None,
    given: set[str],
    run: Callable[..., Any],
    emit: Events,
) -> dict[str, np.ndarray]:
    """The subjects' consensus neutrals, fitted from the reference frames of every subject
    with two or more videos whose neutral is not `given` (fitted by hand or from its Neutral
    folder), and kept in the shards folder."""
    count = Counter(subject_of.values())
    voters = [v for v, s in subject_of.items() if count[s] >= agreed.MIN_VIDEOS and s not in given]
    folder_arg = None if annotations is None else str(annotations)
    jobs = [(str(source), v, reference, params, folder_arg) for v in voters]
    fits: dict[str, np.ndarray | None] = {}
    for video_id, mesh in run(agreed.reference_job, jobs) if jobs else ():
        fits[video_id] = mesh
        emit(("reference", len(fits), len(jobs)))
    neutrals = agreed.subject_consensus(fits, subject_of.__getitem__, given)
    agreed.write_consensus(folder / agreed.FILE, neutrals)
    return neutrals


def _prepare_shards(
    folder: Path, videos: list[str], resume: bool, record: identity.BuildRecord
) -> set[str]:
    """Check the shards folder (a resume: made from the same source with the same
    parameters), record what this build is made from; return the videos already done."""
    if folder.exists() and not folder.is_dir():
        raise GemFileError(folder, "is not a folder (the build keeps its shards there)")
    if folder.exists() and any(folder.iterdir()) and not resume:
        raise GemFileError(
            folder, "shards of an earlier build exist: pass --resume to finish it, or remove it"
        )
    folder.mkdir(parents=True, exist_ok=True)
    for stale in _partials(folder):  # left by a killed worker: never complete
        stale.unlink()
    neutrals = [folder / agreed.FILE, folder / neutral_scans.FILE]
    if any(folder.glob("*.h5")) or any(p.exists() for p in neutrals):  # work done: the same?
        identity.check_resume(folder, record)
    else:  # nothing done yet (a first run, or one stopped before any work)
        identity.write_record(folder, record)
    return {v for v in videos if shard_path(folder, v).exists()}


def assemble(
    source: Source,
    folder: str | os.PathLike,
    videos: list[str],
    output: str | os.PathLike,
) -> tuple[str, dict[str, int], list[str], dict[str, list[str]]]:
    """Assemble a database from the shards of `videos` (in that order) of an open source.

    Returns
    -------
    content_id : str
    flagged : dict mapping frame_reason names to flagged frame counts (reason != ok)
    subjects : list of the subject ids in the database
    flagged_videos : dict mapping frame_reason names to the videos with such frames
    """
    source_path, folder, output = Path(source.path), Path(folder), Path(output)
    names = current_schema().enums["frame_reason"]
    shards = [(v, shard_path(folder, v)) for v in videos if shard_path(folder, v).exists()]
    if not shards:
        raise GemFileError(source_path, "no video could be registered: nothing to build")
    reasons: Counter[int] = Counter()
    by_reason: dict[int, list[str]] = {}
    description = f"gem3d database of {source_path.name}"
    with (
        checks.validated_output(output, folder) as staging,
        create(staging, "database", description=description) as out,
    ):
        first: dict[str, Path] = {}
        for vid, path in shards:
            first.setdefault(source.subject_of(vid), path)
        with GemFile(shards[0][1], ("database",)) as shard:
            shard.h5.copy(shard.h5["model"], out.h5, name="model")
        sessions = out.h5.require_group("sessions")
        for sid in source.sessions:
            source.copy_session(sid, sessions)
        subjects = [s for s in source.subjects if s in first]
        group = out.h5.require_group("subjects")
        for sid in subjects:
            with GemFile(first[sid], ("database",)) as shard:
                shard.h5.copy(shard.h5[f"subjects/{sid}"], group, name=sid)
        group = out.h5.require_group("videos")
        for vid, path in shards:
            with GemFile(path, ("database",)) as shard:
                shard.h5.copy(shard.h5[f"videos/{vid}"], group, name=vid)
                codes = np.asarray(shard.h5[f"videos/{vid}/flags/reason"][()]).tolist()
                reasons.update(codes)
                for code in sorted(set(codes) - {0}):
                    by_reason.setdefault(code, []).append(vid)
        if len(subjects) >= 2:
            out.add_split("loso", "leave_one_subject_out", leave_one_subject_out(subjects))
        else:
            out.require_splits()
        for name, value in source.provenance(output).items():
            out.h5.attrs[name] = value
    flagged = {names[code]: n for code, n in sorted(reasons.items()) if code != 0}
    videos_of = {names[code]: vids for code, vids in sorted(by_reason.items())}
    return out.content_id, flagged, subjects, videos_of


def build(
    source: str | os.PathLike,
    output: str | os.PathLike,
    *,
    register: Register | None = None,
    params: Any = None,
    annotations: str | os.PathLike | None = None,
    workers_count: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    keep_shards: bool = False,
    consensus: bool = True,
    events: Events | None = None,
) -> BuildReport:
    """Register every video of a captures file or scans folder and write the database `output`.

    Parameters
    ----------
    source : the captures file, or a folder of per-frame scans (`gem3d.tools.capture.scans`)
    output : the database to write (must not exist)
    register : ``register(handle, video_id, params) -> RegisteredVideo``, the handle being
        the open captures `GemFile` or `ScanFolder` (default: `register_video` for captures,
        `register_scan_video` for scans); must be picklable for ``workers_count > 1`` and
        cloudpicklable for a Dask scheduler
    params : registration parameters, passed to `register`
    annotations : a folder of hand annotations (`gem3d.tools.register.annotations`): first-frame
        feature points of captured videos, neutral meshes of subjects
    workers_count : videos registered at once in local spawned processes (1: in this process)
    scheduler : address of a Dask distributed scheduler to run the videos on instead
    resume : finish an earlier build: keep its shards, redo only the videos without one;
        refused (GemFileError naming both) when its source or a parameter differs
    keep_shards : keep `<output>.shards` after a successful assembly
    consensus : start the videos of a subject with two or more from the neutral their
        reference frames agree on (`gem3d.tools.build.consensus`), with the default registration
        (scans already in the model's topology are not fitted); a resume must say what its
        first run did
    events : sink for progress events (see the module docstring)
    """
    start = time.perf_counter()
    source, output = Path(source), Path(output)
    emit = events or (lambda event: None)
    if output.exists():
        raise GemFileError(output, "already exists (choose another output or remove it)")
    if workers_count < 1:
        raise ValueError(f"workers must be at least 1, not {workers_count}")
    annotations = None if annotations is None else Path(annotations)
    with (
        workers.single_threaded(),  # the consensus here rounds as on any worker count
        open_source(source) as opened,  # once: to check, plan and assemble
    ):
        notes = None if annotations is None else Annotations.read(annotations)
        opened.check(params, annotated=set(notes.feature_points) if notes else set())
        videos, kind, subject_of, frames = _plan(opened, notes)
        default = register is None
        reference = default_reference(kind) if consensus and default else None
        register = register or _default_for(kind)
        if annotations is not None and not _takes(register, "annotations"):
            raise ValueError("this registration takes no annotations")
        folder = shard_folder(output)
        record = identity.record_of(
            source, opened.identity(), register=None if default else register, params=params,
            annotations=annotations, consensus=reference is not None,
        )  # fmt: skip
        done = _prepare_shards(folder, videos, resume, record)
        if resume:  # a killed assembly's temporary files (its own, and its writer's)
            for stale in _partials(output.parent, output.name) + _partials(
                output.parent, f".{output.name}"
            ):
                stale.unlink()
        emit(("plan", len(videos), notes))  # checked: the source, annotations and shards
        report = BuildReport(output, "", reused=[v for v in videos if v in done])
        with workers.job_runner(scheduler, workers_count, emit) as run:
            hand = set() if notes is None else set(notes.neutrals)
            scanned: dict[str, neutral_scans.ScannedNeutral] = {}
            if (folder / neutral_scans.FILE).exists():  # resumed: what the first run fitted
                scanned = neutral_scans.read_neutral_scans(folder / neutral_scans.FILE)
            elif _takes(register, "annotations"):
                own = [s for s in opened.neutral_subjects if s not in hand]
                if own:
                    scanned = _scanned_neutrals(
                        source, folder, own, params, annotations, run, emit
                    )  # fmt: skip
            neutrals: dict[str, np.ndarray] = {}
            if (folder / agreed.FILE).exists():  # resumed: what the first run agreed on
                neutrals = agreed.read_consensus(folder / agreed.FILE)
            elif reference is not None and not done:  # (done without it: the first run had none)
                neutrals = _agreed_neutrals(
                    source, folder, subject_of, reference, params, annotations,
                    hand | set(scanned), run, emit,
                )  # fmt: skip
            if not _takes(register, "annotations"):  # a registration of its own, resumed
                neutrals = {}
            folder_arg = None if annotations is None else str(annotations)
            longest_first = sorted((v for v in videos if v not in done), key=lambda v: -frames[v])
            jobs = [
                (str(source), v, str(shard_path(folder, v)), register, params, folder_arg,
                 {s: neutrals[s]} if (s := subject_of[v]) in neutrals else None, scanned.get(s))
                for v in longest_first
            ]  # fmt: skip
            for outcome in run(build_video, jobs):  # the longest first: no long one left alone
                if outcome.skipped:
                    report.skipped[outcome.video_id] = outcome.skipped
                else:
                    report.built.append(outcome.video_id)
                emit(("done", outcome))
        emit(("assemble", len(report.built) + len(report.reused)))
        report.content_id, report.flagged, report.subjects, report.flagged_videos = assemble(
            opened, folder, videos, output
        )
    if keep_shards:
        report.shards = folder
    else:
        shutil.rmtree(folder)
    report.seconds = time.perf_counter() - start
    return report
