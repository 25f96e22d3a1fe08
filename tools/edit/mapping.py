"""The expression mapping function F: R^6 -> R^6 (paper Sec. 5.3, Eq. 7), declared as data.

``F(p) = p @ mix`` when the likelihood of any trigger expression exceeds ``gamma``, else F
does not fire. ``mix`` is row-stochastic (``mix[i, j]``: the share of ``p(i)`` moved to
``q(j)``), so ``q`` sums to one whenever ``p`` does. The paper's Eq. 7, "sadness to anger", is
``--map sadness=anger``: the two likelihoods swapped when ``p(sadness) > gamma``. A general F
comes from a JSON file checked against ``schemas/expression-map-1.json``; nothing is ever
evaluated as code.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from gem3d.dataset.json_schema import JsonDocumentError, read_checked
from gem3d.dataset.schema import EXPRESSIONS

SCHEMA = "expression-map-1.json"


class MappingError(ValueError):
    """A mapping function that cannot be used, with the reason."""


@dataclass(frozen=True)
class ExpressionMap:
    """F of Eq. 7: a row-stochastic mix (6, 6), the trigger expressions and the threshold."""

    mix: np.ndarray
    triggers: tuple[str, ...]
    gamma: float

    def __post_init__(self) -> None:
        mix = np.asarray(self.mix, np.float64)
        if mix.shape != (6, 6) or (mix < 0).any() or not np.allclose(mix.sum(axis=1), 1):
            raise MappingError(
                "the mix must be 6 x 6 with non-negative rows that sum to 1 (row-stochastic)"
            )
        unknown = [t for t in self.triggers if t not in EXPRESSIONS]
        if unknown or not self.triggers:
            raise MappingError(
                f"unknown expression {unknown[0] if unknown else ''!r}; "
                f"valid names: {', '.join(EXPRESSIONS)}"
            )
        if not 0 < self.gamma < 1:
            raise MappingError(f"gamma must be in (0, 1), not {self.gamma}")
        object.__setattr__(self, "mix", mix)

    def fires(self, p: np.ndarray) -> bool:
        """Whether F fires on likelihoods `p` (6,): a trigger's likelihood above gamma."""
        return bool(max(p[EXPRESSIONS.index(t)] for t in self.triggers) > self.gamma)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        """``q = F(p)`` (6,), summing to one."""
        q = np.asarray(p, np.float64) @ self.mix
        return q / q.sum()

    @property
    def targets(self) -> tuple[str, ...]:
        """The expressions the triggers' likelihood is moved to."""
        rows = [EXPRESSIONS.index(t) for t in self.triggers]
        return tuple(EXPRESSIONS[int(np.argmax(self.mix[r]))] for r in rows)


def _name(text: str) -> str:
    name = text.strip().lower()
    if name not in EXPRESSIONS:
        raise MappingError(f"unknown expression {text!r}; valid names: {', '.join(EXPRESSIONS)}")
    return name


def swap_map(spec: str, gamma: float) -> ExpressionMap:
    """Eq. 7 from ``"sadness=anger"``: swap the two likelihoods when p(sadness) > gamma."""
    source, sep, target = spec.partition("=")
    if not sep:
        raise MappingError(f"--map takes FROM=TO, e.g. sadness=anger, not {spec!r}")
    a, b = EXPRESSIONS.index(_name(source)), EXPRESSIONS.index(_name(target))
    if a == b:
        raise MappingError(f"--map {spec}: an expression mapped onto itself changes nothing")
    mix = np.eye(6)
    mix[[a, b]] = mix[[b, a]]
    return ExpressionMap(mix, (EXPRESSIONS[a],), gamma)


def read_map(path: str | os.PathLike) -> ExpressionMap:
    """A general F from a JSON file (schemas/expression-map-1.json)."""
    try:
        doc = read_checked(path, SCHEMA, "a mapping function")
    except JsonDocumentError as exc:
        raise MappingError(str(exc)) from None
    mix = doc["mix"]
    if isinstance(mix, dict):
        rows = np.eye(6)
        for source, row in mix.items():
            rows[EXPRESSIONS.index(source)] = 0.0
            for target, share in row.items():
                rows[EXPRESSIONS.index(source), EXPRESSIONS.index(target)] = share
        mix = rows
    try:
        return ExpressionMap(
            np.asarray(mix, np.float64), tuple(doc["triggers"]), float(doc["gamma"])
        )
    except MappingError as exc:
        raise MappingError(f"{path}: {exc}") from None
