"""Units of a scan and its landmarks, told from a face's size: the real scan in metres or
centimetres is refused naming the file and the unit, --units converts it back exactly, and a
scan and landmarks in different units are refused."""

import numpy as np
import pytest
from realscan import EXPRESSION_FOLDER, SUBJECT, VIDEO, james_folder

from gem3d.dataset import GemFileError
from gem3d.tools.capture import scan_units
from gem3d.tools.capture.scans import ScanFolder
from gem3d.tools.face.topology import generic_model

NAMES = generic_model().feature_names


def first_frame(root, units=None):
    with ScanFolder(root) as scans:
        return next(scans.video(VIDEO).read_frames(NAMES, units=units))


@pytest.mark.parametrize("size, unit", [(320.0, "mm"), (32.0, "cm"), (0.32, "m"), (1e5, None)])
def test_the_unit_a_size_looks_like(size, unit):
    assert scan_units.apparent_unit(size, scan_units.SCAN_MM) == unit


def test_the_real_scan_in_millimetres_reads_as_it_is(tmp_path):
    frame = first_frame(james_folder(tmp_path))
    assert frame.reason == "ok" and 250 < scan_units.extent(frame.vertices) < 400


@pytest.mark.parametrize("unit, scale", [("m", 0.001), ("cm", 0.1)])
def test_a_scan_in_metres_or_centimetres_is_refused_and_converted(tmp_path, unit, scale):
    mm = first_frame(james_folder(tmp_path / "mm"))
    root = james_folder(tmp_path / unit, scale=scale)
    with pytest.raises(GemFileError) as refused:
        first_frame(root)
    line = str(refused.value)
    assert "\n" not in line and f"{SUBJECT}/{EXPRESSION_FOLDER}/0000.obj" in line
    assert f"looks like {scan_units.NAMES[unit]}" in line and f"--units {unit}" in line
    converted = first_frame(root, units=unit)
    np.testing.assert_allclose(converted.vertices, mm.vertices, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(converted.landmarks, mm.landmarks, rtol=1e-9, atol=1e-9)


def test_scan_and_landmarks_in_different_units_are_refused(tmp_path):
    scan_in_m = james_folder(tmp_path / "a", mesh_scale=0.001)  # landmarks left in mm
    with pytest.raises(GemFileError, match="0000.obj: looks like metres, but 0000.ljson like "
                       "millimetres: a scan and its landmarks must be in one unit"):  # fmt: skip
        first_frame(scan_in_m)
    with pytest.raises(GemFileError, match="0000.ljson: the landmarks .* not the size of a face"):
        first_frame(scan_in_m, units="m")  # one --units for both
    marks_in_m = james_folder(tmp_path / "b", scale=0.001, mesh_scale=1.0)
    with pytest.raises(GemFileError, match="0000.ljson: looks like metres, but 0000.obj like"):
        first_frame(marks_in_m)
