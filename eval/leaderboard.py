"""The leaderboard: every submission rescored on one database and protocol, ranked."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

from .check import Scores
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
