"""One frame's fit (`frame_fit.FrameFit`): the dense mesh drawn onto a surface in steps, its
coarse vertices pinned; a weight per feature point."""

from dataclasses import replace

import numpy as np
import pytest

from gem3d.tools.face.topology import generic_model, triangulate
from gem3d.tools.register.frame_fit import dense_interpolation, vertex_normals
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.scan_residuals import ScanSurface
from gem3d.tools.register.scanned_video import ClosestPointSurface
from gem3d.tools.register.sequence_fit import frame_fit

MODEL = generic_model()
COARSE = MODEL.coarse_vertices.astype(np.float64)
DENSE = MODEL.dense_vertices.astype(np.float64)
TRIANGLES = triangulate(MODEL.dense_faces)


@pytest.fixture(scope="module")
def inflated():
    """The generic dense face 1.5 mm out along its normals: a scan the generic coarse mesh,
    upsampled with its detail, lies 1.5 mm under."""
    V = DENSE + 1.5 * vertex_normals(DENSE, MODEL.dense_faces)
    return ClosestPointSurface(V, TRIANGLES), ScanSurface(V, TRIANGLES)


def _dense(params, surface):
    fit = frame_fit(MODEL, params)
    return fit.dense(COARSE, surface, DENSE - fit.upsample @ COARSE)


def test_each_draw_of_the_dense_mesh_starts_from_the_last(inflated):
    surface, scan = inflated
    one, six = (_dense(RegistrationParams(dense_steps=k), surface) for k in (1, 6))
    d1, d6 = (np.nanmedian(scan.distances(x)) for x in (one, six))
    assert 0.1 < d1 < 0.5 and d6 < 0.05, (d1, d6)  # one draw stops short (the prior)


def test_pinned_the_dense_meshs_coarse_vertices_are_the_coarse_fits(inflated):
    surface, scan = inflated
    shared = np.asarray(MODEL.coarse_to_dense)
    free, pinned = (
        _dense(RegistrationParams(dense_steps=6, dense_pinned=p), surface) for p in (False, True)
    )
    assert np.median(np.linalg.norm(free[shared] - COARSE, axis=1)) > 1.0  # carried onto it
    assert np.array_equal(pinned[shared], COARSE)
    others = np.setdiff1d(np.arange(len(DENSE)), shared)
    assert np.nanmedian(scan.distances(pinned[others])) < 0.3  # the rest still drawn on


def test_a_weight_per_feature_point():
    """One weight for every point fits as that weight given once; a point weighted higher
    lands closer to its target."""
    fit = frame_fit(MODEL, replace(RegistrationParams(), refit_mm=None))
    surface = ClosestPointSurface(DENSE, TRIANGLES)
    features = np.asarray(MODEL.coarse_features)
    targets = COARSE[features] + np.random.default_rng(0).normal(0.0, 3.0, (len(features), 3))
    asap = fit.params.frame

    def fitted(weight):
        return fit.coarse(COARSE, targets, surface, None, asap, feature_weight=weight)

    once, each = fitted(1.0), fitted(np.ones(len(features)))
    assert np.array_equal(once, each)
    heavier = np.ones(len(features))
    heavier[0] = 20.0
    miss = [np.linalg.norm(x[features[0]] - targets[0]) for x in (once, fitted(heavier))]
    assert miss[1] < 0.5 * miss[0], miss


def test_the_mouths_dense_vertices_follow_a_narrow_bump_closer_biharmonically():
    model = generic_model()
    bilinear = model.upsample_matrix()
    smooth = dense_interpolation(model, ("mouth",))
    assert dense_interpolation(model, ("mouth",)) is smooth  # solved once per model
    coarse, dense = model.coarse_vertices.astype(float), model.dense_vertices.astype(float)

    def bump(x: np.ndarray) -> np.ndarray:  # the lower lip pulled down 10 mm, 10 mm wide
        return np.exp(-((x - [0.0, -70.0, 5.0]) ** 2).sum(axis=1) / 200.0)[:, None] * [0, -10, 0]

    mouth = model.dense_regions["mouth"]
    off = {
        k: np.linalg.norm(w @ bump(coarse) - bump(dense), axis=1)
        for k, w in (("bilinear", bilinear), ("smooth", smooth))
    }
    assert off["smooth"][mouth].max() < 0.6 * off["bilinear"][mouth].max()
    # constants are kept, the coarse vertices are themselves, outside the mouth: the patches
    np.testing.assert_allclose(smooth.sum(axis=1), 1.0)
    on = np.asarray(model.coarse_to_dense)
    np.testing.assert_allclose(smooth[on].toarray(), bilinear[on].toarray())
    outside = np.setdiff1d(np.arange(len(dense)), mouth)
    np.testing.assert_allclose(smooth[outside].toarray(), bilinear[outside].toarray())
    assert (dense_interpolation(model) != bilinear).nnz == 0  # no regions: the patches alone
