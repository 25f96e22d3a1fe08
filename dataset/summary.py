"""What a file holds, in numbers: the figures `gem3d info` prints and the datasheet uses."""

from __future__ import annotations

from collections import Counter
from typing import Any

import h5py
import numpy as np
import pandas as pd

from .reader import GemFile
from .schema import EXPRESSIONS, current_schema


def storage_bytes(group: h5py.Group) -> int:
    """Bytes the datasets under `group` occupy in the file (after compression)."""
    total = 0

    def visit(_: str, obj: Any) -> None:
        nonlocal total
        if isinstance(obj, h5py.Dataset):
            total += obj.id.get_storage_size()

    group.visititems(visit)
    return total


def frames_table(f: GemFile) -> pd.DataFrame:
    """Frames per subject (rows) and expression (columns, the fixed order), with totals."""
    videos = f.videos_frame()
    if videos.empty:
        return pd.DataFrame()
    videos["expression"] = videos["expression"].fillna("withheld")
    table = videos.pivot_table(
        index="subject", columns="expression", values="frames", aggfunc="sum", fill_value=0
    )
    order = [e for e in (*EXPRESSIONS, "withheld") if e in table.columns]
    table = table[order]
    table["total"] = table.sum(axis=1)
    table.loc["total"] = table.sum(axis=0)
    return table.astype(int)


def frame_reasons(f: GemFile) -> Counter:
    """How many frames carry each validity reason, over all videos."""
    names = current_schema().enums["frame_reason"]
    counts: Counter = Counter()
    for video in f.videos.values():
        if "flags" in video:
            codes, n = np.unique(video["flags/reason"][()], return_counts=True)
            for code, k in zip(codes, n, strict=True):
                counts[names[code] if code < len(names) else f"code {code}"] += int(k)
    return counts


def summary(f: GemFile) -> dict[str, Any]:
    """Kind, ids, counts and sizes of an open file."""
    h5 = f.h5
    videos = f.videos_frame()
    groups = {name: storage_bytes(h5[name]) for name in h5 if isinstance(h5[name], h5py.Group)}
    return {
        "file": str(f.path),
        "kind": f.kind,
        "schema_version": f.schema_version,
        "content_id": f.content_id,
        "created": f.attrs.get("created"),
        "gem3d_version": f.attrs.get("gem3d_version"),
        "subjects": len(f.subjects),
        "videos": len(videos),
        "frames": int(videos["frames"].sum()) if len(videos) else 0,
        "sessions": len(f.sessions),
        "splits": sorted(h5["splits"]) if "splits" in h5 else [],
        "file_bytes": f.path.stat().st_size,
        "group_bytes": groups,
        "raw_companion": f.attrs.get("raw_companion"),
        "neutrals": neutral_sources(f),
    }


def neutral_sources(f: GemFile) -> dict[str, int]:
    """How many subjects' neutrals come from each source (a database's: annotated by hand,
    agreed by the subject's videos, or its first frame's fit); empty for other kinds."""
    counts: Counter = Counter()
    for node in f.subjects.values():
        if "neutral" in node and "source" in node["neutral"].attrs:
            counts[str(node["neutral"].attrs["source"])] += 1
    return dict(sorted(counts.items()))


def human_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"
