"""Subject splits for evaluation protocols: holdout, leave-one-subject-out, k-fold.

A split is a mapping fold name -> (train subject ids, test subject ids); folds are disjoint
in their test subjects and together cover every subject (holdout: one fold).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Folds = dict[str, tuple[list[str], list[str]]]


def holdout(subjects: Sequence[str], test: Sequence[str]) -> Folds:
    """One fold: the named test subjects against all the others."""
    unknown = sorted(set(test) - set(subjects))
    if unknown:
        raise ValueError(f"unknown test subject {unknown[0]!r}")
    if not test or len(set(test)) == len(set(subjects)):
        raise ValueError("a holdout split needs at least one test and one training subject")
    return {"fold0": ([s for s in subjects if s not in test], [s for s in subjects if s in test])}


def leave_one_subject_out(subjects: Sequence[str]) -> Folds:
    """One fold per subject, tested on that subject alone."""
    if len(subjects) < 2:
        raise ValueError("leave-one-subject-out needs at least two subjects")
    return {
        f"fold{i}": ([s for s in subjects if s != test], [test]) for i, test in enumerate(subjects)
    }


def kfold(subjects: Sequence[str], k: int, seed: int) -> Folds:
    """k folds of subjects shuffled with `seed`, sizes differing by at most one."""
    if not 2 <= k <= len(subjects):
        raise ValueError(
            f"k must be between 2 and the number of subjects ({len(subjects)}), not {k}"
        )
    order = np.random.default_rng(seed).permutation(len(subjects))
    parts = np.array_split(order, k)
    folds: Folds = {}
    for i, part in enumerate(parts):
        test = sorted(subjects[j] for j in part)
        folds[f"fold{i}"] = ([s for s in subjects if s not in test], test)
    return folds
