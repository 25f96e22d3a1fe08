"""The landmarks' plausibility check, calibrated on correct and wrong sets: the real head
scan's iBUG-68 set and every frame of a synthetic landmarks-layout video pass; the real set
shuffled, with left and right swapped or read in its file's order, is flagged; a frame's
scale that jumps from its neighbours' is flagged."""

from __future__ import annotations

import json

import numpy as np
import pytest
from realscan import LJSON, ibug_points

from gem3d.tools.capture.landmark_sets import to_features
from gem3d.tools.capture.scans import ScanFolder
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.plausibility import RESIDUAL_MM, SCALE_JUMP, align, implausible_frames

MODEL = generic_model()
NAMES = MODEL.feature_names
SWAP = [NAMES.index(n.replace("right_", "L_").replace("left_", "right_").replace("L_", "left_"))
        for n in NAMES]  # fmt: skip


@pytest.fixture(scope="module")
def real() -> np.ndarray:
    return to_features(ibug_points(), "ibug68")


@pytest.fixture(scope="module")
def synthetic(scans) -> np.ndarray:
    """Every frame's landmarks (T, 22, 3) of a simulated landmarks-layout video."""
    with ScanFolder(scans("landmarks", "obj")) as folder:
        video = folder.video(folder.videos[0])
        return np.stack([f.landmarks for f in video.read_frames(NAMES) if f.landmarks is not None])


def test_correct_sets_are_plausible(real, synthetic):
    correct = [align(real, MODEL).residual_mm] + [align(f, MODEL).residual_mm for f in synthetic]
    print(f"correct sets: real {correct[0]:.1f} mm, synthetic up to {max(correct[1:]):.1f} mm")
    assert max(correct) < RESIDUAL_MM - 3  # a margin for faces farther from the model
    assert implausible_frames(real[None], MODEL) == {}
    assert implausible_frames(synthetic, MODEL) == {}


def test_wrong_sets_are_flagged(real):
    rng = np.random.default_rng(0)
    shuffled = [
        align(to_features(ibug_points()[rng.permutation(68)], "ibug68"), MODEL).residual_mm
        for _ in range(200)
    ]
    raw = np.array(json.loads(LJSON.read_text("utf-8"))["groups"]["LJSON"]["landmarks"]["points"])
    wrong = {
        "fewest of 200 shuffled": min(shuffled),
        "left and right swapped": align(real[SWAP], MODEL).residual_mm,
        "LJSON in its file's order": align(to_features(raw, "ibug68"), MODEL).residual_mm,
        "off by one": align(to_features(np.roll(ibug_points(), 1, 0), "ibug68"), MODEL).residual_mm,
    }
    print("wrong sets:", {k: round(v, 1) for k, v in wrong.items()})
    assert min(wrong.values()) > RESIDUAL_MM + 3
    flags = implausible_frames(real[SWAP][None], MODEL)
    assert list(flags) == [0] and "mm RMS from the generic model's feature points" in flags[0]


def test_a_scale_that_jumps_between_frames_is_flagged(synthetic):
    frames = synthetic.copy()
    frames[4] *= 1 + 2 * SCALE_JUMP  # another scan's landmarks, or another unit
    flags = implausible_frames(frames, MODEL)
    assert list(flags) == [4] and "scale" in flags[4]
    frames[4] = synthetic[4] * (1 + SCALE_JUMP / 2)  # within what a video varies by
    assert implausible_frames(frames, MODEL) == {}


def test_too_few_points_are_left_to_the_fit(real):
    sparse = np.full_like(real, np.nan)
    sparse[:4] = real[:4]
    assert np.isnan(align(sparse, MODEL).residual_mm)
    assert implausible_frames(sparse[None], MODEL) == {}
