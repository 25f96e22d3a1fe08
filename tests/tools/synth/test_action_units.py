import numpy as np
import pytest

from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth.action_units import ACTION_UNITS, AU_INDEX, subject_action_units
from gem3d.tools.synth.anatomy import measure_anatomy
from gem3d.tools.synth.identity import PARAMETER_NAMES, neutral_face, sample_identity


@pytest.fixture(scope="module")
def two_subjects():
    m = generic_model()
    rng = np.random.default_rng(11)
    out = []
    for sex in ("female", "male"):
        V = neutral_face(m, sample_identity(rng, sex))
        out.append(subject_action_units(measure_anatomy(m, V), rng))
    return m, out


def activation(code, level=1.0):
    a = np.zeros(len(ACTION_UNITS))
    a[AU_INDEX[code]] = level
    return a


def test_every_unit_is_localised_and_spares_the_rigid_vertices(two_subjects):
    m, (units, _) = two_subjects
    rigid = np.asarray(m.dense_rigid)
    for au in ACTION_UNITS:
        d = np.linalg.norm(units.displacement(activation(au.code), activation(au.code)), axis=1)
        assert d.max() > 1.0, au.code
        assert np.median(d) < 0.5 * d.max(), au.code  # localised, not global
        assert d[rigid].max() < 0.5, au.code


def test_lip_corner_puller_moves_the_corners_up_and_out(two_subjects):
    m, (units, _) = two_subjects
    d = units.displacement(activation("AU12"), activation("AU12"))
    left, right = (
        m.feature("left_mouth_corner", dense=True),
        m.feature("right_mouth_corner", dense=True),
    )
    assert d[left, 1] > 3 and d[right, 1] > 3  # up
    assert d[left, 0] > 2 and d[right, 0] < -2  # outward on each side
    chin = m.feature("chin", dense=True)
    assert np.linalg.norm(d[chin]) < 0.3 * np.linalg.norm(d[left])


def test_one_side_only(two_subjects):
    m, (units, _) = two_subjects
    d = units.displacement(activation("AU12"), np.zeros(len(ACTION_UNITS)))
    left, right = (
        m.feature("left_mouth_corner", dense=True),
        m.feature("right_mouth_corner", dense=True),
    )
    assert np.linalg.norm(d[right]) > 3 and np.linalg.norm(d[left]) < 0.1 * np.linalg.norm(d[right])


def test_jaw_drop_opens_the_mouth_below_the_lip_line(two_subjects):
    m, (units, _) = two_subjects
    d = units.displacement(activation("AU26"), activation("AU26"))
    upper, lower = m.feature("upper_lip", dense=True), m.feature("lower_lip", dense=True)
    chin = m.feature("chin", dense=True)
    assert d[chin, 1] < -10 and d[lower, 1] < -5 and abs(d[upper, 1]) < 1.0
    pairs = m.dense_lip_pairs
    gap = np.linalg.norm(
        (units.anatomy.vertices + d)[pairs[:, 0]] - (units.anatomy.vertices + d)[pairs[:, 1]],
        axis=1,
    )
    assert gap.max() > 8  # the slit parts


def test_the_same_unit_moves_two_faces_differently(two_subjects):
    _, (a, b) = two_subjects
    for code in ("AU12", "AU4", "AU9"):
        da = a.displacement(activation(code), activation(code))
        db = b.displacement(activation(code), activation(code))
        diff = np.sqrt(((da - db) ** 2).sum(axis=1).mean())
        assert diff > 0.2 * np.sqrt((da**2).sum(axis=1).mean()), code


def test_units_are_linear_in_activation_except_the_jaw(two_subjects):
    _, (units, _) = two_subjects
    half = units.displacement(activation("AU1", 0.5), activation("AU1", 0.5))
    full = units.displacement(activation("AU1"), activation("AU1"))
    assert np.allclose(2 * half, full)
    assert np.allclose(
        units.displacement(np.zeros(len(ACTION_UNITS)), np.zeros(len(ACTION_UNITS))), 0
    )


def test_anatomy_scales_with_the_face():
    m = generic_model()
    x = np.zeros(len(PARAMETER_NAMES))
    x[PARAMETER_NAMES.index("mouth_width")] = 5.0
    wide = measure_anatomy(m, neutral_face(m, x))
    base = measure_anatomy(m, neutral_face(m, np.zeros(len(PARAMETER_NAMES))))
    assert wide.mouth_scale > base.mouth_scale + 0.1
    assert np.allclose(base.axes, np.eye(3), atol=0.05)
