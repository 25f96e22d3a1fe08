"""Fault injection into `gem3d build` (#24): damaged sources and mismatched resumes.

Each probe runs the installed `gem3d` as a user would (`probe.run`) and asserts its exit
code, one line naming the file (and the HDF5 path), no traceback, nothing left behind in
the output folder and the input unchanged. A damaged source fails in its check, before any
video: no shards folder is ever made (it is made after the checks, before the first video).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from probe import digest, run

from gem3d.dataset import open_file, validate
from gem3d.dataset.example import write_example
from gem3d.tools.build import database as build_module
from gem3d.tools.build.checks import validated_output
from gem3d.tools.build.database import build
from gem3d.tools.build.identity import FILE as RECORD
from gem3d.tools.build.shards import shard_folder
from gem3d.tools.capture.scans import TRUTH_FILE

VIDEO = "S01_anger"


@pytest.fixture(scope="module")
def seed_a(tiny_captures) -> Path:
    return tiny_captures(3, [VIDEO]) / "captures.h5"


@pytest.fixture(scope="module")
def seed_b(tiny_captures) -> Path:
    """Another simulation of the same video ids (another seed)."""
    return tiny_captures(4, [VIDEO]) / "captures.h5"


def _nan_frames(f: h5py.File) -> str:
    path = f"/videos/{VIDEO}/ground_truth/dense"
    f[path][5, 0, 0] = np.nan  # copied into the database as it is
    return path


def _wrong_dtype(f: h5py.File) -> str:
    path = f"/videos/{VIDEO}/raw_fields"
    shape, chunks = f[path].shape, f[path].chunks
    del f[path]
    f.create_dataset(path, shape=shape, dtype=np.float32, chunks=chunks)  # never written: small
    return path


def _nan_annotation(f: h5py.File) -> str:
    path = f"/videos/{VIDEO}/annotation/feature_points"
    f[path][3, 1] = np.nan
    return path


def _nan_calibration(f: h5py.File) -> str:
    path = "/sessions/simulated/calibration/camera/matrix"
    f[path][0, 0] = np.nan
    return path


def _missing_raw_fields(f: h5py.File) -> str:
    path = f"/videos/{VIDEO}/raw_fields"
    del f[path]
    return path


DAMAGE = {
    "nan-frames": (_nan_frames, "NaN"),
    "wrong-dtype": (_wrong_dtype, "dtype float32, expected uint8"),
    "nan-annotation": (_nan_annotation, "NaN"),
    "nan-calibration": (_nan_calibration, "NaN"),
    "missing-raw-fields": (_missing_raw_fields, "missing required dataset"),
}


def _folders(tmp_path: Path) -> tuple[Path, Path]:
    inputs, out = tmp_path / "in", tmp_path / "out"
    inputs.mkdir()
    out.mkdir()
    return inputs, out


def _fails_before_any_video(probe, out: Path, source: Path, before: str, *needles: str) -> str:
    """The probe's one line names `source` and every needle; no shards folder was made, no
    file left behind, the source unchanged. Returns the line."""
    probe.assert_clean_failure(1)
    line = probe.lines[0]
    assert str(source) in line and all(n in line for n in needles), line
    assert not shard_folder(out / "db.h5").exists() and probe.after == set()
    assert digest(source) == before
    return line


@pytest.mark.parametrize("kind", DAMAGE)
def test_a_damaged_captures_file_is_refused_before_any_video(seed_a, tmp_path, kind):
    inputs, out = _folders(tmp_path)
    source = inputs / "captures.h5"
    shutil.copy(seed_a, source)
    damage, reason = DAMAGE[kind]
    with h5py.File(source, "r+") as f:
        path = damage(f)
    before = digest(source)
    probe = run(["build", source, "-o", out / "db.h5"], out)
    _fails_before_any_video(probe, out, source, before, f"{source}:{path}", reason)


def test_damaged_raw_fields_bytes_are_refused_before_any_video(seed_a, tmp_path):
    """Bytes of frame 12's raw fields overwritten on disk: its checksum fails in the check."""
    inputs, out = _folders(tmp_path)
    source = inputs / "captures.h5"
    shutil.copy(seed_a, source)
    with h5py.File(source, "r") as f:
        offset = f[f"videos/{VIDEO}/raw_fields"].id.get_chunk_info(12).byte_offset
    with open(source, "r+b") as raw:
        raw.seek(offset + 1000)
        raw.write(bytes(range(7, 207)))
    before = digest(source)
    probe = run(["build", source, "-o", out / "db.h5"], out)
    _fails_before_any_video(
        probe, out, source, before, f"/videos/{VIDEO}/raw_fields", "checksum mismatch"
    )


def test_a_truncated_captures_file_is_one_line(seed_a, tmp_path):
    inputs, out = _folders(tmp_path)
    source = inputs / "captures.h5"
    data = seed_a.read_bytes()
    source.write_bytes(data[: len(data) // 2])
    before = digest(source)
    probe = run(["build", source, "-o", out / "db.h5"], out)
    _fails_before_any_video(probe, out, source, before)


def _damage_scans(folder: Path, kind: str) -> Path:
    video = next(folder.glob("*/Happy"))
    if kind == "nan-camera":
        camera = json.loads((video / "camera.json").read_text())
        camera["translation"] = [float("nan"), 0.0, 0.0]
        (video / "camera.json").write_text(json.dumps(camera))
        return video / "camera.json"
    if kind == "nan-truth":
        with np.load(video / TRUTH_FILE) as data:
            truth = {k: data[k] for k in data.files}
        truth["coarse"][2, 5, 1] = np.nan
        np.savez(video / TRUTH_FILE, **truth)
        return video / TRUTH_FILE
    (video / "annotation.json").unlink()
    return video


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("nan-camera", "NaN or infinite"),
        ("nan-truth", "coarse holds NaN"),
        ("no-annotation", "no annotation.json"),
    ],
)
def test_a_damaged_scans_folder_is_refused_before_any_video(scans, tmp_path, kind, reason):
    inputs, out = _folders(tmp_path)
    source = inputs / "scans"
    shutil.copytree(scans("textured"), source)
    named = _damage_scans(source, kind)
    before = {p: digest(p) for p in source.rglob("*") if p.is_file()}
    probe = run(["build", source, "-o", out / "db.h5"], out)
    probe.assert_clean_failure(1)
    assert str(named) in probe.lines[0] and reason in probe.lines[0], probe.lines
    assert probe.after == set() and before == {p: digest(p) for p in before}


def _truth_register():
    """`truth_register` of test_database (a RegisteredVideo from the captures' ground truth:
    scaffolding, quick), loaded from its file (the tests are not a package)."""
    spec = importlib.util.spec_from_file_location(
        "build_test_database", Path(__file__).with_name("test_database.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.truth_register


def test_resume_refuses_another_source_or_other_parameters(seed_a, seed_b, tmp_path, monkeypatch):
    """A build of seed A with the default options (its registration replaced by quick
    scaffolding) keeps its shards; resuming them with seed B (the same video ids) or with
    other options is refused naming both; the same resume finishes."""
    inputs, out = _folders(tmp_path)
    a, b = inputs / "a.h5", inputs / "b.h5"
    shutil.copy(seed_a, a)
    shutil.copy(seed_b, b)
    db = out / "db.h5"
    truth_register = _truth_register()
    monkeypatch.setattr(build_module, "default_register", lambda: truth_register)
    monkeypatch.setattr(build_module, "default_reference", lambda kind: lambda *a, **k: None)
    content_id = build(a, db, keep_shards=True).content_id  # recorded as a default build
    db.unlink()
    shards = shard_folder(db)
    kept = {p: digest(p) for p in shards.iterdir()}
    assert shards / RECORD in kept and shards / f"{VIDEO}.h5" in kept
    with open_file(a) as fa, open_file(b) as fb:
        ids = fa.content_id[:19], fb.content_id[:19]
    inputs_before = digest(a), digest(b)

    other = run(["build", b, "-o", db, "--resume"], out)
    other.assert_clean_failure(1)
    assert all(text in other.lines[0] for text in (str(a), ids[0], str(b), ids[1]))
    options = run(["build", a, "-o", db, "--resume", "--no-consensus"], out)
    options.assert_clean_failure(1)
    assert "shards built with consensus on, not off" in options.lines[0]
    assert {p: digest(p) for p in shards.iterdir()} == kept
    assert (digest(a), digest(b)) == inputs_before

    same = run(["build", a, "-o", db, "--resume"], out)
    assert same.code == 0, same.stderr
    assert "resumed: 1 videos from earlier shards" in same.stderr
    with open_file(db) as built:
        assert built.content_id == content_id
    assert validate(db) == []


def test_an_invalid_database_is_never_renamed_into_place(tmp_path):
    """The assembly's guard: a database failing validation stays out of `output` (one line
    naming the output and the HDF5 path), and its temporary file is removed."""
    good, bad = tmp_path / "good.h5", tmp_path / "bad.h5"
    write_example(good, "database", seed=1)
    shutil.copy(good, bad)
    with h5py.File(bad, "r+") as f:
        video = next(iter(f["videos"]))
        f[f"videos/{video}/coarse"][1, 0, 0] = np.nan
    out, shards = tmp_path / "out" / "db.h5", tmp_path / "out" / "db.h5.shards"
    out.parent.mkdir()
    with pytest.raises(Exception) as caught:
        with validated_output(out, shards) as staging:
            shutil.copy(bad, staging)
    message = str(caught.value)
    assert f"{out}:/videos/{video}/coarse" in message and "NaN" in message
    assert "would fail validation" in message and len(message.splitlines()) == 1
    assert list(out.parent.iterdir()) == []
    with validated_output(out, shards) as staging:
        shutil.copy(good, staging)
    assert [p.name for p in out.parent.iterdir()] == ["db.h5"] and validate(out) == []
