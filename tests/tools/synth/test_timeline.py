import numpy as np

from gem3d.tools.synth import timeline
from gem3d.tools.synth.population import PAPER, QUICK


def test_basic_profile_runs_neutral_apex_neutral():
    rng = np.random.default_rng(0)
    lengths = []
    for _ in range(200):
        p = timeline.basic_profile(rng, PAPER)
        lengths.append(len(p))
        assert p[0] == 0 and p[-1] == 0 and p.max() == 1.0
        peak = np.flatnonzero(p == 1.0)
        assert np.all(np.diff(p[: peak[0] + 1]) >= 0) and np.all(np.diff(p[peak[-1] :]) <= 0)
    assert 66 < np.mean(lengths) < 78  # the paper's videos average about 72 frames
    assert np.mean([len(timeline.basic_profile(rng, QUICK)) for _ in range(50)]) < 30


def test_transition_goes_from_a_to_b():
    w = timeline.transition_profile(np.random.default_rng(1), PAPER)
    a_peak, b_peak = np.argmax(w[:, 0]), np.argmax(w[:, 1])
    assert a_peak < b_peak and w[0].sum() == 0 and w[-1].sum() == 0
    assert np.all(w.sum(axis=1) <= 1.0 + 1e-9)


def test_blend_mixes_both():
    w = timeline.blend_profile(np.random.default_rng(2), PAPER)
    top = np.argmax(w.sum(axis=1))
    assert w[top, 0] > 0.3 and w[top, 1] > 0.3 and abs(w[top].sum() - 1) < 1e-9


def test_blinks_are_brief():
    b = timeline.blinks(np.random.default_rng(3), 3000, 30.0)
    closed = b > 0.5
    starts = np.flatnonzero(np.diff(closed.astype(int)) == 1)
    assert 10 < len(starts) < 60  # about one every 3 s over 100 s
    assert closed.mean() < 0.1


def test_head_motion_is_smooth_and_bounded():
    motion = timeline.HeadMotion()
    R, t = timeline.head_motion(np.random.default_rng(4), 90, 30.0, motion)
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-6)
    angle = np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert angle.max() < 20 and np.abs(t).max(axis=0).tolist() <= list(motion.max_mm)
    assert np.abs(np.diff(t, axis=0)).max() < 10  # mm per frame: smooth
