"""`gem3d synth scans` and `gem3d build SCANS`: the folder path end to end, workers, resume."""

import functools
import json
import shutil

import pytest
from click.testing import CliRunner

from gem3d.dataset import open_file, validate
from gem3d.tools.build import database as build_module
from gem3d.tools.build.database import build
from gem3d.tools.build.shards import shard_folder
from gem3d.tools.build.sources import open_source
from gem3d.tools.cli.main import cli
from gem3d.tools.register.scanned_video import register_scan_video

VIDEOS = ["F001_anger", "M002_fear"]


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


@pytest.fixture(scope="module")
def folder(scan_subjects, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli-scans") / "scans"
    result = run(
        "synth", "scans", scan_subjects, "-o", out, "--layout", "registered", "--format", "ply",
        "--videos", "S01_anger", "--videos", "S02_fear", "--seed", "1",
    )  # fmt: skip
    assert "wrote" in result.stderr and "2 videos" in result.stderr
    return out


@pytest.fixture(scope="module")
def clean(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli-db") / "db.h5"
    result = run("build", folder, "-o", out)
    assert "flagged frames: none" in result.stderr and "2 videos, 2 subjects" in result.stderr
    return out


def test_build_a_scans_folder(clean):
    assert validate(clean) == []
    with open_file(clean) as db:
        assert list(db.videos) == VIDEOS and sorted(db["splits/loso"]) == ["fold0", "fold1"]
        assert "source_ids" not in db.attrs and db.attrs["description"].endswith("scans")


def test_unknown_expression_folder_is_one_line(folder, tmp_path):
    bad = tmp_path / "scans"
    (bad / "F001" / "Angry").mkdir(parents=True)
    (bad / "F001" / "Angry" / "0000.ply").write_bytes((folder / "F001/Angry/0000.ply").read_bytes())
    (bad / "F001" / "Grumpy").mkdir()
    result = run("build", bad, "-o", tmp_path / "db.h5", code=1)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ") and "Traceback" not in result.output
    assert "unknown expression folder 'Grumpy'" in lines[0] and "Angry" in lines[0]
    assert not (tmp_path / "db.h5").exists() and not shard_folder(tmp_path / "db.h5").exists()


def test_not_a_source_is_one_line(tmp_path):
    result = run("build", tmp_path / "nothing", "-o", tmp_path / "db.h5", code=1)
    assert "no such file or folder" in result.stderr and len(result.stderr.splitlines()) == 1


def test_cameras_of_two_image_sizes_are_one_line(scans, tmp_path):
    bad = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), bad)
    shutil.copytree(bad / "F001" / "Happy", bad / "F001" / "Sad")
    camera = bad / "F001" / "Happy" / "camera.json"
    camera.write_text(json.dumps(json.loads(camera.read_text()) | {"width": 640, "height": 480}))
    result = run("build", bad, "-o", tmp_path / "db.h5", code=1)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ") and "Traceback" not in result.output
    assert "images of 640x480 px, but F001/Sad/camera.json has 320x240" in lines[0]
    assert not (tmp_path / "db.h5").exists() and not shard_folder(tmp_path / "db.h5").exists()


def test_two_workers_give_the_same_database(folder, clean, tmp_path):
    out = tmp_path / "db.h5"
    run("-q", "build", folder, "-o", out, "--workers", "2")
    with open_file(out) as a, open_file(clean) as b:
        assert a.content_id == b.content_id


def crash_on(scans, video_id, params=None, *, fail=None, progress=None):
    if video_id == fail:
        raise RuntimeError(f"simulated crash on {video_id}")
    return register_scan_video(scans, video_id, params, progress=progress)


def test_killed_build_resumes(folder, clean, tmp_path, monkeypatch):
    out = tmp_path / "db.h5"
    with open_source(folder) as source:
        first, second = sorted(VIDEOS, key=lambda v: -source.n_frames(v))  # the longest first
    crash = functools.partial(crash_on, fail=second)
    with monkeypatch.context() as patch, pytest.raises(RuntimeError, match="simulated crash"):
        patch.setattr(build_module, "default_scan_register", lambda: crash)  # a default build
        build(folder, out)
    assert [p.name for p in shard_folder(out).glob("*.h5")] == [f"{first}.h5"]
    result = run("build", folder, "-o", out, "--resume")
    assert "resumed: 1 videos from earlier shards" in result.stderr
    with open_file(out) as a, open_file(clean) as b:
        assert a.content_id == b.content_id


def test_dask_scheduler(folder, clean, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        report = build(folder, tmp_path / "db.h5", scheduler=cluster.scheduler_address)
    with open_file(clean) as b:
        assert report.content_id == b.content_id
