"""The edits an evaluation makes and scores: Eq. 7 with gamma 0.5, sadness to anger.

A method that can edit (its fitted recogniser has ``edit(f, video_id, mapping)``) has F
applied to every held-out video of its fold; where F fires, the edited meshes are kept in an
`edit` file (meshes only) in a folder beside the results file, ``NAME.edits/VIDEO.h5``.
"""

from __future__ import annotations

from pathlib import Path

from gem3d.tools.edit.mapping import ExpressionMap, swap_map

TRIGGER, TARGET, GAMMA = "sadness", "anger", 0.5


def scored_mapping() -> ExpressionMap:
    """F of the scored edits (Eq. 7)."""
    return swap_map(f"{TRIGGER}={TARGET}", GAMMA)


def edits_folder(results: str | Path) -> Path:
    """Where the edits of a results file are kept."""
    results = Path(results)
    return results.with_name(f"{results.stem}.edits")
