"""Property-based: random damage to a valid file never crashes the validator, and every
corruption of a required dataset is reported at that dataset."""

import shutil
import tempfile
from functools import cache
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gem3d.dataset import Issue, Severity, validate, validate_isolated
from gem3d.dataset.example import write_example
from gem3d.dataset.schema import DatasetSpec, current_schema

SETTINGS = settings(
    deadline=None, max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("corrupt") / "db.h5"
    write_example(path, "database", n_subjects=2, n_expressions=1, n_frames=3, seed=5)
    return path


@cache
def required_datasets(path: Path) -> list[str]:
    schema, found = current_schema(), []
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            if not isinstance(obj, h5py.Dataset) or name.startswith("specifications"):
                return
            chain = schema.lookup("/" + name)[0]
            spec = chain[-1]
            attrs = obj.parent.attrs
            if isinstance(spec, DatasetSpec) and all(
                s.is_required("database", attrs) for s in chain[1:]
            ):
                found.append("/" + name)

        f.visititems(visit)
    return sorted(found)


def copy_of(base: Path) -> Path:
    folder = Path(tempfile.mkdtemp())
    shutil.copy(base, folder / "db.h5")
    return folder / "db.h5"


def other_dtype(dtype: np.dtype) -> object:
    if h5py.check_string_dtype(dtype) is not None:
        return np.int32
    return {np.dtype(np.float32): np.float64, np.dtype(np.bool_): np.int8}.get(dtype, np.float32)


@SETTINGS
@given(data=st.data(), op=st.sampled_from(["delete", "reshape", "retype"]))
def test_structural_damage_to_a_required_dataset_is_reported(base, data, op):
    target = data.draw(st.sampled_from(required_datasets(base)))
    path = copy_of(base)
    with h5py.File(path, "r+") as f:
        values = f[target][()]
        parent, name = target.rsplit("/", 1)
        del f[target]
        if op == "reshape":
            arr = np.asarray(values)
            f[parent].create_dataset(
                name,
                data=arr[..., None],
                dtype=h5py.string_dtype() if arr.dtype.kind == "O" else None,
            )
        elif op == "retype":
            arr = np.asarray(values)
            if arr.dtype.kind == "O":
                arr = np.zeros(arr.shape, np.int32)
            f[parent].create_dataset(name, data=arr.astype(other_dtype(arr.dtype)))
    issues = validate(path)
    assert any(i.severity is Severity.ERROR and i.path == target for i in issues), (
        op,
        target,
        issues,
    )
    shutil.rmtree(path.parent)


@SETTINGS
@given(data=st.data())
def test_changed_bytes_in_a_required_chunk_are_reported(base, data):
    with h5py.File(base, "r") as f:
        chunked = [p for p in required_datasets(base) if f[p].chunks and f[p].fletcher32]
        target = data.draw(st.sampled_from(chunked))
        ds = f[target]
        chunk = ds.id.get_chunk_info(data.draw(st.integers(0, ds.id.get_num_chunks() - 1)))
    offset = chunk.byte_offset + data.draw(st.integers(0, chunk.size - 1))
    path = copy_of(base)
    with open(path, "r+b") as fh:
        fh.seek(offset)
        old = fh.read(1)[0]
        fh.seek(offset)
        fh.write(bytes([old ^ data.draw(st.integers(1, 255))]))
    issues = validate(path)
    assert any(i.path == target and "checksum" in i.reason for i in issues), (target, issues)
    shutil.rmtree(path.parent)


@settings(deadline=None, max_examples=8)
@given(
    fraction=st.floats(0.0, 1.0),
    count=st.integers(1, 64),
    truncate=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_damage_never_crashes_validate(base, fraction, count, truncate, seed):
    path = copy_of(base)
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        if truncate:
            fh.truncate(int(fraction * (size - 1)))
        else:
            rng = np.random.default_rng(seed)
            for offset in rng.integers(0, size, count):
                fh.seek(int(offset))
                fh.write(bytes([int(rng.integers(0, 256))]))
    issues = validate_isolated(path)  # a libhdf5 crash would become an issue, not kill pytest
    assert all(isinstance(i, Issue) for i in issues)
    if truncate:
        assert any(i.severity is Severity.ERROR for i in issues)
    shutil.rmtree(path.parent)


@pytest.mark.parametrize("chunked", [True, False])
def test_a_damaged_shape_is_reported_without_reading_what_it_claims(base, chunked):
    """A shape damaged to billions of rows (seen in a randomly damaged file) claims data
    the file never stored: reported at once, not scanned as fill values for hours."""
    path = copy_of(base)
    target = "/videos/S01_anger/range/points"
    with h5py.File(path, "r+") as f:
        if chunked:
            assert f[target].maxshape[0] is None
            f[target].resize(141_733_920_796, axis=0)
        else:  # a contiguous dataset declared but never written
            del f[target]
            f.create_dataset(target, shape=(10**9, 3), dtype=np.float32)
    issues = validate(path)
    assert any(i.path == target and "are stored" in i.reason for i in issues), issues
    shutil.rmtree(path.parent)


def test_a_virtual_dataset_is_not_taken_for_unstored_data(base):
    """A virtual dataset stores nothing itself (its data are in the files it maps): it is
    refused for reading another file (even in the same folder), not taken for unstored data."""
    path = copy_of(base)
    target = "/videos/S01_anger/pose/rotation"
    with h5py.File(path, "r+") as f:
        values = f[target][()]
        with h5py.File(path.parent / "side.h5", "w") as side:
            side["rotation"] = values
        del f[target]
        layout = h5py.VirtualLayout(shape=values.shape, dtype=values.dtype)
        layout[...] = h5py.VirtualSource("side.h5", "rotation", shape=values.shape)
        f.create_virtual_dataset(target, layout)
    issues = validate(path)
    assert not any("are stored" in i.reason for i in issues), issues
    assert [i.reason for i in issues if i.path == target] == [
        "virtual dataset reads 'side.h5': data outside the file, not read"
    ]
    shutil.rmtree(path.parent)
