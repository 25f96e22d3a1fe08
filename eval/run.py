"""Running a method through a protocol: fit on each fold's training subjects, predict every
video of its held-out subjects, and gather the posteriors in a results file.

Folds are independent jobs run by the same worker pool (or Dask cluster) as `gem3d build`.
Each finished fold is kept as a part file in a folder beside the output, named by the
method, its parameters, the protocol and the database, so that `resume=True` redoes only the
folds without one (a fold killed mid-way) and refuses parts of another run.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.build import workers
from gem3d.tools.edit.edit_file import mapping_json, write_edit
from gem3d.tools.edit.editor import EditParams

from .editing import edits_folder, scored_mapping
from .method import Method
from .methods import method_class
from .protocols import Protocol
from .results_file import Results, write_results

Events = Callable[[tuple], None]


class PredictionError(ValueError):
    """A method gave a posterior that is not one (one line naming the video)."""


class FoldError(ValueError):
    """A method could not fit or predict one fold (one line naming the fold and why)."""


@dataclass(frozen=True)
class FoldJob:
    """What a worker needs to run one fold (picklable: paths and plain values)."""

    database: str
    method: str  # a registered name or an import path
    parameters: dict[str, Any]
    fold: str
    train: tuple[str, ...]
    test: tuple[str, ...]
    part: str  # the part file to write
    header: dict[str, Any]  # what the part belongs to (checked on resume)


def held_out_videos(f: GemFile, test: Sequence[str]) -> list[str]:
    """Every video of the held-out subjects, sorted."""
    chosen = set(test)
    return sorted(v for v, video in f.videos.items() if video.subject in chosen)


def checked_posterior(
    posterior: np.ndarray, n_frames: int, video_id: str, tolerance: float = 1e-6
) -> np.ndarray:
    """A method's posterior (T, 6), refused unless finite, in [0, 1] and summing to 1
    (within `tolerance`); returned renormalised."""
    p = np.asarray(posterior, np.float64)
    if p.shape != (n_frames, len(EXPRESSIONS)):
        raise PredictionError(f"{video_id}: posterior of shape {p.shape}, not ({n_frames}, 6)")
    if not np.isfinite(p).all() or (p < -1e-9).any() or (p > 1 + 1e-9).any():
        raise PredictionError(f"{video_id}: posterior not finite or outside [0, 1]")
    if np.abs(p.sum(axis=1) - 1).max() > tolerance:
        raise PredictionError(f"{video_id}: a frame's posterior does not sum to 1")
    p = np.clip(p, 0.0, 1.0)
    return p / p.sum(axis=1, keepdims=True)


def run_fold(job: FoldJob) -> str:
    """Fit one fold and predict its held-out videos; write its part file, return its path."""
    method = method_class(job.method)(**job.parameters)
    with GemFile(job.database, ("database",)) as f:
        workers.report(("fit", job.fold))
        start = time.perf_counter()
        try:
            fitted = method.fit(f, list(job.train))
        except ValueError as exc:  # the method's own refusal (e.g. a disconnected graph)
            raise FoldError(
                f"{job.method}, {job.fold} (tests {', '.join(job.test)}): {exc}"
            ) from None
        fit_s = time.perf_counter() - start
        videos = {}
        for vid in held_out_videos(f, job.test):
            posterior = checked_posterior(fitted.predict(f, vid), f.video(vid).n_frames, vid)
            videos[vid] = {"fold": job.fold, "subject": f.video(vid).subject,
                           "posterior": posterior.tolist()}  # fmt: skip
        predict_s = time.perf_counter() - start - fit_s
        edits = _edit_fold(f, fitted, videos, Path(job.part).parent / "edits")
        edit_s = time.perf_counter() - start - fit_s - predict_s
    timing = {"fit_s": round(fit_s, 3), "predict_s": round(predict_s, 3)}
    if edits is not None:
        timing["edit_s"] = round(edit_s, 3)
    part = {**job.header, "fold": job.fold, "videos": videos, "edits": edits, "timing": timing}
    with atomic_path(job.part, overwrite=True) as tmp:
        tmp.write_text(json.dumps(part), "utf-8")
    workers.report(("done", job.fold))
    return job.part


def _edit_fold(f: GemFile, fitted: Any, videos: dict, folder: Path) -> dict | None:
    """F applied to each held-out video by a recogniser that edits; the edit files of those
    where it fired written to `folder`; {video: frames fired}, or None (no editing). F reads
    the posterior the fold already predicted, so a video on which it never fires is not
    recognised again by the editor."""
    if not fitted.edits:
        return None
    mapping = scored_mapping()
    folder.mkdir(exist_ok=True)
    fired = {}
    for vid in sorted(videos):
        (folder / f"{vid}.h5").unlink(missing_ok=True)  # left by a killed run of this fold
        fired[vid] = 0
        if not any(mapping.fires(p) for p in np.asarray(videos[vid]["posterior"])):
            continue
        edited = fitted.edit(f, vid, mapping)
        if edited.fired.any():
            write_edit(folder / f"{vid}.h5", edited, None, f, "", mapping, EditParams())
        fired[vid] = int(edited.fired.sum())
    return fired


def parts_folder(output: Path) -> Path:
    """Where a run keeps its finished folds until the results file is written."""
    return output.with_name(f".{output.name}.folds")


def _done_folds(folder: Path, header: dict[str, Any], resume: bool) -> set[str]:
    """The folds an earlier run finished (resume), after checking they are of this run."""
    if folder.exists() and any(folder.iterdir()) and not resume:
        raise GemFileError(
            folder, "folds of an earlier run exist: pass --resume to finish it, or remove it"
        )
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob(".*.partial"):
        stale.unlink()
    done = set()
    for part in sorted(folder.glob("*.json")):
        doc = json.loads(part.read_text("utf-8"))
        theirs = {k: doc.get(k) for k in header}
        if theirs != header:
            differs = next(k for k in header if theirs[k] != header[k])
            raise GemFileError(
                part,
                f"is a fold of another run ({differs} differs): not resuming it; remove "
                f"{folder} to start again",
            )
        done.add(doc["fold"])
    return done


def _replace_folder(src: Path, dst: Path) -> None:
    """Move `src` onto `dst`, the old `dst` removed only once `src` is beside it."""
    old = dst.with_name(f".{dst.name}.old")
    if dst.exists():
        dst.rename(old)
    src.rename(dst)
    shutil.rmtree(old, ignore_errors=True)


def run_protocol(
    database: str | Path,
    method: Method,
    spec: str,
    protocol: Protocol,
    output: str | Path,
    *,
    workers_count: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    on_event: Events | None = None,
    runner: Callable[..., Any] | None = None,
) -> Results:
    """Run `method` (loadable as `spec`) through `protocol` on `database`; write `output`.
    `runner`, a ``run(fn, jobs)`` of `workers.job_runner` kept open by the caller, runs
    the folds instead of a pool of this call's own (its events go to its own listener)."""
    output = Path(output)
    header = {
        "method": spec,
        "parameters": method.parameters,
        "protocol": protocol.to_dict(),
    }
    header = json.loads(json.dumps(header))  # as a part file holds it
    folder = parts_folder(output)
    done = _done_folds(folder, header, resume)
    jobs = [
        (
            FoldJob(
                str(database),
                spec,
                method.parameters,
                fold,
                tuple(train),
                tuple(test),
                str(folder / f"{fold}.json"),
                header,
            ),
        )  # fmt: skip
        for fold, (train, test) in protocol.folds.items()
        if fold not in done
    ]
    emit = on_event or (lambda event: None)
    for fold in sorted(done):
        emit(("reused", fold))
    if runner is not None:  # a pool the caller keeps for several runs
        for _ in runner(run_fold, jobs):
            pass
    else:
        with workers.job_runner(scheduler, workers_count, emit) as run:
            for _ in run(run_fold, jobs):
                pass
    videos, timing, fired = {}, {}, {}
    for fold in protocol.folds:
        part = json.loads((folder / f"{fold}.json").read_text("utf-8"))
        videos.update(part["videos"])
        timing[fold] = part["timing"]
        fired.update(part.get("edits") or {})
    edits = None
    if fired:
        edits = {"mapping": json.loads(mapping_json(scored_mapping())),
                 "folder": edits_folder(output).name, "fired": fired}  # fmt: skip
        _replace_folder(folder / "edits", edits_folder(output))
    results = Results(
        method={
            "name": method.name,
            "class": f"{type(method).__module__}:{type(method).__qualname__}",
            "summary": method.summary,
            "parameters": header["parameters"],
        },  # fmt: skip
        protocol=protocol,
        videos=videos,
        timing=timing,
        edits=edits,
    )
    write_results(output, results)
    shutil.rmtree(folder)
    return results
