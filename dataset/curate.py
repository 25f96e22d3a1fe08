"""Curation: drop, rename, merge and split, each writing a new file (or replacing in place).

Every operation copies what it keeps into a `FileWriter`, so the output appears only when
complete and the input is never changed unless the output path is the input itself.
Each returns the messages a user should see (what was removed along the way). Every name
that enters (a new subject id, a split's name) must be an id of the schema's grammar, and every
dataset copied is read first, so a damaged chunk is named by file and HDF5 path.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping

import h5py
import numpy as np

from .errors import GemFileError, first_line
from .reader import GemFile
from .schema import check_id, current_schema
from .writer import FileWriter, create, set_attrs

Edit = Callable[[h5py.File, FileWriter], list[str]]
REGENERATED = {"gem3d_kind", "gem3d_schema_version", "gem3d_version", "created", "content_id"}


SLAB_BYTES = 64 << 20


def new_id(file: str | os.PathLike, name: object, what: str, where: str) -> str:
    """`name` if it is an id of the schema's grammar; a GemFileError naming the file if not."""
    try:
        return check_id(name, what)
    except ValueError as exc:
        raise GemFileError(file, str(exc), where) from None


def uncached(f: h5py.File, path: str) -> h5py.Dataset:
    """A dataset opened without a chunk cache. HDF5 2.0 corrupts its heap when it copies
    (H5Ocopy) a dataset whose partial last chunk sits in the cache from an earlier read; the
    cache belongs to the open dataset, so no other handle on it may be open while it is read."""
    dapl = h5py.h5p.create(h5py.h5p.DATASET_ACCESS)
    dapl.set_chunk_cache(0, 0, 1.0)
    return h5py.Dataset(h5py.h5d.open(f.id, path.encode(), dapl=dapl))


def dataset_paths(src: h5py.Group, name: str) -> list[str]:
    """The absolute paths of the datasets at or under ``src[name]`` (none left open)."""
    base = f"{src.name.rstrip('/')}/{name}"
    if src.get(name, getclass=True) is h5py.Dataset:
        return [base]
    found: list[str] = []
    src[name].visit(
        lambda n: (
            found.append(f"{base}/{n}")
            if src.file.get(f"{base}/{n}", getclass=True) is h5py.Dataset
            else None
        )
    )
    return found


def check_readable(f: h5py.File, paths: list[str]) -> None:
    """Read every dataset at `paths` (HDF5's checksums verify each chunk), so a damaged one is
    named by file and path instead of surfacing as libhdf5's text when the copy is used."""
    for path in paths:
        ds = uncached(f, path)
        if ds.chunks is None or not ds.shape or ds.size == 0:
            continue  # contiguous data have no filter to fail
        row = max(1, ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64)))
        step = max(1, SLAB_BYTES // row)
        try:
            for start in range(0, ds.shape[0], step):
                ds[start : start + step]
        except (OSError, RuntimeError) as exc:
            why = f"unreadable data: checksum mismatch or corrupt ({first_line(exc)})"
            raise GemFileError(f.filename, why, path) from None


def copy_member(src: h5py.Group, name: str, dst: h5py.Group, new_name: str | None = None) -> None:
    """Copy one member of `src` into `dst` (as `new_name`), its data checked readable first."""
    check_readable(src.file, dataset_paths(src, name))
    src.copy(name, dst, name=new_name or name)


def copy_tree(src: h5py.Group, dst: h5py.Group, skip: set[str] = frozenset()) -> None:
    """Copy src's members and attributes into dst, leaving out the absolute paths in `skip`."""
    for name, value in src.attrs.items():
        if src.name != "/" or name not in REGENERATED:
            dst.attrs[name] = value
    for name in src:
        path = f"{src.name.rstrip('/')}/{name}"
        if path in skip or path == "/specifications":
            continue
        link = src.get(name, getlink=True)
        if isinstance(link, h5py.SoftLink):  # copied as the link it is, never followed
            dst[name] = h5py.SoftLink(link.path)
        elif isinstance(link, h5py.ExternalLink):
            dst[name] = h5py.ExternalLink(link.filename, link.path)
        elif any(s.startswith(path + "/") for s in skip):
            copy_tree(src[name], dst.require_group(name), skip)
        else:
            copy_member(src, name, dst)


def rewrite(
    src: str | os.PathLike, dst: str | os.PathLike, edit: Edit, *, in_place: bool = False
) -> list[str]:
    """Run `edit(source h5, writer)` into a new file of the same kind at `dst`."""
    if os.path.abspath(src) == os.path.abspath(dst) and not in_place:
        raise GemFileError(dst, "output is the input; pass --in-place to replace it")
    with GemFile(src) as source, create(dst, source.kind, overwrite=in_place) as out:
        messages = edit(source.h5, out)
        ids = [source.content_id] if source.content_id else []
        out.h5.attrs["source_ids"] = np.array(ids, dtype=h5py.string_dtype())
    return messages


def _members(f: h5py.File, group: str) -> list[str]:
    g = f.get(group)
    return list(g) if isinstance(g, h5py.Group) else []


def _videos_of(f: h5py.File, subject: str) -> list[str]:
    return [v for v in _members(f, "videos") if f[f"videos/{v}"].attrs.get("subject") == subject]


def _splits_with(f: h5py.File, subject: str) -> list[str]:
    found = []
    for split in _members(f, "splits"):
        for fold in f[f"splits/{split}"].values():
            ids = set(fold["train"].asstr()[()]) | set(fold["test"].asstr()[()])
            if subject in ids:
                found.append(split)
                break
    return found


def drop_video(src: str, dst: str, video: str, *, in_place: bool = False) -> list[str]:
    def edit(f: h5py.File, out: FileWriter) -> list[str]:
        if video not in _members(f, "videos"):
            raise GemFileError(src, f"no video {video!r}", "/videos")
        copy_tree(f, out.h5, {f"/videos/{video}"})
        return [f"dropped video {video}"]

    return rewrite(src, dst, edit, in_place=in_place)


def drop_subject(src: str, dst: str, subject: str, *, in_place: bool = False) -> list[str]:
    def edit(f: h5py.File, out: FileWriter) -> list[str]:
        if subject not in _members(f, "subjects"):
            raise GemFileError(src, f"no subject {subject!r}", "/subjects")
        videos = _videos_of(f, subject)
        splits = _splits_with(f, subject)
        skip = (
            {f"/subjects/{subject}"}
            | {f"/videos/{v}" for v in videos}
            | {f"/splits/{s}" for s in splits}
        )
        copy_tree(f, out.h5, skip)
        msgs = [f"dropped subject {subject} and its {len(videos)} videos"]
        msgs += [
            f"removed split {s} (it named {subject}); make it again with gem3d curate split"
            for s in splits
        ]
        return msgs

    return rewrite(src, dst, edit, in_place=in_place)


def rename_subject(src: str, dst: str, old: str, new: str, *, in_place: bool = False) -> list[str]:
    new_id(src, new, "new subject", "/subjects")

    def edit(f: h5py.File, out: FileWriter) -> list[str]:
        subjects = _members(f, "subjects")
        if old not in subjects:
            raise GemFileError(src, f"no subject {old!r}", "/subjects")
        if new in subjects:
            raise GemFileError(
                src, f"duplicate subject id {new!r}: it exists already", f"/subjects/{new}"
            )
        copy_tree(f, out.h5, {f"/subjects/{old}"})
        copy_member(f["subjects"], old, out.h5.require_group("subjects"), new)
        for v in _videos_of(f, old):
            out.h5[f"videos/{v}"].attrs["subject"] = new
        for split in _members(out.h5, "splits"):
            for fold in out.h5[f"splits/{split}"].values():
                for part in ("train", "test"):
                    ids = [new if s == old else s for s in fold[part].asstr()[()]]
                    del fold[part]
                    fold.create_dataset(
                        part, data=np.array(ids, dtype=object), dtype=h5py.string_dtype()
                    )
        return [f"renamed subject {old} to {new}"]

    return rewrite(src, dst, edit, in_place=in_place)


def _same_tree(a: h5py.Group, b: h5py.Group) -> bool:
    if set(a) != set(b):
        return False
    for name in a:
        x, y = a[name], b[name]
        if isinstance(x, h5py.Group) != isinstance(y, h5py.Group):
            return False
        if isinstance(x, h5py.Group):
            if not _same_tree(x, y):
                return False
        elif x.shape != y.shape or not np.array_equal(x[()], y[()]):
            return False
    return True


def merge(a: str, b: str, dst: str) -> list[str]:
    """Merge two files of the same kind; ids must not clash, sessions keep their calibration."""
    with GemFile(a) as fa, GemFile(b) as fb:
        if fa.kind != fb.kind:
            raise GemFileError(b, f"is a {fb.kind!r} file, {a} is {fa.kind!r}: can't merge")
        ha, hb = fa.h5, fb.h5
        for path, h in ((a, ha), (b, hb)):
            for group in ("subjects", "videos", "sessions"):
                for name in _members(h, group):
                    new_id(path, name, group[:-1], f"/{group}/{name}")
        for group, what in (("subjects", "subject"), ("videos", "video")):
            clash = sorted(set(_members(ha, group)) & set(_members(hb, group)))
            if clash:
                raise GemFileError(
                    b,
                    f"duplicate {what} id {clash[0]!r} in both files; rename one first",
                    f"/{group}/{clash[0]}",
                )
        if "model" in ha and "model" in hb and not _same_tree(ha["model"], hb["model"]):
            raise GemFileError(
                b, "its generic model differs from the other file's; can't merge", "/model"
            )
        messages: list[str] = []
        with create(dst, fa.kind) as out:
            copy_tree(ha, out.h5, {f"/splits/{s}" for s in _members(ha, "splits")})
            renamed = _merge_sessions(hb, out, messages)
            for group in ("subjects", "videos"):
                for name in _members(hb, group):
                    copy_member(hb[group], name, out.h5.require_group(group))
            for video in _members(hb, "videos"):
                session = hb[f"videos/{video}"].attrs.get("session")
                if session in renamed:
                    out.h5[f"videos/{video}"].attrs["session"] = renamed[session]
            for attr in ("raw_companion", "raw_companion_id"):
                if attr in out.h5.attrs:
                    del out.h5.attrs[attr]
            if "raw_companion" in ha.attrs or "raw_companion" in hb.attrs:
                messages.append("raw companion references dropped: merge the captures files too")
            dropped = _members(ha, "splits") + _members(hb, "splits")
            if dropped:
                out.require_splits()
                messages.append(
                    f"splits not carried over ({', '.join(sorted(set(dropped)))}); make new ones"
                )
            ids = [i for i in (fa.content_id, fb.content_id) if i]
            out.h5.attrs["source_ids"] = np.array(ids, dtype=h5py.string_dtype())
        return messages + [f"merged {a} and {b} into {dst}"]


def _merge_sessions(hb: h5py.File, out: FileWriter, messages: list[str]) -> dict[str, str]:
    renamed: dict[str, str] = {}
    have = out.h5.get("sessions")
    for name in _members(hb, "sessions"):
        if have is not None and name in have:
            if _same_tree(have[name], hb[f"sessions/{name}"]):
                continue
            new, k = f"{name}_2", 2
            while new in have:
                k += 1
                new = f"{name}_{k}"
            renamed[name] = new
            messages.append(
                f"session {name} of the second file has its own calibration: kept as {new}"
            )
        copy_member(hb["sessions"], name, out.h5.require_group("sessions"), renamed.get(name, name))
    return renamed


def add_split(
    src: str,
    dst: str,
    name: str,
    split_type: str,
    folds: Mapping[str, tuple[list[str], list[str]]],
    *,
    seed: int | None = None,
    in_place: bool = False,
) -> list[str]:
    """Add a named split (or replace one of that name) to a database."""
    enum = current_schema().enums["split_type"]
    if split_type not in enum:
        raise GemFileError(src, f"unknown split type {split_type!r} (one of {', '.join(enum)})")
    new_id(src, name, "split", "/splits")
    for fold in folds:
        new_id(src, fold, "fold", f"/splits/{name}")

    def edit(f: h5py.File, out: FileWriter) -> list[str]:
        if f.attrs.get("gem3d_kind") != "database":
            raise GemFileError(src, "splits belong in a 'database' file", "/")
        subjects = set(_members(f, "subjects"))
        for fold, (train, test) in folds.items():
            unknown = sorted((set(train) | set(test)) - subjects)
            if unknown:
                raise GemFileError(
                    src,
                    f"split {name} fold {fold} names unknown subject {unknown[0]!r}",
                    "/subjects",
                )
        copy_tree(f, out.h5, {f"/splits/{name}"})
        replaced = name in _members(f, "splits")
        out.add_split(name, split_type, folds, seed=seed)
        return [f"{'replaced' if replaced else 'added'} split {name} ({len(folds)} folds)"]

    return rewrite(src, dst, edit, in_place=in_place)


def withhold_labels(f: h5py.File, out: h5py.File, subjects: set[str]) -> list[str]:
    """Copy a file with the labels and ground truth of `subjects`' videos removed."""
    videos = [v for v in _members(f, "videos") if f[f"videos/{v}"].attrs.get("subject") in subjects]
    skip = {f"/videos/{v}/{part}" for v in videos for part in ("labels", "ground_truth")}
    copy_tree(f, out, skip)
    for v in videos:
        attrs = out[f"videos/{v}"].attrs
        for name in ("expression", "second_expression", "style"):
            if name in attrs:
                del attrs[name]
        set_attrs(out[f"videos/{v}"], {"labels_withheld": True})
    return videos
