import h5py
import numpy as np
import pytest

from gem3d.dataset import GemFileError, curate, open_file, validate
from gem3d.dataset.example import write_example


def snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_drop_video(example, tmp_path):
    src = example()
    before = src.read_bytes()
    msgs = curate.drop_video(str(src), str(tmp_path / "out.h5"), "S01_anger")
    assert msgs == ["dropped video S01_anger"] and src.read_bytes() == before
    assert validate(tmp_path / "out.h5") == []
    with open_file(tmp_path / "out.h5") as f:
        assert "S01_anger" not in f.videos and len(f.videos) == 3
        with open_file(src) as g:
            assert f.attrs["source_ids"] == [g.content_id]


def test_drop_subject_removes_videos_and_splits(example, tmp_path):
    msgs = curate.drop_subject(str(example()), str(tmp_path / "out.h5"), "S02")
    assert "removed split holdout" in msgs[1]
    assert validate(tmp_path / "out.h5") == []
    with open_file(tmp_path / "out.h5") as f:
        assert set(f.subjects) == {"S01"} and all(v.subject == "S01" for v in f.videos.values())


def test_rename_subject_everywhere(example, tmp_path):
    curate.rename_subject(str(example()), str(tmp_path / "out.h5"), "S02", "P07")
    assert validate(tmp_path / "out.h5") == []
    with open_file(tmp_path / "out.h5") as f:
        assert set(f.subjects) == {"S01", "P07"}
        assert {v.subject for v in f.videos.values()} == {"S01", "P07"}
        assert f["splits/holdout/fold0/test"][()].tolist() == ["P07"]
    with pytest.raises(GemFileError, match="duplicate subject id 'S01'"):
        curate.rename_subject(str(example()), str(tmp_path / "x.h5"), "S02", "S01")


def test_in_place_replaces_atomically_and_needs_the_flag(example):
    src = example()
    with pytest.raises(GemFileError, match="--in-place"):
        curate.drop_video(str(src), str(src), "S01_anger")
    curate.drop_video(str(src), str(src), "S01_anger", in_place=True)
    with open_file(src) as f:
        assert "S01_anger" not in f.videos


def test_interrupted_curation_leaves_everything_as_it_was(example, tmp_path, monkeypatch):
    src = example()
    before = snapshot(tmp_path)
    calls = {"n": 0}
    real_copy = h5py.Group.copy

    def failing_copy(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_copy(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "copy", failing_copy)
    with pytest.raises(KeyboardInterrupt):
        curate.drop_video(str(src), str(tmp_path / "out.h5"), "S01_anger")
    calls["n"] = 0
    with pytest.raises(KeyboardInterrupt):
        curate.drop_video(str(src), str(src), "S01_anger", in_place=True)
    assert snapshot(tmp_path) == before


def test_merge_keeps_session_calibrations(tmp_path):
    write_example(tmp_path / "a.h5", n_subjects=1, seed=1)
    write_example(tmp_path / "b.h5", n_subjects=2, seed=2)
    with pytest.raises(GemFileError, match="duplicate subject id 'S01'"):
        curate.merge(str(tmp_path / "a.h5"), str(tmp_path / "b.h5"), str(tmp_path / "m.h5"))
    curate.rename_subject(str(tmp_path / "b.h5"), str(tmp_path / "b2.h5"), "S01", "S03")
    with h5py.File(tmp_path / "b2.h5", "r+") as f:
        f["sessions/session1/calibration/camera/matrix"][0, 0] = 900.0
        for v in list(f["videos"]):
            f.move(f"videos/{v}", f"videos/b_{v}")
    msgs = curate.merge(str(tmp_path / "a.h5"), str(tmp_path / "b2.h5"), str(tmp_path / "m.h5"))
    assert any("kept as session1_2" in m for m in msgs)
    assert validate(tmp_path / "m.h5") == []
    with open_file(tmp_path / "m.h5") as f:
        assert set(f.subjects) == {"S01", "S02", "S03"} and len(f.videos) == 6
        assert f["sessions/session1/calibration/camera/matrix"][0, 0] == 800.0
        assert f["sessions/session1_2/calibration/camera/matrix"][0, 0] == 900.0
        assert {v.attrs["session"] for v in f.videos.values() if v.id.startswith("b_")} == {
            "session1_2"
        }


def test_merge_refuses_other_kinds_and_models(example, tmp_path):
    with pytest.raises(GemFileError, match="can't merge"):
        curate.merge(str(example()), str(example("captures")), str(tmp_path / "m.h5"))
    b = example(name="b.h5")
    with h5py.File(b, "r+") as f:
        f["model/coarse/vertices"][0, 0] += 1
        for name in ("subjects", "videos"):
            for k in list(f[name]):
                f.move(f"{name}/{k}", f"{name}/x{k}")
    with pytest.raises(GemFileError, match="generic model differs"):
        curate.merge(str(example()), str(b), str(tmp_path / "m.h5"))


def test_add_split_checks_subjects(example, tmp_path):
    with pytest.raises(GemFileError, match="unknown subject 'S09'"):
        curate.add_split(
            str(example()), str(tmp_path / "o.h5"), "x", "holdout", {"fold0": (["S01"], ["S09"])}
        )
    curate.add_split(
        str(example()),
        str(tmp_path / "o.h5"),
        "loso",
        "leave_one_subject_out",
        {"fold0": (["S02"], ["S01"]), "fold1": (["S01"], ["S02"])},
    )
    with open_file(tmp_path / "o.h5") as f:
        assert sorted(f["splits"]) == ["holdout", "loso"]
        assert f["splits/loso"].attrs["type"] == "leave_one_subject_out"
    assert np.all([i.severity != "error" for i in validate(tmp_path / "o.h5")])


def test_a_member_with_a_partial_last_chunk_is_read_then_copied_intact(tmp_path):
    """HDF5 2.0 corrupts its heap copying a dataset whose partial chunk is cached by a read:
    the readability check reads without a cache (this test aborted the interpreter)."""
    data = np.arange(21 * 300 * 3, dtype=np.float32).reshape(21, 300, 3)
    with h5py.File(tmp_path / "a.h5", "w") as h5:
        h5.create_dataset("g/v", data=data, chunks=(20, 300, 3), maxshape=(None, 300, 3),
                          compression="gzip", fletcher32=True)  # fmt: skip
    with h5py.File(tmp_path / "a.h5", "r") as src, h5py.File(tmp_path / "b.h5", "w") as dst:
        curate.copy_member(src, "g", dst)
        curate.copy_member(src["g"], "v", dst, "w")
        assert np.array_equal(dst["g/v"][()], data) and np.array_equal(dst["w"][()], data)
