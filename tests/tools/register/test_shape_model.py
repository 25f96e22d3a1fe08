"""The neutral shape model: learned by PCA, fitted to points and tangent planes."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from gem3d.tools.face.pose import rigid_align, weighted_kabsch
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register import shape_model
from gem3d.tools.register.frame_fit import place_model
from gem3d.tools.register.shape_model import learn_shape_model, population_shape_model
from gem3d.tools.synth.identity import neutral_face, sample_identity

FEATURES = np.arange(8)
N_VERTICES = 40


def population(rng, n=60):
    """A linear population: a random mean and three modes, the third zero at the features
    and along z elsewhere (the points cannot see it, the planes z = const can)."""
    mean = rng.normal(0.0, 30.0, (N_VERTICES, 3))
    modes = rng.normal(0.0, 1.0, (3, N_VERTICES, 3))
    modes[2] = 0.0
    modes[2, 8:, 2] = 1.0
    coefficients = rng.normal(0.0, 1.0, (n, 3)) * (4.0, 2.0, 3.0)
    return mean, modes, mean + np.einsum("nk,kvd->nvd", coefficients, modes)


def moved(X, seed=1):
    R = Rotation.from_rotvec(np.random.default_rng(seed).normal(0, 0.3, 3)).as_matrix()
    return X @ R.T + (5.0, -3.0, 700.0)


def z_planes(truth):
    """Planes through each true vertex, normal to z (what a surface seen head-on shows)."""
    normals = np.tile((0.0, 0.0, 1.0), (len(truth), 1))
    return lambda x: (truth, normals)


def rms(placed, truth):
    return np.sqrt(np.mean(np.sum((placed - truth) ** 2, axis=1)))


def test_learned_modes_span_the_population():
    rng = np.random.default_rng(0)
    _, _, X = population(rng)
    shape = learn_shape_model(X, 10)
    assert shape.modes.shape == (3, N_VERTICES, 3)  # rank 3: no more modes than that
    np.testing.assert_allclose(
        np.einsum("kvd,lvd->kl", shape.modes, shape.modes), np.eye(3), atol=1e-9
    )
    coefficients = np.einsum("nvd,kvd->nk", X - shape.mean, shape.modes)
    np.testing.assert_allclose(
        shape.mean + np.einsum("nk,kvd->nvd", coefficients, shape.modes), X, atol=1e-9
    )
    np.testing.assert_allclose(shape.sd, coefficients.std(axis=0, ddof=1), rtol=1e-9)


def test_fit_recovers_a_new_face_from_its_points_and_planes():
    rng = np.random.default_rng(1)
    mean, modes, X = population(rng)
    shape = learn_shape_model(X, 3)
    truth = mean + np.einsum("k,kvd->vd", [3.0, -2.0, 4.0], modes)
    target = moved(truth)
    targets = target[FEATURES].copy()
    targets[3] = np.nan  # a lost point
    points_only = shape.fit(FEATURES, targets, noise_mm=1e-3)
    with_planes = shape.fit(FEATURES, targets, z_planes(moved(truth, seed=1)), noise_mm=1e-3)
    # the points fix the first two modes and the pose; the third needs the planes
    np.testing.assert_allclose(points_only[FEATURES], target[FEATURES], atol=0.02)
    assert np.abs(points_only - target)[8:].max() > 1.0
    np.testing.assert_allclose(with_planes, target, atol=0.05)


def test_the_prior_shrinks_what_the_points_barely_show():
    rng = np.random.default_rng(2)
    _, _, X = population(rng)
    shape = learn_shape_model(X, 3)
    np.testing.assert_allclose(shape.fit(FEATURES, shape.mean[FEATURES]), shape.mean, atol=1e-9)
    truth = shape.shape(3.0 * shape.sd)
    sharp = shape.fit(FEATURES, truth[FEATURES], noise_mm=1e-3)
    vague = shape.fit(FEATURES, truth[FEATURES], noise_mm=100.0)
    change = [np.linalg.norm(rigid_align(x, shape.mean) - shape.mean) for x in (sharp, vague)]
    assert change[1] < 0.5 * change[0], change


def test_bad_input_is_refused():
    shape = learn_shape_model(population(np.random.default_rng(3))[2], 3)
    with pytest.raises(ValueError, match="too few feature points"):
        shape.fit(FEATURES, np.full((8, 3), np.nan))
    with pytest.raises(ValueError, match="expected neutral meshes"):
        learn_shape_model(np.zeros((1, 5, 3)), 3)


def test_population_model_places_a_new_identity_better_than_the_generic_model():
    model = generic_model()
    rng = np.random.default_rng(4)
    features = np.asarray(model.coarse_features)
    for sex in ("female", "male"):
        truth = moved(neutral_face(model, sample_identity(rng, sex))[model.coarse_to_dense])
        targets = truth[features] + rng.normal(0.0, 0.5, (len(features), 3))
        generic = rms(place_model(model, targets), truth)
        learned = rms(place_model(model, targets, shape=population_shape_model(30)), truth)
        assert learned < 0.7 * generic, (learned, generic)


def test_aligned_learning_ignores_each_face_s_rigid_frame():
    _, _, X = population(np.random.default_rng(5))
    moved_each = np.stack([moved(x, seed=k) for k, x in enumerate(X)])
    a, b = learn_shape_model(X, 3, align=True), learn_shape_model(moved_each, 3, align=True)
    np.testing.assert_allclose(a.sd, b.sd, rtol=1e-6)
    np.testing.assert_allclose(rigid_align(b.mean, a.mean), a.mean, atol=1e-6)


def test_the_population_model_is_the_same_whatever_blas_threads_the_process_has():
    """Learned with one BLAS thread, as a build's workers are pinned to: the process keeps the
    model, and one first learned with more threads fit the build's videos otherwise."""
    with threadpool_limits(1):
        pinned = learn_shape_model(shape_model._population(), 5)
    with threadpool_limits(2):
        kept = population_shape_model(5)
    assert np.array_equal(kept.modes, pinned.modes) and np.array_equal(kept.sd, pinned.sd)


def test_with_planes_a_points_depth_counts_its_share_and_the_planes_hold_the_pose():
    """A point lifted 6 mm deep along its line of sight: with no share of its depth the fit
    recovers the face exactly from the planes; with all of it the face is off."""
    rng = np.random.default_rng(4)
    mean, modes, X = population(rng)
    shape = learn_shape_model(X, 3)
    truth = moved(mean + np.einsum("k,kvd->vd", [3.0, -2.0, 4.0], modes))
    targets = truth[FEATURES].copy()
    targets[2] *= 1.0 + 6.0 / np.linalg.norm(targets[2])
    fits = [
        shape.fit(FEATURES, targets, z_planes(truth), noise_mm=1e-3, depth_share=share)
        for share in (1.0, 0.0)
    ]
    assert rms(fits[0], truth) > 0.2
    np.testing.assert_allclose(fits[1], truth, atol=1e-5)


def test_planes_far_from_the_fit_weigh_less_when_robust():
    """Planes of a fifth of the vertices 8 mm off: the robust fit keeps the face nearer."""
    rng = np.random.default_rng(5)
    mean, modes, X = population(rng)
    shape = learn_shape_model(X, 3)
    truth = moved(mean + np.einsum("k,kvd->vd", [3.0, -2.0, 4.0], modes))
    wrong = truth.copy()
    wrong[8:16, 2] += 8.0
    planes = z_planes(wrong)
    plain, robust = (
        shape.fit(FEATURES, truth[FEATURES], planes, noise_mm=1.0, robust_mm=r) for r in (None, 0.5)
    )
    assert rms(robust, truth) < 0.5 * rms(plain, truth), (rms(robust, truth), rms(plain, truth))


def test_the_most_probable_pose_of_a_face_of_the_model_is_its_own():
    """Faces the modes make, posed: their pose found within a tenth of a degree (the prior
    shrinks their coefficients a little), and far nearer than a rigid fit of the mean face,
    which their shapes turn."""
    model = population_shape_model(30)
    rng = np.random.default_rng(3)
    turns, rigid_turns = [], []
    for _ in range(5):
        face = model.shape(rng.normal(size=len(model.sd)) * model.sd)
        R = Rotation.from_rotvec(rng.normal(0, 0.3, 3)).as_matrix()
        found, shift = model.pose_of(face @ R.T + (5.0, -3.0, 700.0))
        rigid, _ = weighted_kabsch(model.mean, face @ R.T, np.ones(len(face)))
        turns.append(np.degrees(Rotation.from_matrix(found @ R.T).magnitude()))
        rigid_turns.append(np.degrees(Rotation.from_matrix(rigid @ R.T).magnitude()))
        np.testing.assert_allclose(
            face @ R.T + (5.0, -3.0, 700.0), face @ found.T + shift, atol=2.0
        )
    assert max(turns) < 0.1
    assert max(rigid_turns) > 3 * max(turns)
