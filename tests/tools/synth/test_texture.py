"""Tests of the per-subject albedo texture generator (gem3d.tools.synth.texture)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from gem3d.tools.face.mean_face import plane_to_uv, uv_to_plane
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth.skin_colour import (
    SkinTraits,
    linear_to_srgb,
    sample_traits,
    skin_reflectance,
    srgb_to_linear,
)
from gem3d.tools.synth.texture import albedo_texture

SIZE = 512
TEXELS_PER_MM = SIZE / float(np.diff(uv_to_plane(np.array([[0.0, 0.0], [1.0, 0.0]]))[:, 0])[0])
EXTREMES = {
    "very fair, blond": SkinTraits(
        melanin=0.08, haemoglobin=0.35, brow_rgb=(0.6, 0.48, 0.34), brow_density=0.6,
        lip_redness=2.0, pores=0.3, blotchiness=0.2,
    ),
    "very dark": SkinTraits(
        melanin=3.3, haemoglobin=0.6, brow_rgb=(0.12, 0.1, 0.09), lip_pigment=1.4,
        pores=0.3, blotchiness=0.2,
    ),
}  # fmt: skip


@pytest.fixture(scope="module")
def model():
    return generic_model()


@pytest.fixture(scope="module")
def subjects(model):
    """(name, traits, texture): four sampled subjects (two of each sex) and two extremes."""
    out = []
    for seed, sex in enumerate(["female", "male", "female", "male"]):
        rng = np.random.default_rng(seed)
        traits = sample_traits(rng, sex)
        out.append((f"{sex} {seed}", traits, albedo_texture(model, traits, rng, SIZE)))
    for k, (name, traits) in enumerate(EXTREMES.items()):
        out.append((name, traits, albedo_texture(model, traits, np.random.default_rng(k), SIZE)))
    return out


def texel(xy_mm: np.ndarray) -> np.ndarray:
    """Fractional (row, column) of flattened-plane points (n, 2), texel centres at +0.5."""
    uv = plane_to_uv(np.atleast_2d(xy_mm))
    return np.column_stack([(1.0 - uv[:, 1]) * SIZE - 0.5, uv[:, 0] * SIZE - 0.5])


def luminance(tex: np.ndarray) -> np.ndarray:
    return tex.astype(np.float64) @ (0.299, 0.587, 0.114)


def disk_mean(img: np.ndarray, xy_mm, radius_mm: float) -> np.ndarray:
    """Mean of img (H, W) or (H, W, C) over a disk in the plane."""
    r, c = texel(np.asarray(xy_mm, dtype=np.float64))[0]
    k = int(np.ceil(radius_mm * TEXELS_PER_MM)) + 1
    r0, c0 = max(int(r) - k, 0), max(int(c) - k, 0)
    rr, cc = np.mgrid[r0 : int(r) + k + 1, c0 : int(c) + k + 1]
    mask = np.hypot(rr - r, cc - c) <= radius_mm * TEXELS_PER_MM
    return img[rr[mask], cc[mask]].mean(axis=0)


def shi_tomasi(gray: np.ndarray, sigma_mm: float = 2.0) -> np.ndarray:
    """Smaller eigenvalue of the structure tensor of relative contrast (percent of the
    local mean), Gaussian window of sigma_mm: (percent / texel)^2."""
    g = 100.0 * gray / ndimage.gaussian_filter(gray, 6.0 * TEXELS_PER_MM)
    gx, gy = ndimage.sobel(g, 1) / 8.0, ndimage.sobel(g, 0) / 8.0
    s = sigma_mm * TEXELS_PER_MM
    a, b, c = (ndimage.gaussian_filter(q, s) for q in (gx * gx, gx * gy, gy * gy))
    return 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)


def feature_xy(model) -> dict[str, np.ndarray]:
    xy = uv_to_plane(model.dense_texcoords[model.dense_features])
    return dict(zip(model.feature_names, xy, strict=True))


def test_shape_dtype_and_determinism(model):
    a = np.random.default_rng(7)
    b = np.random.default_rng(7)
    ta, tb = sample_traits(a, "female"), sample_traits(b, "female")
    assert ta == tb
    tex_a, tex_b = albedo_texture(model, ta, a, 256), albedo_texture(model, tb, b, 256)
    assert tex_a.shape == (256, 256, 3) and tex_a.dtype == np.uint8
    np.testing.assert_array_equal(tex_a, tex_b)


def test_two_subjects_differ(subjects, model):
    (_, t0, x0), (_, t1, x1) = subjects[0], subjects[2]
    assert t0 != t1
    assert np.abs(x0.astype(int) - x1.astype(int)).mean() > 3.0
    # the same traits with another generator: the same person, other skin detail
    again = albedo_texture(model, t0, np.random.default_rng(99), SIZE)
    diff = np.abs(again.astype(int) - x0.astype(int))
    assert diff.mean() > 0.5
    assert np.abs(again.reshape(-1, 3).mean(0) - x0.reshape(-1, 3).mean(0)).max() < 3.0


def test_brows_darker_than_forehead(subjects, model):
    f = feature_xy(model)
    for name, _, tex in subjects:
        lum = luminance(tex)
        forehead = disk_mean(lum, (0.0, 45.0), 8.0)
        for side in ("right", "left"):
            brow = disk_mean(lum, f[f"{side}_brow_mid"], 1.5)
            assert brow < 0.88 * forehead, (name, side, brow, forehead)


def test_lips_redder_than_cheeks(subjects, model):
    f = feature_xy(model)
    for name, _, tex in subjects:
        rgb = tex.astype(np.float64)
        lips = [disk_mean(rgb, f["upper_lip"] + (0.0, -2.5), 1.0)]
        lips.append(disk_mean(rgb, f["lower_lip"] + (0.0, 3.0), 1.2))
        cheek = disk_mean(rgb, f["left_lower_lid"] + (8.0, -28.0), 6.0)
        for lip in lips:
            assert lip[0] / lip[1] > cheek[0] / cheek[1] + 0.15, (name, lip, cheek)


@pytest.fixture(scope="module")
def scores(subjects) -> list[np.ndarray]:
    """Shi-Tomasi score maps of the subjects' textures."""
    return [shi_tomasi(luminance(tex)) for _, _, tex in subjects]


@pytest.fixture(scope="module")
def noise_floor() -> float:
    """Shi-Tomasi score of a flat patch with 1 % noise (what a camera adds)."""
    rng = np.random.default_rng(0)
    floor = float(np.median(shi_tomasi(150.0 * (1.0 + 0.01 * rng.standard_normal((128, 128))))))
    assert 0.05 < floor < 0.5
    return floor


def test_feature_points_have_local_contrast(subjects, scores, noise_floor, model):
    """Shi-Tomasi score at each of the 22 feature points well above that of a flat, noisy
    patch, the level where pyramidal Lucas-Kanade has nothing to lock on."""
    rc = texel(np.array(list(feature_xy(model).values())))
    for (name, _, _), score_map in zip(subjects, scores, strict=True):
        score = ndimage.map_coordinates(score_map, rc.T, order=1)
        weak = {
            n: round(s / noise_floor, 1)
            for n, s in zip(model.feature_names, score, strict=True)
            if s < 8 * noise_floor
        }
        assert not weak, (name, weak)


def test_skin_is_not_flat(subjects, scores, noise_floor):
    """Pores, grain and blotches: bare skin has texture at the texel and patch scale."""
    bare = np.array([(0.0, 45.0), (-40.0, 40.0), (45.0, -30.0), (-45.0, -30.0), (50.0, -75.0)])
    for (name, _, tex), score_map in zip(subjects, scores, strict=True):
        lum = luminance(tex)
        score = ndimage.map_coordinates(score_map, texel(bare).T, order=1)
        assert np.median(score) > 2.0 * noise_floor, (name, score / noise_floor)
        for r, c in texel(bare).astype(int):  # 8 mm patches vary by more than 1 %
            patch = lum[r - 8 : r + 9, c - 8 : c + 9]
            assert patch.std() / patch.mean() > 0.01, name


def test_realistic_value_range(subjects, model):
    f = feature_xy(model)
    lum_by_name = {}
    for name, traits, tex in subjects:
        assert 0 < tex.min() and tex.max() < 255, name  # nothing pure black or white
        lum = luminance(tex)
        skin = [disk_mean(lum, xy, 6.0) for xy in [(0.0, 45.0), (-40.0, -30.0), (40.0, -30.0)]]
        assert 25.0 < min(skin) and max(skin) < 240.0, (name, skin)
        lum_by_name[name] = np.mean(skin)
        # the painted mean skin matches the traits' nominal colour
        expected = np.asarray(traits.skin_rgb) * 255.0
        forehead = disk_mean(tex.astype(np.float64), (0.0, 45.0), 10.0)
        assert np.abs(forehead - expected).max() < 25.0, (name, forehead, expected)
        assert disk_mean(lum, f["nose_tip"], 1.0) > 20.0
    assert lum_by_name["very fair, blond"] > 2.0 * lum_by_name["very dark"]


def test_texture_follows_the_topology(model, subjects):
    """Moving the model's texture coordinates moves the painted features with them."""
    shift = 8  # texels, toward +u (image columns)
    moved = dataclasses.replace(
        model, dense_texcoords=model.dense_texcoords + np.float32((shift / SIZE, 0.0))
    )
    traits = subjects[0][1]
    a = albedo_texture(model, traits, np.random.default_rng(3), SIZE)
    b = albedo_texture(moved, traits, np.random.default_rng(3), SIZE)
    for dark in (lambda t: luminance(t) < 60.0, lambda t: t[..., 0] / (t[..., 1] + 1.0) > 1.5):
        ma, mb = dark(a), dark(b)  # eye openings and lashes; lips
        ma_shifted = np.zeros_like(ma)
        ma_shifted[:, shift:] = ma[:, :-shift]
        iou = (ma_shifted & mb).sum() / (ma_shifted | mb).sum()
        assert ma.sum() > 100 and iou > 0.8, iou


def test_eye_openings_are_dark_and_lips_have_a_commissure(subjects, model):
    f = feature_xy(model)
    for name, _, tex in subjects:
        lum = luminance(tex)
        for side in ("right", "left"):
            centre = 0.5 * (f[f"{side}_upper_lid"] + f[f"{side}_lower_lid"])
            assert disk_mean(lum, centre, 1.5) < 0.5 * disk_mean(lum, centre + (0, 25.0), 4.0)
            corner = f[f"{side}_mouth_corner"]
            cheek = disk_mean(lum, corner + (10.0 * np.sign(corner[0]), 0.0), 2.0)
            assert disk_mean(lum, corner, 0.5) < 0.85 * cheek, name


def test_sample_traits_variety():
    rng = np.random.default_rng(1)
    females = [sample_traits(rng, "female") for _ in range(300)]
    males = [sample_traits(rng, "male") for _ in range(300)]
    melanin = np.array([t.melanin for t in females + males])
    assert melanin.min() < 0.2 and melanin.max() > 2.5 and np.mean(melanin > 1.2) > 0.15
    assert all(t.stubble == 0.0 for t in females)
    assert 0.3 < np.mean([t.stubble > 0 for t in males]) < 0.7
    assert np.mean([t.freckles > 0.2 for t in females]) > 0.05
    brows = np.array([t.brow_rgb for t in females])
    assert brows.std(axis=0).min() > 0.03
    assert np.mean([t.brow_thickness for t in males]) > np.mean([t.brow_thickness for t in females])
    assert isinstance(sample_traits(rng, "unknown"), SkinTraits)
    with pytest.raises(ValueError, match="sex"):
        sample_traits(rng, "f")


def test_traits_validation_and_colour_model():
    with pytest.raises(ValueError, match="melanin"):
        SkinTraits(melanin=-1.0)
    with pytest.raises(ValueError, match="brow_rgb"):
        SkinTraits(brow_rgb=(1.2, 0.0, 0.0))
    with pytest.raises(ValueError, match="size"):
        albedo_texture(generic_model(), SkinTraits(), np.random.default_rng(0), size=32)
    m = np.linspace(0.05, 3.5, 20)
    rgb = skin_reflectance(m, np.full_like(m, 0.5))
    assert rgb.shape == (20, 3) and np.all(np.diff(rgb, axis=0) < 0)  # melanin darkens
    pale, ruddy = skin_reflectance([0.3, 0.3], [0.2, 1.0])
    assert ruddy[0] / ruddy[1] > pale[0] / pale[1]  # blood reddens
    x = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, atol=1e-12)
