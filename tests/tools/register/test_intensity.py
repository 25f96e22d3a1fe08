"""A video's intensity labels: annotated ones kept, derived ones measured in mm against the
neutral, with a noise floor and a least full-apex scale (not the video's own extremes)."""

from types import SimpleNamespace

import numpy as np
from scipy.spatial.transform import Rotation

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.intensity import (
    FULL_APEX_MM,
    NOISE_FLOOR_MM,
    derived_intensity,
    video_labels,
)

MODEL = generic_model()
FACE = MODEL.coarse_vertices.astype(np.float64)


def video(peak_mm: float, T: int = 21, noise_mm: float = 0.3, seed: int = 0, share: float = 0.2):
    """Frames (T, V, 3) of the lower `share` of the face stretching outward (left and right:
    no rigid motion explains it) by up to `peak_mm` and back (sin^2), the whole mesh wobbling
    by a degree (a pose error) under per-vertex noise; and the truth (T,). (The lower half
    holds 4 feature points off the midline: the nose wings and the mouth corners.)"""
    rng = np.random.default_rng(seed)
    truth = np.sin(np.linspace(0, np.pi, T)) ** 2
    lower = FACE[:, 1] < np.percentile(FACE[:, 1], 100 * share)
    bump = np.zeros_like(FACE)
    bump[lower, 0] = peak_mm * np.sign(FACE[lower, 0])
    wobble = Rotation.from_rotvec(rng.normal(0, np.radians(1.0), (T, 3))).as_matrix()
    local = np.stack(
        [(FACE + truth[t] * bump) @ wobble[t].T + rng.normal(0, noise_mm, FACE.shape)
         for t in range(T)]
    )  # fmt: skip
    return local, truth


def test_derived_intensity_follows_a_local_expression_not_the_pose_error():
    """The intensity follows the stretch, the apex is its peak, and a video that moves more
    than a full apex maps its own peak to 1."""
    local, truth = video(6.0)
    intensity, apex = derived_intensity(local, local[0])
    assert np.corrcoef(intensity, truth)[0, 1] > 0.97
    assert abs(apex - len(truth) // 2) <= 1 and intensity[0] < 0.1 and intensity.max() == 1.0


def test_identical_frames_get_the_same_intensity_near_zero():
    """Three copies of one face, as a fit gives them (under 0.1 mm apart): the per-video
    stretch read 0, 0.47 and 1; now all are 0, and so are frames of the fit's noise."""
    rng = np.random.default_rng(1)
    copies = FACE + rng.normal(0, 0.03, (3, *FACE.shape))
    intensity, _ = derived_intensity(copies, copies[0])
    assert np.ptp(intensity) <= 0.05 and intensity.max() <= 0.05
    still, _ = video(0.0, noise_mm=0.4, seed=2)  # a face held still, fitted with noise
    intensity, _ = derived_intensity(still, still[0])
    assert intensity.max() <= 0.05


def test_a_faint_expression_is_scaled_by_a_full_apex_not_by_its_own_peak():
    """A stretch peaking halfway between the noise floor and a full apex reaches
    sqrt((m^2 - floor^2) / (full^2 - floor^2)), 0.65 (a little less: the peak is smoothed);
    one below the floor is 0 throughout."""
    peak = (NOISE_FLOOR_MM + FULL_APEX_MM) / 2
    local, truth = video(peak, noise_mm=0.05)
    intensity, apex = derived_intensity(local, local[0])
    assert 0.5 < intensity.max() < 0.65 and abs(apex - len(truth) // 2) <= 1
    assert np.corrcoef(intensity, truth)[0, 1] > 0.8  # 0 below the floor: a dead zone
    local, _ = video(NOISE_FLOOR_MM * 0.6, noise_mm=0.05)
    assert derived_intensity(local, local[0])[0].max() == 0


def test_derived_against_the_neutral_when_the_first_frame_is_an_expression():
    """Without the neutral, a video starting at its apex reads its apex as 0; measured
    against the subject's neutral (any rigid frame), the first frames are the expression."""
    local, truth = video(6.0, noise_mm=0.1, share=0.5)
    late = local[len(truth) // 2 :]  # from the apex down to neutral
    first, _, _ = video_labels(None, late, 0)
    turn = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
    neutral = FACE @ turn.T + [10.0, -4.0, 600.0]
    against, apex, source = video_labels(None, late, 0, neutral)
    assert source == "derived" and first[0] == 0 and first[-1] > 0.9
    assert against[0] > 0.9 and against[-1] < 0.1 and apex <= 2


def test_annotated_labels_are_kept_as_they_are():
    """A video group carrying labels (here a dict of arrays): read, never derived."""
    local, _ = video(6.0)
    annotated = np.linspace(0, 1, len(local)).astype(np.float64)
    group = {"labels/intensity": annotated, "labels": SimpleNamespace(attrs={"apex_frame": 3})}
    intensity, apex, source = video_labels(group, local, 0, FACE)
    assert source == "annotated" and apex == 3 and intensity.dtype == np.float32
    np.testing.assert_array_equal(intensity, annotated.astype(np.float32))
