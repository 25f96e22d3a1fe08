"""One frame's fit (`frame_fit.FrameFit`): the dense mesh drawn onto a surface in steps, its
coarse vertices pinned; a weight per feature point."""

from dataclasses import replace

import numpy as np
import pytest

from gem3d.tools.face.topology import generic_model, triangulate
from gem3d.tools.register.frame_fit import (
    dense_interpolation,
    place_model,
    tangent_planes,
    vertex_normals,
)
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


class _TruthAlongRays:
    """A surface matched along camera rays that shows each vertex of a mesh the true one's
    depth on its own ray (a range surface without error)."""

    along_rays = True

    def __init__(self, truth: np.ndarray):
        self.truth = truth

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        return points * (self.truth[:, 2] / points[:, 2])[:, None]


def test_a_feature_points_depth_off_its_surface_is_followed_only_by_its_share():
    """The nose tip's point lifted 6 mm deep (onto the skin behind it): pulled with its whole
    depth the vertex follows it there, with none it stays on its own surface."""
    fit = frame_fit(MODEL, replace(RegistrationParams(), refit_mm=None))
    truth = COARSE * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)  # facing the camera at the origin
    features = np.asarray(MODEL.coarse_features)
    targets = truth[features].copy()
    k = MODEL.feature_names.index("nose_tip")
    targets[k] *= 1.0 + 6.0 / np.linalg.norm(targets[k])
    surface = _TruthAlongRays(truth)

    def miss(share):
        x = fit.coarse(truth, targets, surface, None, fit.params.frame, depth_share=share)
        return np.linalg.norm(x[features[k]] - truth[features[k]])

    assert miss(1.0) > 2.0 and miss(0.0) < 0.1, (miss(1.0), miss(0.0))


class _TruthWithHole(_TruthAlongRays):
    """The true depth on each vertex's ray but at the `hole` vertices, which have none."""

    def __init__(self, truth: np.ndarray, hole: np.ndarray):
        super().__init__(truth)
        self.hole = hole

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        out = super().project_onto(points)
        out[self.hole] = np.nan
        return out


def test_skin_with_no_surface_is_pulled_across_its_line_of_sight():
    """Skin beside a mouth corner slid 5 mm sideways where the surface has a hole (the
    stripes lost in the corner's shadow): with its lines of sight the fit follows it there
    as closely as with its skin points lifted onto a surface; without, it stays put."""
    fit = frame_fit(MODEL, replace(RegistrationParams(), refit_mm=None))
    prior = COARSE * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)  # facing the camera at the origin
    corner = COARSE[MODEL.feature("right_mouth_corner")]
    near = np.linalg.norm(COARSE - corner, axis=1) < 12.0
    hole = near & ~np.isin(np.arange(len(COARSE)), MODEL.coarse_features)
    truth = prior.copy()
    truth[hole] += (5.0, 0.0, 0.0)
    features = np.asarray(MODEL.coarse_features)
    sights = np.full(truth.shape, np.nan)
    sights[hole] = truth[hole] / np.linalg.norm(truth[hole], axis=1, keepdims=True)
    surface = _TruthWithHole(truth, hole)

    lifted = np.where(hole[:, None], truth, np.nan)  # the skin points, had it a surface

    def miss(skin, skin_sights=None):  # mean distance to the truth
        x = fit.coarse(prior, truth[features], surface, skin, fit.params.frame, None, None, 1.0,
                       skin_sights)  # fmt: skip
        return np.linalg.norm(x[hole] - truth[hole], axis=1).mean()

    assert hole.sum() >= 3
    seen, points, unseen = miss(None, sights), miss(lifted), miss(None)
    assert seen < 1.05 * points < 2.0 and unseen > 4.5, (seen, points, unseen)
    elsewhere = sights.copy()  # lines through the prior's skin: a skin point wins over them
    elsewhere[hole] = prior[hole] / np.linalg.norm(prior[hole], axis=1, keepdims=True)
    assert miss(lifted, elsewhere) == points


def test_a_neutral_is_placed_where_the_planes_hold_it_not_where_a_points_depth_is():
    """A hand-fitted neutral placed on points 0.7 mm off across their lines of sight and lifted
    too deep where the range data miss the skin (as measured: the nose's 3 mm, the lids' 1):
    from the points alone it sits 0.6 mm back; held by the surface's planes as well, with no
    share of the depths, it is on the surface and nearer the truth."""
    truth = COARSE * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    targets = truth[np.asarray(MODEL.coarse_features)]
    sight = targets / np.linalg.norm(targets, axis=1, keepdims=True)
    noise = np.random.default_rng(0).normal(0.0, 0.7, targets.shape)
    noise -= (noise * sight).sum(axis=1, keepdims=True) * sight
    deep = [3.0 if "nose" in n else 1.0 if "lid" in n else 0.0 for n in MODEL.feature_names]
    targets = targets + noise + np.array(deep)[:, None] * sight
    planes = tangent_planes(_TruthAlongRays(truth), MODEL.coarse_faces, 0.3)
    alone = place_model(MODEL, targets, COARSE, planes=planes, pose_from_planes=False)
    held = place_model(MODEL, targets, COARSE, planes=planes, depth_share=0.0)
    miss = [np.sqrt(np.mean(np.sum((x - truth) ** 2, axis=1))) for x in (alone, held)]
    assert miss[0] > 0.5 and miss[1] < 0.25, miss
    assert np.abs(held - truth)[:, 2].mean() < 0.02
