import time

import h5py
import numpy as np

from gem3d.dataset import compute_content_id, open_file
from gem3d.dataset.example import write_example


def test_same_data_gives_same_id(tmp_path):
    a = write_example(tmp_path / "a.h5", seed=3)
    time.sleep(1.1)  # a different creation time must not matter
    b = write_example(tmp_path / "b.h5", seed=3)
    assert a == b and a.startswith("sha256:")
    with open_file(tmp_path / "a.h5") as f:
        assert f.content_id == a


def test_one_changed_value_changes_the_id(example):
    path = example("database")
    with h5py.File(path, "r+") as f:
        before = compute_content_id(f)
        f["videos/S01_anger/coarse"][0, 0, 0] += 0.001
        assert compute_content_id(f) != before


def test_one_changed_attribute_changes_the_id(example):
    path = example("database")
    with h5py.File(path, "r+") as f:
        before = compute_content_id(f)
        f["videos/S01_anger"].attrs["fps"] = 25.0
        assert compute_content_id(f) != before


def test_ground_truth_creation_time_and_layout_do_not_count(example):
    path = example("database")
    with h5py.File(path, "r+") as f:
        before = compute_content_id(f)
        del f["videos/S01_anger/ground_truth"]
        f.attrs["created"] = "1999-01-01T00:00:00+00:00"
        data = f["videos/S01_anger/dense"][()]
        del f["videos/S01_anger/dense"]
        f["videos/S01_anger"].create_dataset("dense", data=data, chunks=(2, 7, 3))
        assert compute_content_id(f) == before


def test_seed_changes_the_id(tmp_path):
    assert write_example(tmp_path / "a.h5", seed=1) != write_example(tmp_path / "b.h5", seed=2)


def test_id_of_strings_is_stable(example):
    path = example("database")
    with h5py.File(path, "r+") as f:
        before = compute_content_id(f)
        names = f["model/feature_points/names"].asstr()[()]
        assert isinstance(names[0], str) and len(names) == 3
        f["model/feature_points/names"][0] = "other"
        assert compute_content_id(f) != before
        f["model/feature_points/names"][0] = names[0]
        assert compute_content_id(f) == before
        assert np.asarray(names).dtype == object
