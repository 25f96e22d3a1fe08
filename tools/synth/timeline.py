"""Temporal structure of a video: intensity profiles, transitions, blinks, head motion.

Videos run neutral -> apex -> neutral with randomised onset, apex and offset durations; probe
videos run neutral -> A -> B -> neutral (transitions) or mix A and B (blends). Blinks, small
involuntary action-unit motion and smooth rigid head motion are added on top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .action_units import AU_INDEX

BLINK_RATE_HZ = 0.3  # spontaneous blinks, about one every 3 s
BLINK_FRAMES = 6
INVOLUNTARY_LEVEL = 0.03  # sd of small smooth action-unit motion


@dataclass(frozen=True)
class Durations:
    """Frame-count ranges (inclusive) of the phases of a basic video."""

    lead: tuple[int, int]
    onset: tuple[int, int]
    apex: tuple[int, int]
    offset: tuple[int, int]
    tail: tuple[int, int]


def _ramp(n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n + 2)[1:-1]
    return t * t * (3.0 - 2.0 * t)


def _phase(rng: np.random.Generator, span: tuple[int, int]) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def basic_profile(rng: np.random.Generator, d: Durations) -> np.ndarray:
    """Intensity (T,) of neutral -> apex -> neutral, 0..1 with a plateau of exactly 1."""
    parts = [
        np.zeros(_phase(rng, d.lead)),
        _ramp(_phase(rng, d.onset)),
        np.ones(_phase(rng, d.apex)),
        _ramp(_phase(rng, d.offset))[::-1],
        np.zeros(_phase(rng, d.tail)),
    ]
    return np.concatenate(parts)


def transition_profile(rng: np.random.Generator, d: Durations) -> np.ndarray:
    """Weights (T, 2) of neutral -> A -> B -> neutral, A fading out while B comes in."""
    lead, onset, apex_a = _phase(rng, d.lead), _phase(rng, d.onset), _phase(rng, d.apex)
    cross, apex_b, offset, tail = (
        _phase(rng, d.onset),
        _phase(rng, d.apex),
        _phase(rng, d.offset),
        _phase(rng, d.tail),
    )
    a = np.concatenate(
        [
            np.zeros(lead),
            _ramp(onset),
            np.ones(apex_a),
            _ramp(cross)[::-1],
            np.zeros(apex_b + offset + tail),
        ]
    )
    b = np.concatenate(
        [
            np.zeros(lead + onset + apex_a),
            _ramp(cross),
            np.ones(apex_b),
            _ramp(offset)[::-1],
            np.zeros(tail),
        ]
    )
    return np.stack([a, b], axis=1)


def blend_profile(rng: np.random.Generator, d: Durations) -> np.ndarray:
    """Weights (T, 2) of A and B rising and falling together, mixed at a random ratio."""
    intensity = basic_profile(rng, d)
    mix = rng.uniform(0.35, 0.65)
    return np.stack([mix * intensity, (1 - mix) * intensity], axis=1)


def blinks(rng: np.random.Generator, n_frames: int, fps: float) -> np.ndarray:
    """Eye-closure activation (T,) of spontaneous blinks."""
    out = np.zeros(n_frames)
    shape = np.sin(np.linspace(0, np.pi, BLINK_FRAMES)) ** 2
    t = rng.exponential(fps / BLINK_RATE_HZ)
    while t < n_frames:
        start = int(t)
        stop = min(n_frames, start + BLINK_FRAMES)
        out[start:stop] = np.maximum(out[start:stop], shape[: stop - start])
        t += BLINK_FRAMES + rng.exponential(fps / BLINK_RATE_HZ)
    return out


def smooth_noise(
    rng: np.random.Generator, n_frames: int, n: int, fps: float, periods: tuple[float, float]
) -> np.ndarray:
    """Smooth random signals (T, n), unit amplitude, sums of sinusoids with random phases."""
    t = np.arange(n_frames)[:, None] / fps
    out = np.zeros((n_frames, n))
    for _ in range(3):
        period = rng.uniform(*periods, size=n)
        out += np.sin(2 * np.pi * t / period + rng.uniform(0, 2 * np.pi, size=n)) * rng.uniform(
            0.3, 1.0, size=n
        )
    return out / 2.0


def involuntary(rng: np.random.Generator, n_frames: int, n_units: int, fps: float) -> np.ndarray:
    """Small smooth non-negative action-unit motion (T, A)."""
    noise = INVOLUNTARY_LEVEL * smooth_noise(rng, n_frames, n_units, fps, (0.8, 3.0))
    noise[:, AU_INDEX["AU43"]] = 0.0
    return np.clip(noise, 0.0, None)


def rotation_matrices(angles: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) from (T, 3) pitch (about x), yaw (about y), roll (about z), radians."""
    cx, cy, cz = np.cos(angles).T
    sx, sy, sz = np.sin(angles).T
    one, zero = np.ones_like(cx), np.zeros_like(cx)
    rx = np.stack([one, zero, zero, zero, cx, -sx, zero, sx, cx], 1).reshape(-1, 3, 3)
    ry = np.stack([cy, zero, sy, zero, one, zero, -sy, zero, cy], 1).reshape(-1, 3, 3)
    rz = np.stack([cz, -sz, zero, sz, cz, zero, zero, zero, one], 1).reshape(-1, 3, 3)
    return rz @ ry @ rx


@dataclass(frozen=True)
class HeadMotion:
    """Ranges of the smooth rigid head motion (peak per axis drawn per video)."""

    max_degrees: tuple[float, float, float] = (10.0, 15.0, 6.0)  # pitch, yaw, roll
    max_mm: tuple[float, float, float] = (20.0, 15.0, 30.0)  # x, y, z
    periods_s: tuple[float, float] = (1.5, 6.0)


def head_motion(
    rng: np.random.Generator, n_frames: int, fps: float, motion: HeadMotion
) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (T, 3, 3) and translations (T, 3) mm of smooth head motion, head -> world."""
    peak_deg = rng.uniform(0.2, 1.0, 3) * motion.max_degrees
    peak_mm = rng.uniform(0.2, 1.0, 3) * motion.max_mm

    def unit(signal: np.ndarray) -> np.ndarray:  # peak |value| of each axis = 1
        return signal / np.maximum(np.abs(signal).max(axis=0), 1e-9)

    angles = unit(smooth_noise(rng, n_frames, 3, fps, motion.periods_s)) * np.deg2rad(peak_deg)
    shift = unit(smooth_noise(rng, n_frames, 3, fps, motion.periods_s)) * peak_mm
    return rotation_matrices(angles), shift
