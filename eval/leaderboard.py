"""The leaderboard: every submission rescored on one database and protocol, ranked."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

from . import html_page
from .check import Scores
from .html_page import cell, escape, page
from .results_file import Results

#: (column, metric key, higher is better), in the table's order
COLUMNS = (
    ("frame acc.", "frame_accuracy", True),
    ("apex acc.", "sequence_accuracy_apex", True),
    ("last-half acc.", "sequence_accuracy_last_half", True),
    ("macro-F1", "macro_f1", True),
    ("NLL", "nll", False),
    ("Brier", "brier", False),
    ("detection delay", "detection_delay", False),
    ("switch delay", "switch_delay", False),
)
RANKED_BY = "frame_accuracy"
#: editing columns (metric key of `editing_metrics.summary`), shown where a submission edits
EDIT_COLUMNS = (
    ("edit error mm", "error_mm"),
    ("no edit mm", "error_no_edit_mm"),
    ("random apex mm", "error_random_apex_mm"),
    ("target hit", "hit_rate"),
)


@dataclass
class Entry:
    """One submission and its scores."""

    path: str
    results: Results
    scores: Scores
    editing: dict | None = None  # editing metrics, where it edits and the truth is known


def table(entries: Sequence[Entry]) -> pd.DataFrame:
    """One row per submission, best frame accuracy first; intervals as low and high columns."""
    rows = []
    for e in entries:
        row = {"method": e.results.name, "protocol": e.results.protocol.name, "file": e.path}
        for _, key, _ in COLUMNS:
            row[key] = e.scores.overall[key]
            if key in e.scores.intervals:
                row[f"{key}_low"], row[f"{key}_high"] = e.scores.intervals[key]
        row["n_videos"] = e.scores.overall["n_videos"]
        for _, key in EDIT_COLUMNS:
            row[key] = (e.editing or {}).get(key, float("nan"))
        row["edited_frames"] = (e.editing or {}).get("fired_frames", 0)
        rows.append(row)
    df = pd.DataFrame(rows).sort_values(RANKED_BY, ascending=False, kind="stable")
    df.insert(0, "rank", range(1, len(df) + 1))
    return df.reset_index(drop=True)


def _cell(row: pd.Series, key: str) -> str:
    value = row[key]
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if key.endswith("delay"):
        return f"{value:.1f}"
    text = f"{value:.3f}"
    if f"{key}_low" in row and not math.isnan(row[f"{key}_low"]):
        text += f" [{row[f'{key}_low']:.3f}, {row[f'{key}_high']:.3f}]"
    return text


def markdown(df: pd.DataFrame) -> str:
    """The table as Markdown, with 95% intervals over subjects in brackets."""
    edits = [(n, k) for n, k in EDIT_COLUMNS if df[k].notna().any()]
    header = ["rank", "method", *(name for name, _, _ in COLUMNS), *(n for n, _ in edits)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, row in df.iterrows():
        cells = [str(row["rank"]), row["method"], *(_cell(row, key) for _, key, _ in COLUMNS)]
        cells += ["–" if math.isnan(row[k]) else f"{row[k]:.3f}" for _, k in edits]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _shown(row: pd.Series, key: str) -> tuple[float, str]:
    return row[key], _cell(row, key)


def html_table(df: pd.DataFrame) -> str:
    """The ranked table as a sortable HTML table."""
    edits = [(n, k) for n, k in EDIT_COLUMNS if df[k].notna().any()]
    headers = ["rank", "method", "protocol", *(n for n, _, _ in COLUMNS), *(n for n, _ in edits)]
    rows = []
    for _, row in df.iterrows():
        cells = [cell(int(row["rank"])), cell(row["method"]), cell(row["protocol"])]
        cells += [cell(*_shown(row, key)) for _, key, _ in COLUMNS]
        cells += [cell(row[k], "–" if math.isnan(row[k]) else f"{row[k]:.3f}") for _, k in edits]
        rows.append(cells)
    return html_page.table(headers, rows, "leaderboard", text=(1, 2))


def method_details(entries: Sequence[Entry]) -> str:
    """Each submission's method, parameters, protocol, database and timing, folded."""
    parts = []
    for e in entries:
        r = e.results
        timing = {k: sum(t.get(k, 0.0) for t in r.timing.values()) for k in ("fit_s", "predict_s")}
        doc = {
            "method": r.method,
            "protocol": r.protocol.name,
            "folds": len(r.protocol.folds),
            "database_content_id": r.protocol.database_content_id,
            "toolkit_version": r.toolkit_version,
            "created": r.created,
            "seconds (summed over folds)": timing,
        }
        parts.append(
            f"<details><summary>{escape(r.name)} ({escape(e.path)})</summary>"
            f"<pre>{escape(json.dumps(doc, indent=2))}</pre></details>"
        )
    return "\n".join(parts)


def leaderboard_page(entries: Sequence[Entry], df: pd.DataFrame, database: str) -> str:
    """The static leaderboard page: the ranked table (click a header to sort) and details."""
    body = (
        f"<p class='note'>Database {escape(database)}; every submission rescored from its "
        "per-frame posteriors. Brackets: 95% bootstrap intervals over subjects. Frame accuracy "
        "counts frames whose ground-truth intensity is at least 0.3 (neutral frames are left "
        "out).</p>\n" + html_table(df) + "\n<h2>Methods</h2>\n" + method_details(entries)
    )
    return page("gem3d leaderboard", body)
