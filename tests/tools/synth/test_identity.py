import numpy as np

from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth.identity import ANATOMY, PARAMETER_NAMES, neutral_face, sample_identity


def test_neutral_face_of_zero_identity_is_the_mean_face():
    m = generic_model()
    V = neutral_face(m, np.zeros(len(PARAMETER_NAMES)))
    assert V.shape == (4856, 3)
    assert np.abs(V - m.dense_vertices).max() < 1e-3


def test_subjects_differ_by_millimetres_at_feature_level():
    m = generic_model()
    rng = np.random.default_rng(4)
    faces = [neutral_face(m, sample_identity(rng, sex)) for sex in ("female", "male", "female")]
    feats = np.asarray(m.dense_features)
    for a in range(3):
        for b in range(a + 1, 3):
            d = np.linalg.norm(faces[a][feats] - faces[b][feats], axis=1)
            assert 1.5 < d.mean() < 15.0
    inner = [m.feature("right_eye_inner", dense=True), m.feature("left_eye_inner", dense=True)]
    for V in faces:  # the head frame's origin is the inner eye corners' midpoint
        assert np.allclose(V[inner].mean(axis=0), 0.0, atol=1e-9)


def test_each_anatomical_parameter_changes_the_face_where_it_should():
    m = generic_model()
    base = neutral_face(m, np.zeros(len(PARAMETER_NAMES)))
    mouth = m.feature("left_mouth_corner", dense=True), m.feature("right_mouth_corner", dense=True)
    for i, p in enumerate(ANATOMY):
        x = np.zeros(len(PARAMETER_NAMES))
        x[i] = 2 * p.sd
        assert np.abs(neutral_face(m, x) - base).max() > 0.5, p.name
    x = np.zeros(len(PARAMETER_NAMES))
    x[PARAMETER_NAMES.index("mouth_width")] = 3.0
    V = neutral_face(m, x)
    width = np.linalg.norm(V[mouth[0]] - V[mouth[1]]) - np.linalg.norm(
        base[mouth[0]] - base[mouth[1]]
    )
    assert 3.0 < width < 7.0


def test_sexes_differ_on_average():
    rng = np.random.default_rng(0)
    male = np.mean([sample_identity(rng, "male")[0] for _ in range(300)])
    female = np.mean([sample_identity(rng, "female")[0] for _ in range(300)])
    assert male - female > 0.02  # men's faces wider on average
