"""The evaluation's targets, checked on a run: stated as met, MISSED or not run, with figures.

The targets are set for the large protocol (the `large` preset's 100 subjects, 10-fold
subject-independent, on a `--direct` database): the paper's method beats 1-nearest-neighbour
on raw local deformation and each ablation on frame accuracy and on sequence accuracy at the
apex, each by a paired bootstrap over subjects whose 95% interval excludes zero, and its
editing ground-truth error is below both editing baselines. Any run is checked against the
same statements, and says which protocol they were checked on: a miss is reported as plainly
as a hit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

from . import html_page
from .leaderboard import PAIRED, REFERENCE, Entry

#: the methods the paper's method must beat: the 1-NN baseline and every ablation
BEATEN = ("nn-raw", "gem3d-euclidean", "gem3d-no-transfer", "gem3d-no-filter")


@dataclass(frozen=True)
class Target:
    """One statement of the targets and whether this run meets it (None: not run here)."""

    statement: str
    met: bool | None
    figure: str

    @property
    def verdict(self) -> str:
        return "not run" if self.met is None else "met" if self.met else "MISSED"


def _interval(t: dict) -> str:
    return f"{t['difference']:+.3f} [{t['low']:+.3f}, {t['high']:+.3f}]"


def targets(entries: Sequence[Entry], paired: Sequence[dict]) -> list[Target]:
    """Every target statement checked on the rescored `entries` and their `paired` rows
    (`leaderboard.paired_rows`, the paper's method as the reference)."""
    against = {row["method"]: row for row in paired if row["reference"] == REFERENCE}
    found = []
    for method in BEATEN:
        for name, key in PAIRED:
            statement = f"{REFERENCE} beats {method} on {name} (interval above 0)"
            row = against.get(method)
            if row is None:
                found.append(Target(statement, None, "–"))
            else:
                found.append(Target(statement, row[key]["low"] > 0, _interval(row[key])))
    ours = next((e for e in entries if e.results.name == REFERENCE), None)
    edits = ours.editing if ours is not None else None
    for baseline, key in (("no edit", "error_no_edit_mm"), ("random apex", "error_random_apex_mm")):
        statement = f"{REFERENCE}'s editing ground-truth error is below {baseline}"
        if not edits or not edits.get("fired_frames"):
            found.append(Target(statement, None, "–"))
        else:
            error, other = edits["error_mm"], edits[key]
            found.append(Target(statement, error < other, f"{error:.3f} vs {other:.3f} mm"))
    return found


def markdown(found: Sequence[Target], protocol: str) -> str:
    """The targets as Markdown, with the protocol they were checked on."""
    lines = [f"Targets (set for the large protocol; checked here on {protocol}):", "",
             "| target | verdict | figure |", "|---|---|---|"]  # fmt: skip
    lines += [f"| {t.statement} | {t.verdict} | {t.figure} |" for t in found]
    return "\n".join(lines)


def html(found: Sequence[Target], protocol: str) -> str:
    """The targets as a section of the report."""
    rows = [[html_page.cell(t.statement), html_page.cell(t.verdict), html_page.cell(t.figure)]
            for t in found]  # fmt: skip
    return (
        "<h2>Targets</h2><p class='note'>Set for the large protocol (100 subjects, 10-fold, "
        f"--direct); checked here on {escape(protocol)}. Paired differences are the paper's "
        "method minus the other, with 95% intervals over subjects.</p>"
        + html_page.table(["target", "verdict", "figure"], rows, "targets", text=(0, 1, 2))
    )
