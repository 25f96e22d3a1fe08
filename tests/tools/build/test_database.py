"""`gem3d build`: shards, assembly, resume, local and Dask workers, the command.

Registration is injected: these tests use `truth_register`, which makes a RegisteredVideo from
the captures' ground-truth copy (test scaffolding only: real registration never reads it).
"""

import functools
import shutil
import sys
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.tools.build import database as build_module
from gem3d.tools.build.consensus import agreed_neutral
from gem3d.tools.build.database import assemble, build
from gem3d.tools.build.shards import shard_folder
from gem3d.tools.build.sources import open_source
from gem3d.tools.build.workers import DASK_MISSING
from gem3d.tools.cli import main
from gem3d.tools.register.annotations import Annotations
from gem3d.tools.register.registered import RegisteredVideo

ROOT = Path(__file__).resolve().parents[3]  # spawned workers import this module from here
VIDEOS = ["S01_anger", "S01_happiness", "S02_anger", "S02_fear"]
BRIDGED = 8  # frame_reason code


def truth_register(captures, video_id, params=None, *, fail=None, unusable=None):
    """A RegisteredVideo from the captures' ground truth (scaffolding, not registration)."""
    if video_id == fail:
        raise RuntimeError(f"simulated crash on {video_id}")
    if video_id == unusable:
        raise ValueError(f"{video_id}: no valid first frame (decode failed)")
    video = captures.video(video_id)
    gt = {name: video[f"ground_truth/{name}"][()] for name in video["ground_truth"]}
    R, t = gt["rotation"].astype(np.float64), gt["translation"].astype(np.float64)
    coarse = np.einsum("tij,tvj->tvi", R, gt["coarse"]) + t[:, None]
    dense = np.einsum("tij,tvj->tvi", R, gt["dense"]) + t[:, None]
    k = captures.h5[f"sessions/{video.attrs['session']}/calibration/camera/matrix"][()]
    n = video.n_frames
    points = [dense[i, :: 97 + i].astype(np.float32) for i in range(n)]  # ragged
    pixels = [((p[:, :2] / p[:, 2:]) * k[[0, 1], [0, 1]] + k[:2, 2]) / [1, 2] for p in points]
    reason = np.zeros(n, np.uint8)
    reason[n // 2] = BRIDGED
    texture = np.stack([video["raw_fields"][i].mean(axis=0) for i in range(n)]).astype(np.uint8)
    return RegisteredVideo(
        video_id=video_id,
        attrs=video.attrs,
        texture=texture,
        range_points=points,
        range_pixels=[p.astype(np.float32) for p in pixels],
        feature_points=gt["feature_points"].astype(np.float32),
        coarse=coarse.astype(np.float32),
        dense=dense.astype(np.float32),
        rotation=R.astype(np.float32),
        translation=t.astype(np.float32),
        intensity=gt["intensity"].astype(np.float32),
        intensity_source="annotated",
        apex_frame=int(np.argmax(gt["intensity"])),
        valid=np.ones(n, bool),
        reason=reason,
        ground_truth=gt,
        messages=[f"frame {n // 2}: bridged"],
    )


@pytest.fixture(scope="module")
def captures(tiny_captures):
    return tiny_captures(2, VIDEOS, n_subjects=2) / "captures.h5"


@pytest.fixture(scope="module")
def clean(captures, tmp_path_factory):
    """A clean one-worker build, the reference for every other build."""
    out = tmp_path_factory.mktemp("clean") / "db.h5"
    return build(captures, out, register=truth_register)


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".partial")]


def test_clean_build_validates_and_is_laid_out(clean, captures):
    assert validate(clean.output) == []
    assert sorted(clean.built) == sorted(VIDEOS) and not clean.skipped
    assert clean.flagged == {"bridged": len(VIDEOS)}
    assert not shard_folder(clean.output).exists() and clean.shards is None
    assert leftovers(clean.output.parent) == []
    with open_file(clean.output) as db, open_file(captures) as cap:
        assert list(db.videos) == VIDEOS and list(db.subjects) == ["S01", "S02"]
        assert "raw_companion" not in db.attrs  # captures live in another folder
        with open_file(captures.parent / "subjects.h5") as subjects:  # and what they came from
            assert db.attrs["source_ids"] == [cap.content_id, subjects.content_id]
        neutral = db["subjects/S01/neutral"]
        assert neutral.attrs == {"source": "first_frame", "video": "S01_anger", "frame": 0}
        truth = cap.video("S01_anger")["ground_truth/coarse"][0]
        np.testing.assert_allclose(neutral["coarse"][()], truth, atol=1e-3)
        video = db.video("S02_fear")
        assert video.attrs["session"] == "simulated" and video.expression == "fear"
        n = video.n_frames
        assert video["range/offsets"].shape == (n + 1,)
        assert video["labels"].attrs["source"] == "annotated"
        assert video["ground_truth/intensity"].shape == (n,)
        assert sorted(db["splits/loso"]) == ["fold0", "fold1"]


def test_two_workers_give_the_same_database(clean, captures, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    opened = []

    def counting_open(path):
        opened.append(path)
        return open_source(path)

    monkeypatch.setattr(build_module, "open_source", counting_open)  # the workers open their own
    events = []
    report = build(
        captures, tmp_path / "db.h5", register=truth_register, workers_count=2, events=events.append
    )
    assert validate(report.output) == []
    assert report.content_id == clean.content_id
    assert progress_by_video(events) == frames_by_video(captures)  # per-video progress
    assert opened == [captures]  # the building process opens its source once
    assert events[0] == ("plan", len(VIDEOS), None)


def test_killed_build_resumes_to_the_same_database(clean, captures, tmp_path):
    out = tmp_path / "db.h5"
    frames = frames_by_video(captures)
    order = sorted(VIDEOS, key=lambda v: -frames[v][0])  # the build starts the longest first
    done = []

    def counting(captures, video_id, params=None, fail=None):
        done.append(video_id)
        return truth_register(captures, video_id, params, fail=fail)

    crash = functools.partial(counting, fail=order[2])  # the same registration, resumed
    with pytest.raises(RuntimeError, match="simulated crash"):
        build(captures, out, register=crash)
    shards = shard_folder(out)
    assert sorted(p.name for p in shards.glob("*.h5")) == sorted(f"{v}.h5" for v in order[:2])
    assert all(validate(p) == [] for p in shards.glob("*.h5"))  # each shard is a database
    assert not out.exists() and leftovers(tmp_path) == []
    with pytest.raises(GemFileError, match="--resume"):
        build(captures, out, register=truth_register)
    done.clear()
    report = build(captures, out, register=counting, resume=True, keep_shards=True)
    assert done == order[2:] and report.reused == [v for v in VIDEOS if v in order[:2]]
    assert report.content_id == clean.content_id and validate(out) == []
    assert report.shards == shards and len(list(shards.glob("*.h5"))) == len(VIDEOS)
    with pytest.raises(GemFileError, match="already exists"):
        build(captures, out, register=truth_register, resume=True)


def test_assembly_holds_one_video_at_a_time(captures, tmp_path, monkeypatch):
    """Assembling copies shard by shard: at most one shard open, and the traced peak (numpy
    and Python allocations) the same for a database of 2 videos and of 4."""
    out = tmp_path / "db.h5"
    build(captures, out, register=truth_register, keep_shards=True)
    shards = shard_folder(out)
    with open_file(out) as db:
        video_bytes = min(
            sum(a.nbytes for a in arrays(db.h5[f"videos/{v}"])) for v in VIDEOS
        )  # the smallest video's arrays, uncompressed
    opened, most = [], [0]

    class CountingGemFile(build_module.GemFile):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            opened.append(self)
            most[0] = max(most[0], sum(f.h5.id.valid for f in opened))

    monkeypatch.setattr(build_module, "GemFile", CountingGemFile)
    peaks = {}
    for videos in (["S01_anger", "S02_anger"], VIDEOS):
        tracemalloc.start()
        try:
            with open_source(captures) as source:
                assemble(source, shards, videos, tmp_path / f"db-{len(videos)}.h5")
            peaks[len(videos)] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert most[0] == 1 and len(opened) == (1 + 2 + 2) + (1 + 2 + 4)  # model, subjects, videos
    assert abs(peaks[4] - peaks[2]) < 0.1 * video_bytes, (peaks, video_bytes)
    with open_file(tmp_path / "db-4.h5") as db, open_file(out) as built:
        assert db.content_id == built.content_id


def arrays(group: h5py.Group) -> list[h5py.Dataset]:
    found = []
    group.visititems(lambda _, obj: found.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return found


def test_unusable_video_is_skipped(captures, tmp_path):
    skip = functools.partial(truth_register, unusable="S02_anger")
    report = build(captures, tmp_path / "db.h5", register=skip)
    assert (
        list(report.skipped) == ["S02_anger"]
        and "no valid first frame" in report.skipped["S02_anger"]
    )
    with open_file(report.output) as db:
        assert "S02_anger" not in db.videos and db["subjects/S02/neutral"].attrs["video"] == (
            "S02_fear"
        )
    assert validate(report.output) == []


def test_dask_local_cluster(clean, captures, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.syspath_prepend(str(ROOT))  # the workers unpickle truth_register from here
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        address = cluster.scheduler_address
        events = []
        report = build(
            captures, tmp_path / "db.h5", register=truth_register, scheduler=address,
            events=events.append,
        )  # fmt: skip
    assert report.content_id == clean.content_id and validate(report.output) == []
    assert progress_by_video(events) == frames_by_video(captures)  # per-video bars, as local


def frames_by_video(captures) -> dict[str, tuple[int, int]]:
    with open_file(captures) as cap:
        return {v: (cap.video(v).n_frames, cap.video(v).n_frames) for v in VIDEOS}


def progress_by_video(events: list[tuple]) -> dict[str, tuple[int, int]]:
    """video -> (frames announced, frames reported done); no event of a video after its
    "done" event."""
    announced, done, finished = {}, {}, set()
    for event in events:
        if event[0] == "video":
            announced[event[1]], done[event[1]] = event[2], 0
        elif event[0] == "frames":
            assert event[1] not in finished, f"frames of {event[1]} after its outcome"
            done[event[1]] += event[2]
        elif event[0] == "done":
            finished.add(event[1].video_id)
    assert finished == set(announced)
    return {v: (announced[v], done[v]) for v in announced}


def test_command_line(clean, captures, tmp_path, monkeypatch):
    monkeypatch.setattr(build_module, "default_register", lambda: truth_register)
    monkeypatch.setattr(build_module, "default_reference", lambda kind: None)
    monkeypatch.setitem(main.COMMANDS, "build", "gem3d.tools.cli.build:build_command")
    local = tmp_path / "captures.h5"
    local.symlink_to(captures)
    out = tmp_path / "db.h5"
    runner = CliRunner()
    result = runner.invoke(main.cli, ["build", str(local), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "flagged frames: bridged 4" in result.stderr
    assert "removed the shards folder" in result.stderr
    with open_file(out) as db, open_file(captures) as cap:
        assert db.attrs["raw_companion"] == "captures.h5"
        assert db.attrs["raw_companion_id"] == cap.content_id
    assert validate(out) == []
    again = runner.invoke(main.cli, ["build", str(local), "-o", str(out)])
    assert again.exit_code == 1 and "already exists" in again.stderr
    quiet = runner.invoke(main.cli, ["-q", "build", str(local), "-o", str(tmp_path / "q.h5"),
                                     "--keep-shards"])  # fmt: skip
    assert quiet.exit_code == 0 and quiet.stderr == ""
    assert len(list(shard_folder(tmp_path / "q.h5").glob("*.h5"))) == len(VIDEOS)
    both = runner.invoke(main.cli, ["build", str(local), "-o", "x.h5", "--workers", "2",
                                          "--scheduler", "tcp://x:1"])  # fmt: skip
    assert both.exit_code == 2


class Agreeing:
    """A default registration and reference fit for the consensus: each reference is the
    true first frame in the camera frame plus noise of its own; each registration records
    the neutral it was given (scaffolding, not registration)."""

    def __init__(self) -> None:
        self.references: list[str] = []
        self.given: dict[str, tuple[np.ndarray | None, str]] = {}

    def reference(self, captures, video_id, params=None, annotations=None):
        self.references.append(video_id)
        video = captures.video(video_id)
        gt = {k: video[f"ground_truth/{k}"][()].astype(np.float64) for k in ("coarse",
              "rotation", "translation")}  # fmt: skip
        first = gt["coarse"][0] @ gt["rotation"][0].T + gt["translation"][0]
        return first + np.random.default_rng(len(video_id)).normal(0, 1, first.shape)

    def register(self, captures, video_id, params=None, annotations=None):
        notes = annotations or Annotations()
        neutral, source = notes.neutral_of(captures.video(video_id).attrs["subject"])
        self.given[video_id] = neutral, source
        reg = truth_register(captures, video_id, params)
        reg.neutral_source = source
        return reg


def agreeing(monkeypatch) -> Agreeing:
    fake = Agreeing()
    monkeypatch.setattr(build_module, "default_register", lambda: fake.register)
    monkeypatch.setattr(build_module, "default_reference", lambda kind: fake.reference)
    return fake


def test_a_subjects_videos_start_from_the_neutral_they_agree_on(captures, tmp_path, monkeypatch):
    fake = agreeing(monkeypatch)
    out = tmp_path / "db.h5"
    events = []
    report = build(captures, out, keep_shards=True, events=events.append)
    assert sorted(fake.references) == sorted(VIDEOS)  # first, before any registration
    assert [e for e in events if e[0] == "reference"][-1] == ("reference", 4, 4)
    with open_file(captures) as cap:
        fits = {v: fake.reference(cap, v) for v in VIDEOS}
    for video_id, (neutral, source) in fake.given.items():
        subject = video_id[:3]
        expected = agreed_neutral([fits[v] for v in VIDEOS if v.startswith(subject)])
        assert source == "consensus"
        np.testing.assert_allclose(neutral, expected, atol=1e-9)
    assert validate(out) == [] and (report.shards / "consensus.npz").exists()
    with open_file(out) as db:
        assert db["subjects/S02/neutral"].attrs["source"] == "consensus"
    # a resumed build starts its remaining videos from the same neutrals, fitting none again;
    # told otherwise (no consensus, another registration) it is refused, before any work
    (report.shards / f"{VIDEOS[3]}.h5").unlink()
    out.unlink()
    fake.references.clear()
    with pytest.raises(GemFileError, match="shards built with consensus on, not off"):
        build(captures, out, resume=True, consensus=False, keep_shards=True)
    with pytest.raises(GemFileError, match="registration default, not .*truth_register"):
        build(captures, out, register=truth_register, resume=True)
    assert fake.references == [] and not out.exists()
    build(captures, out, resume=True, keep_shards=True)
    assert fake.references == [] and fake.given[VIDEOS[3]][1] == "consensus"
    np.testing.assert_allclose(fake.given[VIDEOS[3]][0], fake.given[VIDEOS[2]][0])


def test_without_consensus_each_video_starts_alone(captures, tmp_path, monkeypatch):
    fake = agreeing(monkeypatch)
    monkeypatch.setitem(main.COMMANDS, "build", "gem3d.tools.cli.build:build_command")
    out = tmp_path / "db.h5"
    result = CliRunner().invoke(main.cli, ["build", str(captures), "-o", str(out),
                                           "--no-consensus"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert fake.references == [] and {s for _, s in fake.given.values()} == {"first_frame"}
    with open_file(out) as db:
        assert db["subjects/S01/neutral"].attrs["source"] == "first_frame"


def test_scheduler_without_dask_is_one_line(captures, tmp_path, monkeypatch):
    monkeypatch.setattr(build_module, "default_register", lambda: truth_register)
    monkeypatch.setitem(main.COMMANDS, "build", "gem3d.tools.cli.build:build_command")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if missing
    out = tmp_path / "db.h5"
    args = ["build", str(captures), "-o", str(out), "--scheduler", "tcp://127.0.0.1:1"]
    result = CliRunner().invoke(main.cli, args)
    lines = result.stderr.strip().splitlines()
    assert result.exit_code == 1 and lines == [f"Error: {DASK_MISSING}"]
    assert not out.exists()


def test_the_default_build_reads_no_ground_truth(tiny_captures, tiny_database, tmp_path):
    """The guard of the whole build (first-frame fits for the consensus, registration):
    the captures without their ground truth give the same database (content ids leave the
    copied truth out)."""
    stripped = tmp_path / "captures" / "captures.h5"  # not beside the database, as there
    stripped.parent.mkdir()
    shutil.copy(tiny_captures(3, ["S01_anger", "S01_happiness"]) / "captures.h5", stripped)
    with h5py.File(stripped, "r+") as f:
        for video in f["videos"].values():
            del video["ground_truth"]
    report = build(stripped, tmp_path / "db.h5")
    with open_file(tiny_database) as db:
        assert db["subjects/S01/neutral"].attrs["source"] == "consensus"
        assert report.content_id == db.content_id


def test_the_subjects_file_it_was_built_from_gives_an_edits_truth(clean, captures):
    """Oracle: the truth regenerated from the subjects file, at a video's own expression,
    style, intensity and pose, is the (here: true) dense mesh the build wrote."""
    from gem3d.eval.editing_metrics import mean_distance, plan_of, target_meshes
    from gem3d.tools.synth import population

    with open_file(clean.output) as db:
        plan = plan_of(db, captures.parent / "subjects.h5")
        video = db.video("S02_fear")
        truth = video["ground_truth"]
        meshes = target_meshes(
            population.subject(plan, "S02"), "fear", truth["intensity"][()].astype(float),
            truth["rotation"][()].astype(float), truth["translation"][()].astype(float),
        )  # fmt: skip
        error = mean_distance(np.asarray(video["dense"][()], float), meshes[video.attrs["style"]])
    assert error.mean() < 0.3 and error.max() < 0.6  # up to blinks and involuntary motion
