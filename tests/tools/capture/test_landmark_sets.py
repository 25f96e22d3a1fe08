"""Standard landmark sets: every table gives the generic model's 22 names, iBUG-68 read as
text and as menpo LJSON (by its labels) give the same points, conventions are told from the
file and a file of another convention than --landmarks asks is refused."""

import json

import numpy as np
import pytest
from realscan import LJSON, ibug_points

from gem3d.dataset import GemFileError
from gem3d.tools.capture import landmark_sets
from gem3d.tools.capture.scans import ScanUnreadable, read_landmarks
from gem3d.tools.face.topology import generic_model

NAMES = generic_model().feature_names


@pytest.mark.parametrize("convention", list(landmark_sets.TABLES))
def test_each_table_maps_every_feature_name_to_points_of_its_set(convention):
    table = landmark_sets.TABLES[convention]
    assert tuple(table) == NAMES  # every name, in the model's order
    n = landmark_sets.SIZES[convention]
    used = [i for rows in table.values() for i in rows]
    assert all(0 <= i < n for i in used) and len(set(used)) == len(used)
    points = np.arange(n * 3, dtype=float).reshape(n, 3)
    features = landmark_sets.to_features(points, convention)
    for k, name in enumerate(NAMES):
        rows = table[name]
        expected = points[list(rows)].mean(axis=0) if rows else np.full(3, np.nan)
        np.testing.assert_array_equal(features[k], expected)


def test_ibug_sides_are_the_subjects():
    """On the real scan (x toward the subject's left), each 'right' feature lies right of
    its 'left' twin, brows above eyes above the nose tip above the lips above the chin."""
    f = dict(zip(NAMES, landmark_sets.to_features(ibug_points(), "ibug68"), strict=True))
    for part in ("brow_outer", "eye_outer", "eye_inner", "nose_wing", "mouth_corner"):
        assert f[f"right_{part}"][0] < f[f"left_{part}"][0], part
    heights = [f[n][1] for n in ("right_brow_mid", "right_upper_lid", "nose_tip", "upper_lip",
                                 "lower_lip", "chin")]  # fmt: skip
    assert heights == sorted(heights, reverse=True)


def test_ibug_text_and_ljson_give_the_same_22_points(tmp_path):
    text = tmp_path / "0000.landmarks.txt"
    text.write_text("".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in ibug_points().tolist()), "utf-8")
    from_text = read_landmarks(text, NAMES)
    from_ljson = read_landmarks(LJSON, NAMES)
    np.testing.assert_array_equal(from_text, from_ljson)
    assert np.isfinite(from_ljson).all()
    np.testing.assert_array_equal(read_landmarks(text, NAMES, "ibug68"), from_text)


def test_ljson_is_read_by_its_labels_not_its_order(tmp_path):
    """The shipped file keeps the eyes before the brows; reordering its points and masks
    together changes nothing."""
    doc = json.loads(LJSON.read_text("utf-8"))
    group = doc["groups"]["LJSON"]
    order = np.random.default_rng(0).permutation(68)
    points = np.array(group["landmarks"]["points"])
    group["landmarks"]["points"] = points[order].tolist()
    where = np.argsort(order)  # new position of each old point
    for label in group["labels"]:
        label["mask"] = where[label["mask"]].tolist()
    path = tmp_path / "0000.ljson"
    path.write_text(json.dumps(doc), "utf-8")
    np.testing.assert_array_equal(read_landmarks(path, NAMES), read_landmarks(LJSON, NAMES))


def test_conventions_are_told_from_the_file_and_checked(tmp_path):
    bu = tmp_path / "0000.landmarks.txt"
    bu.write_text("".join(f"{i} {i} {i}\n" for i in range(83)), "utf-8")
    features = read_landmarks(bu, NAMES)
    assert np.isnan(features[NAMES.index("nose_tip")]).all()  # BU-4DFE's 83 have none
    assert features[NAMES.index("chin")][0] == 75
    with pytest.raises(GemFileError, match="holds bu4dfe83 landmarks, not ibug68"):
        read_landmarks(bu, NAMES, "ibug68")
    with pytest.raises(GemFileError, match="holds ibug68 landmarks, not gem3d22"):
        read_landmarks(LJSON, NAMES, "gem3d22")
    odd = tmp_path / "0001.landmarks.txt"
    odd.write_text("1 2 3\n" * 50, "utf-8")
    with pytest.raises(GemFileError, match="50 'x y z' lines: not a standard landmark set"):
        read_landmarks(odd, NAMES)
    mixed = tmp_path / "0002.landmarks.txt"
    mixed.write_text("chin 1 2 3\n4 5 6\n", "utf-8")
    with pytest.raises(ScanUnreadable, match="line 2"):
        read_landmarks(mixed, NAMES)
    broken = tmp_path / "0003.ljson"
    broken.write_text('{"groups": {}}', "utf-8")
    with pytest.raises(ScanUnreadable, match="not menpo LJSON"):
        read_landmarks(broken, NAMES)
