import h5py
import numpy as np
import pytest

from gem3d.dataset import GemFileError, LazyArray, open_file


def test_mapping_protocol(example):
    with open_file(example()) as db:
        assert set(db) == {"model", "sessions", "splits", "subjects", "videos"}
        assert "videos/S01_anger" in db and "videos/nope" not in db
        node = db["subjects/S01"]
        assert node.id == "S01" and node.attrs["sex"] == "female"
        arr = db["model/coarse/vertices"]
        assert isinstance(arr, LazyArray) and arr.shape == (16, 3) and len(arr) == 16
        assert np.asarray(arr).dtype == np.float32
        assert db["model/feature_points/names"][()].tolist() == [
            "right_eye_inner",
            "left_eye_inner",
            "nose_tip",
        ]


def test_kind_is_checked(example):
    with pytest.raises(GemFileError, match="is a 'captures' file; this needs a 'database' file"):
        open_file(example("captures"), ("database",))


def test_newer_major_is_refused(example):
    p = example()
    with h5py.File(p, "r+") as f:
        f.attrs["gem3d_schema_version"] = "3.1.0"
    with pytest.raises(GemFileError, match="newer than this gem3d reads"):
        open_file(p)


def test_not_a_gem3d_file(tmp_path):
    with h5py.File(tmp_path / "plain.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(GemFileError, match="not a gem3d file"):
        open_file(tmp_path / "plain.h5")


def test_reader_never_follows_links_out_of_the_folder(example, tmp_path):
    outside = tmp_path.parent / f"{tmp_path.name}-o.h5"
    with h5py.File(outside, "w") as g:
        g["secret"] = 42
    p = example()
    with h5py.File(p, "r+") as f:
        f["videos/S01_anger/leak"] = h5py.ExternalLink(str(outside), "/secret")
    with pytest.raises(GemFileError, match="refusing to read outside the file"):
        open_file(p)


def test_corrupt_chunk_is_an_error_not_garbage(example):
    p = example()
    with h5py.File(p, "r") as f:
        offset = f["videos/S01_anger/dense"].id.get_chunk_info(0).byte_offset
    with open(p, "r+b") as fh:
        fh.seek(offset + 3)
        fh.write(b"\x99\x98")
    with open_file(p) as db, pytest.raises(GemFileError, match="checksum mismatch"):
        db["videos/S01_anger/dense"][0]
