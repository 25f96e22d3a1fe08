"""Publishing a database as a self-contained folder, and verifying one.

A publication holds the database, its raw companion (if any), `manifest.json` (sha256 and
size of every file, the database's content id) and `DATASHEET.md` generated from the file's
metadata and statistics. With a withheld split, the test subjects' videos lose their labels
and ground truth (a hidden leaderboard test set); the answer key goes to a separate file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import h5py
import numpy as np

from .atomic import atomic_dir, atomic_path
from .content_id import compute_content_id
from .curate import withhold_labels
from .errors import GemFileError, Severity
from .h5file import LIBVER, open_gem3d, plain_name_problem
from .reader import GemFile
from .summary import frame_reasons, frames_table, human_bytes, summary
from .validate import validate_isolated
from .writer import software_version

MANIFEST = "manifest.json"
DATASHEET = "DATASHEET.md"
FORMAT = "gem3d-publication/1"


#: ``progress(bytes_just_hashed, bytes_to_hash_in_all)``, called as the checksums are taken
Progress = Callable[[int, int], None]


def sha256_file(
    path: str | os.PathLike, block: int = 1 << 22, progress: Callable[[int], None] | None = None
) -> str:
    """Hex sha256 of a file, read in blocks; `progress` gets the size of each block hashed."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            h.update(chunk)
            if progress is not None:
                progress(len(chunk))
    return h.hexdigest()


def _checksums(paths: list[Path], progress: Progress | None) -> list[str]:
    """sha256 of each file, reporting the bytes hashed against the bytes of all of them."""
    total = sum(p.stat().st_size for p in paths)
    step = None if progress is None else (lambda n: progress(n, total))
    return [sha256_file(p, progress=step) for p in paths]


def _errors(path: Path) -> list[str]:
    return [str(i) for i in validate_isolated(path) if i.severity is Severity.ERROR]


def companion_of(db: Path, name: object) -> Path:
    """The raw companion `name` of database `db`, checked: a plain file name of a regular gem3d
    captures file in the database's folder, never a path or a symbolic link (either could
    copy any file on the machine into the publication)."""
    text = str(name)
    where = "/@raw_companion"
    problem = plain_name_problem(text) or ("is the database itself" if text == db.name else None)
    if problem:
        raise GemFileError(db, f"raw companion {text!r} {problem}; not publishing", where)
    src = db.parent / text
    if src.is_symlink():
        raise GemFileError(
            db, f"raw companion {text!r} is a symbolic link; publish copies regular files", where
        )
    if not src.is_file():
        raise GemFileError(db, f"raw companion {text} is missing from {db.parent}", where)
    with open_gem3d(src, ("captures",)):
        pass
    return src


def _test_subjects(f: GemFile, split: str) -> set[str]:
    group = f.h5.get(f"splits/{split}")
    if group is None:
        raise GemFileError(f.path, f"no split {split!r} to withhold", "/splits")
    return {s for fold in group.values() for s in fold["test"].asstr()[()]}


def _write_withheld(src: Path, dst: Path, subjects: set[str]) -> list[str]:
    """Copy src with the subjects' labels removed; returns the withheld videos."""
    with h5py.File(src, "r") as f, atomic_path(dst) as tmp:
        with h5py.File(tmp, "w", libver=LIBVER) as out:
            videos = withhold_labels(f, out, subjects)
            for name in (
                "gem3d_kind",
                "gem3d_schema_version",
                "gem3d_version",
                "created",
                "description",
            ):
                if name in f.attrs:
                    out.attrs[name] = f.attrs[name]
            f.copy(f["specifications"], out)
            out.attrs["content_id"] = compute_content_id(out)
    return videos


def _answer_key(f: GemFile, videos: list[str]) -> dict:
    key = {}
    for vid in videos:
        video = f.video(vid)
        entry = {
            k: video.attrs.get(k)
            for k in ("expression", "second_expression", "style")
            if k in video.attrs
        }
        if "labels" in video:
            entry["intensity"] = np.round(video["labels/intensity"][()], 6).tolist()
            entry["apex_frame"] = video["labels"].attrs.get("apex_frame")
            if "expression_weights" in video["labels"]:  # for the switch delay
                weights = video["labels/expression_weights"][()]
                entry["expression_weights"] = np.round(weights, 6).tolist()
        key[vid] = entry
    return key


def publish(
    db: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    withhold: str | None = None,
    key_path: str | os.PathLike | None = None,
    license_text: str = "not stated by the publisher",
    progress: Progress | None = None,
) -> Path:
    """Publish database `db` into the new folder `out_dir`; returns the manifest's path.

    `progress` is told the bytes hashed as the manifest's checksums are taken."""
    db = Path(db)
    errors = _errors(db)
    if errors:
        raise GemFileError(db, f"does not validate, not publishing ({errors[0]})")
    with GemFile(db, ("database",)) as f:
        companion = f.attrs.get("raw_companion")
        test_subjects = _test_subjects(f, withhold) if withhold else set()
        if withhold and key_path is None:
            raise GemFileError(db, "withholding labels needs --key FILE for the answer key")
        with atomic_dir(out_dir) as tmp:
            files = [db.name]
            if withhold:
                videos = _write_withheld(db, tmp / db.name, test_subjects)
                key = _answer_key(f, videos)
            else:
                shutil.copy2(db, tmp / db.name)
            if companion:
                src = companion_of(db, companion)
                if withhold:
                    _write_withheld(src, tmp / companion, test_subjects)
                else:
                    shutil.copy2(src, tmp / companion)
                files.append(companion)
            with GemFile(tmp / db.name) as published:
                (tmp / DATASHEET).write_text(datasheet(published, withhold, license_text), "utf-8")
                content_id = compute_content_id(published.h5)
            files.append(DATASHEET)
            checksums = _checksums([tmp / name for name in files], progress)
            manifest = {
                "format": FORMAT,
                "database": db.name,
                "database_content_id": content_id,
                "raw_companion": companion,
                "withheld_split": withhold,
                "gem3d_version": software_version(),
                "published": datetime.now(UTC).isoformat(timespec="seconds"),
                "files": [
                    {"name": name, "bytes": (tmp / name).stat().st_size, "sha256": checksum}
                    for name, checksum in zip(files, checksums, strict=True)
                ],
            }
            (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", "utf-8")
        if withhold:
            with atomic_path(key_path, overwrite=True) as tmp_key:
                tmp_key.write_text(
                    json.dumps({"split": withhold, "videos": key}, indent=2), "utf-8"
                )
    return Path(out_dir) / MANIFEST


def verify(folder: str | os.PathLike, progress: Progress | None = None) -> list[str]:
    """Re-check a published folder; returns the problems found (empty = intact).

    `progress` is told the bytes hashed as the checksums are taken again."""
    folder = Path(folder)
    try:
        manifest = json.loads((folder / MANIFEST).read_text("utf-8"))
        entries = {e["name"]: e for e in manifest["files"]}
        database = manifest["database"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return [f"{folder / MANIFEST}: unreadable manifest ({exc})"]
    if plain_name_problem(str(database)) or database not in entries:
        return [f"{folder / MANIFEST}: names database {database!r}, not a file it lists"]
    problems, to_hash = [], []
    for name, entry in entries.items():
        path = folder / name
        if plain_name_problem(str(name)) or path.is_symlink():
            problems.append(f"{folder / MANIFEST}: lists {name!r}, not a plain file of the folder")
            continue
        if not path.is_file():
            problems.append(f"{path}: missing")
        elif path.stat().st_size != entry["bytes"]:
            problems.append(f"{path}: {path.stat().st_size} bytes, manifest says {entry['bytes']}")
        else:
            to_hash.append(path)
    for path, checksum in zip(to_hash, _checksums(to_hash, progress), strict=True):
        if checksum != entries[path.name]["sha256"]:
            problems.append(f"{path}: sha256 differs from the manifest")
    extra = sorted(p.name for p in folder.iterdir() if p.name not in entries and p.name != MANIFEST)
    problems += [f"{folder / name}: not in the manifest" for name in extra]
    if problems:
        return problems
    db = folder / database
    problems += [f"{db}: {e}" for e in _errors(db)]
    if not problems:
        with GemFile(db) as f:
            if compute_content_id(f.h5) != manifest["database_content_id"]:
                problems.append(f"{db}: content id differs from the manifest")
    return problems


def datasheet(f: GemFile, withheld: str | None, license_text: str) -> str:
    """A Markdown datasheet generated from the database's metadata and statistics."""
    s = summary(f)
    table = frames_table(f)
    lines = [
        f"# Datasheet: {f.path.name}",
        "",
        f"{f.attrs.get('description') or 'A gem3d 3D facial-expression video database.'}",
        "",
        "## Identity",
        "",
        f"- content id: `{compute_content_id(f.h5)}`",
        f"- file kind: {s['kind']}, schema {s['schema_version']}",
        f"- written by gem3d {s['gem3d_version']}",
        f"- created: {s['created']}",
        f"- license: {license_text}",
        "",
        "## Composition",
        "",
        f"- {s['subjects']} subjects, {s['videos']} videos, {s['frames']} frames",
        f"- {s['sessions']} capture sessions",
    ]
    sexes = [n.attrs.get("sex", "unknown") for n in f.subjects.values()]
    lines.append(
        "- subjects by sex: " + ", ".join(f"{k} {sexes.count(k)}" for k in sorted(set(sexes)))
    )
    lines += ["", "Frames per subject and expression:", "", _markdown(table), ""]
    lines += ["## Collection", ""]
    for sid, session in f.sessions.items():
        a = session.attrs
        res = session["calibration/camera/resolution"][()]
        code = session["calibration/code"].attrs
        lines.append(
            f"- session {sid}: {a.get('date')}, rig {a.get('rig')}"
            f"{' (simulated)' if a.get('simulated') else ''}, camera {res[0]}x{res[1]}, "
            f"({code.get('n_colors')},{code.get('n_patterns')})-BCSL, "
            f"{code.get('window_count')} stripes projected"
        )
    reasons = frame_reasons(f)
    total = sum(reasons.values())
    if total:
        lines += ["", "## Frame validity", ""]
        lines += [
            f"- {name}: {n} frames ({100 * n / total:.1f}%)" for name, n in reasons.most_common()
        ]
    sources = sorted({v["labels"].attrs.get("source") for v in f.videos.values() if "labels" in v})
    lines += ["", "## Labels", "", f"- label sources: {', '.join(map(str, sources)) or 'none'}"]
    if withheld:
        lines.append(
            f"- labels and ground truth withheld for the test subjects of split `{withheld}`"
        )
    truth = sum("ground_truth" in v for v in f.videos.values())
    lines.append(
        f"- videos with a ground-truth copy (simulated captures, evaluation only): {truth}"
    )
    lines += ["", "## Splits", ""]
    for split in s["splits"]:
        g = f.h5[f"splits/{split}"]
        lines.append(f"- {split}: {g.attrs.get('type')}, {len(g)} folds")
    if not s["splits"]:
        lines.append("- none")
    lines += ["", "## Files", "", f"- {f.path.name}: {human_bytes(s['file_bytes'])}"]
    if s["raw_companion"]:
        lines.append(f"- {s['raw_companion']}: raw camera fields (captures file)")
    lines += [
        "",
        "Check the folder with `gem3d verify FOLDER`: sizes, sha256 checksums, schema, content id.",
        "",
    ]
    return "\n".join(lines)


def _markdown(table) -> str:
    if table.empty:
        return "(no videos)"
    cols = [table.index.name or "subject", *map(str, table.columns)]
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in table.iterrows():
        rows.append("| " + " | ".join([str(idx), *(str(v) for v in row.tolist())]) + " |")
    return "\n".join(rows)
