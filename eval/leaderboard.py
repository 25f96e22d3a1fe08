"""The leaderboard: every submission rescored on one database and protocol, ranked."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import pandas as pd

from . import html_page
from .bootstrap import paired_bootstrap
from .check import Scores
from .html_page import cell, escape, page
from .recognition_metrics import Pair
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
    pairs: list[Pair] = field(default_factory=list)  # (truth, posterior) of every video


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


def leaderboard_page(
    entries: Sequence[Entry], df: pd.DataFrame, database: str, paired: list[dict] | None = None
) -> str:
    """The static leaderboard page: the ranked table (click a header to sort) and details."""
    body = (
        f"<p class='note'>Database {escape(database)}; every submission rescored from its "
        "per-frame posteriors. Brackets: 95% bootstrap intervals over subjects. Frame accuracy "
        "counts frames whose ground-truth intensity is at least 0.3 (neutral frames are left "
        "out).</p>\n" + html_table(df) + "\n<h2>Methods</h2>\n" + method_details(entries)
    )
    return page("gem3d leaderboard", body)


#: the metrics compared between methods by a paired bootstrap over subjects
PAIRED = (("frame acc.", "frame_accuracy"), ("apex acc.", "sequence_accuracy_apex"))
REFERENCE = "gem3d"  # the paper's method, which every other is compared with


def paired_rows(entries: Sequence[Entry], n_resamples: int = 1000) -> list[dict]:
    """Each method against the reference (the paper's method where present, else the best
    ranked): the difference reference - method, its 95% interval and p, per metric, from one
    paired bootstrap over subjects."""
    names = [e.results.name for e in entries]
    ref = entries[names.index(REFERENCE)] if REFERENCE in names else entries[0]
    rows = []
    for e in entries:
        if e is ref:
            continue
        row = {"reference": ref.results.name, "method": e.results.name}
        for _, key in PAIRED:
            test = paired_bootstrap(ref.pairs, e.pairs, key, n_resamples=n_resamples)
            row[key] = test
        rows.append(row)
    return rows


def paired_markdown(rows: list[dict]) -> str:
    """The paired comparisons as Markdown."""
    if not rows:
        return ""
    ref = rows[0]["reference"]
    header = ["method", *(f"{ref} - method, {name}" for name, _ in PAIRED)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [row["method"]]
        for _, key in PAIRED:
            t = row[key]
            cells.append(
                f"{t['difference']:+.3f} [{t['low']:+.3f}, {t['high']:+.3f}] p={t['p_value']:.3f}"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paired_html(rows: list[dict]) -> str:
    """The paired comparisons as a sortable HTML table."""
    if not rows:
        return ""
    ref = rows[0]["reference"]
    headers = ["method", *(f"{ref} - method, {name}" for name, _ in PAIRED),
               *(f"p, {name}" for name, _ in PAIRED)]  # fmt: skip
    body = []
    for row in rows:
        cells = [cell(row["method"])]
        for _, key in PAIRED:
            t = row[key]
            cells.append(cell(t["difference"], f"{t['difference']:+.3f} "
                                               f"[{t['low']:+.3f}, {t['high']:+.3f}]"))  # fmt: skip
        cells += [cell(row[key]["p_value"], f"{row[key]['p_value']:.3f}") for _, key in PAIRED]
        body.append(cells)
    return (
        "<h2>Paired bootstrap over subjects</h2><p class='note'>The reference minus each "
        "method, 95% intervals from one resampling of subjects shared by both.</p>"
        + html_page.table(headers, body, "paired", text=(0,))
    )
