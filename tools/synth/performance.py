"""How one subject performs expressions: styles, intensity, asymmetry, idiosyncrasies.

Real people differ in which style they use (a closed smile or an open laugh), how strongly
and how symmetrically they move, which action units they recruit along with the prototype,
and some cannot perform certain action units well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS

from .action_units import AU_CODES, AU_INDEX
from .expressions import STYLES

POOR_AU_PROBABILITY = 0.08  # share of (subject, action unit) pairs performed poorly
POOR_AU_GAIN = 0.15
GAIN_SPREAD = 0.4  # log-normal sd of per-unit amplitude
EXTRA_UNITS = (2, 4)  # idiosyncratic co-activated units per expression (min, max)
EXTRA_LEVEL = (0.1, 0.4)
NO_EXTRAS = ("AU26", "AU27", "AU43")  # jaw and eye closure are never idiosyncratic extras


@dataclass(frozen=True)
class Performance:
    """A subject's way of performing the six expressions."""

    styles: dict[str, str]  # expression -> style
    intensity_scale: float
    asymmetry: float  # right side x (1 + a), left side x (1 - a)
    gain: np.ndarray  # (A,) amplitude of each action unit (POOR_AU_GAIN: performed poorly)
    extras: dict[str, dict[str, float]]  # expression -> idiosyncratic co-activations

    def apex(self, expression: str, style: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Right and left activations (A,) at the apex of `expression` in `style`."""
        pattern = dict(STYLES[expression][style or self.styles[expression]])
        for code, level in self.extras[expression].items():
            pattern[code] = pattern.get(code, 0.0) + level
        base = np.zeros(len(AU_CODES))
        for code, level in pattern.items():
            base[AU_INDEX[code]] = level
        base = base * self.gain * self.intensity_scale
        return np.clip(base * (1 + self.asymmetry), 0, 1.3), np.clip(
            base * (1 - self.asymmetry), 0, 1.3
        )


def sample_performance(
    rng: np.random.Generator, styles: dict[str, str] | None = None
) -> Performance:
    """Draw a subject's performance traits (its styles drawn too, unless given)."""
    drawn = {e: str(rng.choice(list(STYLES[e]))) for e in EXPRESSIONS}
    styles = drawn if styles is None else styles
    gain = np.exp(GAIN_SPREAD * rng.standard_normal(len(AU_CODES)))
    gain[rng.random(len(AU_CODES)) < POOR_AU_PROBABILITY] = POOR_AU_GAIN
    extras = {}
    for e in EXPRESSIONS:
        n = int(rng.integers(EXTRA_UNITS[0], EXTRA_UNITS[1] + 1))
        codes = rng.choice([c for c in AU_CODES if c not in NO_EXTRAS], size=n, replace=False)
        extras[e] = {str(c): float(rng.uniform(*EXTRA_LEVEL)) for c in codes}
    return Performance(
        styles=styles,
        intensity_scale=float(rng.uniform(0.75, 1.1)),
        asymmetry=float(np.clip(rng.normal(0.0, 0.12), -0.35, 0.35)),
        gain=gain,
        extras=extras,
    )
