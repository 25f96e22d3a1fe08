"""Write every dataset of every kind through the API and read it back unchanged."""

import numpy as np
import pytest

from gem3d.dataset import GemFileError, create, open_file, validate
from gem3d.dataset.schema import DatasetSpec, GroupSpec, current_schema

DIMS = {
    "T": 3,
    "N": 7,
    "V": 5,
    "F": 4,
    "Vd": 9,
    "Fd": 8,
    "L": 2,
    "R": 2,
    "Rd": 2,
    "Ri": 2,
    "Rid": 3,
    "A": 2,
    "P": 3,
    "Hf": 6,
    "Wf": 8,
    "Ht": 4,
    "Wt": 4,
}


def instances(spec: GroupSpec, kind: str, path: str = ""):
    """Every dataset path a file of `kind` may hold, with wildcards filled in."""
    for ds in spec.datasets:
        if ds.applies_to(kind):
            name = current_schema().version if ds.name == "{version}" else ds.name.strip("{}")
            yield f"{path}/{name}", ds
    for g in spec.groups:
        if g.applies_to(kind) and g.name != "specifications":
            yield from instances(g, kind, f"{path}/{g.name.strip('{}')}")


def sample(ds: DatasetSpec, rng):
    shape = tuple(
        d if isinstance(d, int) else DIMS.get(d.removesuffix("+1"), 3) + d.endswith("+1")
        for d in ds.shape
    )
    if ds.dtype == "str":
        return np.array([f"s{i}" for i in range(int(np.prod(shape)))], dtype=object).reshape(shape)
    if ds.dtype == "bool":
        return rng.integers(0, 2, shape).astype(bool)
    if ds.dtype.startswith(("int", "uint")):
        return rng.integers(0, 4, shape).astype(ds.dtype)
    return rng.normal(size=shape).astype(ds.dtype)


@pytest.mark.parametrize("kind", ["subjects", "captures", "database"])
def test_every_dataset_round_trips(tmp_path, kind):
    rng = np.random.default_rng(0)
    written = {}
    with create(tmp_path / "f.h5", kind) as out:
        for path, ds in instances(current_schema().root, kind):
            written[path] = sample(ds, rng)
            out.write(path, written[path])
    assert len(written) > 20
    with open_file(tmp_path / "f.h5") as f:
        assert f.kind == kind
        for path, data in written.items():
            back = f[path][()]
            if data.dtype == object:
                back = np.asarray(back, dtype=object)
            assert np.array_equal(back, data), path
            assert f[path].dtype.kind == data.dtype.kind or data.dtype == object


@pytest.mark.parametrize("kind", ["subjects", "captures", "database"])
def test_example_files_are_valid(example_dir, kind):
    assert validate(example_dir / f"{kind}.h5") == []
    assert validate(example_dir / f"{kind}.h5", against="current") == []


def test_video_streams_frame_by_frame_and_reads_lazily(tmp_path):
    rng = np.random.default_rng(1)
    frames = [
        {
            "coarse": rng.normal(size=(5, 3)),
            "pose/rotation": np.eye(3) * t,
            "range": {"points": rng.normal(size=(t + 1, 3)), "pixels": rng.normal(size=(t + 1, 2))},
        }
        for t in range(4)
    ]
    with create(tmp_path / "db.h5", "database") as out:
        out.add_subject("S01", sex="female")
        video = out.add_video("S01_fear", subject="S01", expression="fear")
        for frame in frames:
            video.append(frame)
        assert out.h5["videos/S01_fear/coarse"].maxshape[0] is None
        assert out.h5["videos/S01_fear/coarse"].chunks[1:] == (5, 3)
    with open_file(tmp_path / "db.h5") as db:
        assert "videos" in db and set(db.subjects) == {"S01"}
        v = db["videos/S01_fear"]
        assert v.n_frames == 4 and v.subject == "S01" and v.expression == "fear"
        assert np.allclose(v["coarse"][1:3], [frames[1]["coarse"], frames[2]["coarse"]])
        frame = v.frame(2)
        assert np.allclose(frame["pose/rotation"], np.eye(3) * 2)
        assert np.allclose(frame["range"]["points"], frames[2]["range"]["points"])
        assert v["range/offsets"][()].tolist() == [0, 1, 3, 6, 10]
        table = db.videos_frame()
        assert table.loc[0, "video"] == "S01_fear" and table.loc[0, "frames"] == 4
        with pytest.raises(GemFileError, match="no frame 9"):
            v.frame(9)


def test_writer_refuses_duplicates_and_unknown_names(tmp_path):
    with create(tmp_path / "db.h5", "database") as out:
        out.add_subject("S01")
        with pytest.raises(GemFileError, match="duplicate subject id"):
            out.add_subject("S01")
        with pytest.raises(GemFileError, match="unknown expression name 'angry'"):
            out.add_video("V", subject="S01", expression="angry")
        with pytest.raises(GemFileError, match="unknown subject"):
            out.add_video("V", subject="S09", expression="anger")


def test_failed_write_leaves_nothing(tmp_path):
    dst = tmp_path / "db.h5"
    with pytest.raises(RuntimeError), create(dst, "database") as out:
        out.add_subject("S01")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_not_overwritten(example, tmp_path):
    dst = example("database")
    before = dst.read_bytes()
    with pytest.raises(GemFileError, match="already exists"):
        create(dst, "database")
    assert dst.read_bytes() == before
