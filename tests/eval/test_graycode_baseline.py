"""Tests of the Gray-code baseline (gem3d.eval.graycode_baseline) and of the arbitrary-image
projection it is simulated with (gem3d.tools.capture.field_sim.simulate_projection)."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.capture.field_sim import CaptureParams, simulate_fields, simulate_projection
from gem3d.tools.capture.rig import default_rig
from gem3d.tools.synth import surfaces

RIG = default_rig()
CLEAN = CaptureParams().noiseless()


def _stripe_image(pattern: int) -> np.ndarray:
    """The BCSL pattern as a projector image (H_p, W_p, 3), float 0/1."""
    window = RIG.window()
    bits = window.code.pattern_colors(pattern)[window.start : window.start + window.count] > 0
    stripe = np.floor((np.arange(RIG.projector.width) + 0.5) / RIG.stripe_width_px).astype(int)
    image = np.zeros((RIG.projector.height, RIG.projector.width, 3))
    inside = stripe < window.count
    image[:, inside] = bits[stripe[inside]]
    return image


def test_projection_of_the_stripes_is_the_bcsl_frame() -> None:
    plane = surfaces.plane(80.0, 60.0, center=(0.0, 0.0, 700.0), yaw_deg=15.0, n=11)
    fields, truth = simulate_fields(RIG, (plane.vertices, plane.vertices), plane.faces,
                                    params=CLEAN, return_truth=True)  # fmt: skip
    image = _stripe_image(0)
    field0, t0 = simulate_projection(RIG, plane.vertices, plane.faces, image, parity=0,
                                     params=CLEAN, return_truth=True)  # fmt: skip
    field1 = simulate_projection(RIG, plane.vertices, plane.faces, 1.0 - image, parity=1,
                                 params=CLEAN)  # fmt: skip
    assert np.array_equal(field0, fields[0]) and np.array_equal(field1, fields[1])
    assert np.array_equal(t0.column, truth.fields[0].column, equal_nan=True)
    assert np.array_equal(t0.depth, truth.fields[0].depth, equal_nan=True)
    frame, (f0, f1) = simulate_projection(RIG, plane.vertices, plane.faces, image,
                                          params=CLEAN, return_truth=True)  # fmt: skip
    assert frame.shape == (480, 640, 3) and np.array_equal(frame[0::2], fields[0])
    assert (f0.frame_row_offset, f1.frame_row_offset) == (0, 1)
    assert np.array_equal(f1.depth, truth.fields[1].depth, equal_nan=True)


def test_projection_images_and_inputs() -> None:
    plane = surfaces.plane(60.0, 60.0, n=5)
    grey = np.zeros((768, 1024), np.uint8)
    grey[:, ::2] = 255
    a = simulate_projection(RIG, plane.vertices, plane.faces, grey, parity=0, params=CLEAN)
    b = simulate_projection(RIG, plane.vertices, plane.faces, grey / 255.0, parity=0,
                            params=CLEAN)  # fmt: skip
    rgb = simulate_projection(RIG, plane.vertices, plane.faces, np.repeat(grey[..., None], 3, 2),
                              parity=0, params=CLEAN)  # fmt: skip
    assert a.shape == (240, 640, 3) and np.array_equal(a, b) and np.array_equal(a, rgb)
    dark = simulate_projection(RIG, plane.vertices, plane.faces, 0 * grey, parity=0, params=CLEAN)
    assert dark.sum() < a.sum()
    noisy = [simulate_projection(RIG, plane.vertices, plane.faces, grey, seed=s) for s in (1, 1, 2)]
    assert np.array_equal(noisy[0], noisy[1]) and not np.array_equal(noisy[0], noisy[2])
    with pytest.raises(ValueError, match="image"):
        simulate_projection(RIG, plane.vertices, plane.faces, grey[:100])
    with pytest.raises(ValueError, match="vertices"):
        simulate_projection(RIG, (plane.vertices, plane.vertices), plane.faces, grey)
    with pytest.raises(ValueError, match="parity"):
        simulate_projection(RIG, plane.vertices, plane.faces, grey, parity=2)


def test_opencv_decodes_its_own_patterns() -> None:
    pytest.importorskip("cv2")
    from gem3d.eval import graycode_baseline as gb

    patterns, black, white = gb.graycode_images(gb.graycode_pattern(RIG))
    assert len(patterns) == 40 and patterns[0].shape == (768, 1024)
    assert black.max() == 0 and white.min() == 255
    strip = [np.ascontiguousarray(im[380:382]) for im in [*patterns, black, white]]
    columns = gb.decode_graycode(RIG, strip)
    assert np.array_equal(columns, np.tile(np.arange(1024.0), (2, 1)))


@pytest.fixture(scope="module")
def plane_result() -> dict:
    pytest.importorskip("cv2")
    from gem3d.eval import graycode_baseline as gb

    return gb.run(seed=0, scene="plane")


def test_graycode_recovers_a_plane_to_sub_mm(plane_result) -> None:
    g = plane_result["graycode"]
    assert g["depth_rms_mm"] < 0.5 and g["depth_p95_mm"] < 1.0  # integer columns: ~0.3 mm
    assert abs(g["depth_bias_mm"]) < 0.1
    assert g["depth_rms_all_mm"] < 1.0
    assert 0.5 < g["decoded_share"] <= g["decoded_share_column_bits_only"] <= 1.0
    assert g["wrong_share"] - g["unlit_share"] < 1e-3  # only the plane's blurred rim
    assert g["points"] > 20_000


def test_both_methods_and_frames_needed(plane_result) -> None:
    from gem3d.eval import graycode_baseline as gb

    g, b = plane_result["graycode"], plane_result["bcsl"]
    assert (g["pattern_images"], g["shadow_mask_images"], g["camera_images"]) == (40, 2, 42)
    assert (g["frames"], g["frames_one_image_per_field"], g["column_only_images"]) == (42, 21, 22)
    assert g["seconds"] == pytest.approx(1.4)
    assert (b["frames"], b["camera_images"], b["status"]) == (2, 4, "ok")
    assert b["seconds"] == pytest.approx(2 / 30)
    assert b["correct_share"] > 0.95 and b["depth_rms_mm"] < 0.5
    assert 0 < b["points"] < g["points"]  # boundaries only, against every lit pixel
    report = gb.format_report(plane_result)
    assert "Gray code" in report and "BCSL" in report and "42" in report
    with pytest.raises(ValueError, match="scene"):
        gb.make_scene("teapot")
