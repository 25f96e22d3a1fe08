"""A subject's Neutral scans folder: fitted first, it is the neutral every video of the subject
starts from and is measured against, and the database's neutral says `neutral_scan`.

The synthetic case: simulated landmark scans of S01's anger and happiness (F001 in the
folder); the Neutral folder holds anger's first two frames (neutral in the truth), and
happiness is cut to start near its apex, so its own first frame is an expression. The real
case: the james scan as Neutral/0000 and as its one video's frame.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from probe import run
from realscan import SUBJECT, VIDEO, james_folder

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.tools.build.database import build
from gem3d.tools.build.neutral_scans import (
    FILE,
    ScannedNeutral,
    aligned_mean,
    read_neutral_scans,
    write_neutral_scans,
)
from gem3d.tools.build.shards import SubjectNeutral, shard_folder, shard_path
from gem3d.tools.capture.scans import ScanFolder
from gem3d.tools.face.pose import rigid_align
from gem3d.tools.register.annotations import write_annotations
from gem3d.tools.register.registered import RegisteredVideo

HAPPY, ANGER = "F001_happiness", "F001_anger"
START = 7  # happiness from this frame on: its truth is 0.94 there


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """RMS (mm) between two meshes after rigid alignment."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.sqrt(((rigid_align(a, b) - b) ** 2).sum(axis=1).mean()))


def with_neutral(
    simulated: Path, root: Path, videos=("Angry", "Happy"), start: int = START
) -> Path:
    """A copy of `simulated` (F001/Angry, F001/Happy) holding `videos`, with F001/Neutral
    from anger's frames 0 and 1 (with its camera and annotation, textured) and happiness
    starting at frame `start` (landmarks)."""
    shutil.copytree(simulated, root)
    subject = root / "F001"
    (subject / "Neutral").mkdir()
    for file in (subject / "Angry").iterdir():
        if file.name[:5] in ("0000.", "0001.") or file.name in ("camera.json", "annotation.json"):
            shutil.copy(file, subject / "Neutral" / file.name)
    happy = subject / "Happy"
    truth = dict(np.load(happy / "ground_truth.npz"))
    for k in range(len(truth["intensity"]) if start else 0):
        for suffix in (".ply", ".landmarks.txt"):
            frame = happy / f"{k:04d}{suffix}"
            if k < start:
                frame.unlink()
            else:
                frame.rename(happy / f"{k - start:04d}{suffix}")
    np.savez(happy / "ground_truth.npz", **{k: v[start:] for k, v in truth.items()})
    for folder in {"Angry", "Happy"} - set(videos):
        shutil.rmtree(subject / folder)
    return root


@pytest.fixture(scope="module")
def simulated(scans):
    return scans("landmarks", videos=("S01_happiness", "S01_anger"))


@pytest.fixture(scope="module")
def true_neutral(scan_subjects):
    with open_file(scan_subjects) as f:
        return f.h5["subjects/S01/neutral/coarse"][()].astype(np.float64)


@pytest.fixture(scope="module")
def built(simulated, tmp_path_factory):
    root = with_neutral(simulated, tmp_path_factory.mktemp("neutral") / "scans")
    report = build(root, root.parent / "db.h5", keep_shards=True)
    return root, report


def test_the_neutral_folder_is_no_video_and_its_fit_is_the_subjects_neutral(built, true_neutral):
    root, report = built
    assert sorted(report.built) == [ANGER, HAPPY] and validate(report.output) == []
    with open_file(report.output) as db:
        assert sorted(db.videos) == [ANGER, HAPPY]
        node = db.h5["subjects/F001/neutral"]
        attrs = dict(node.attrs)
        assert (attrs["source"], attrs["video"], attrs["frame"]) == (
            "neutral_scan",
            "F001/Neutral",
            0,
        )
        neutral = node["coarse"][()]
        video = db.video(HAPPY)
        R, t = video["pose/rotation"][0].astype(np.float64), video["pose/translation"][0]
        first = (video["coarse"][0] - t) @ R  # the video's own first frame, head frame
    # measured: the neutral 0.77 mm from the truth's (the consensus of the videos' first
    # frames, without the folder: 1.48 mm), happiness's first frame 1.61 mm
    assert rms(neutral, true_neutral) < 1.0 < rms(first, true_neutral)
    with ScanFolder(root) as scans:
        assert scans.neutral_subjects == ["F001"] and scans.neutral("F001").n_frames == 2


def test_every_video_starts_from_it_and_is_measured_against_it(built):
    """Happiness starts near its apex: its first frames read as the expression (against its
    own first frame they would read 0), and its labels follow the truth."""
    _, report = built
    with open_file(report.output) as db:
        for vid in (ANGER, HAPPY):
            video = db.video(vid)
            intensity, truth = video["labels/intensity"][()], video["ground_truth/intensity"][()]
            assert video["labels"].attrs["source"] == "derived"
            bound = 0.95 if vid == ANGER else 0.7  # measured 0.990 and 0.792 (its fit, started
            # at the apex, does not come all the way back: its last frames read 0.4-0.6)
            assert np.corrcoef(intensity, truth)[0, 1] > bound, vid
        happy = db.video(HAPPY)["labels/intensity"][()]
    assert happy[:3].min() > 0.8  # measured 0.89 0.96 1.0 (truth 0.94 1.0 1.0)
    shards = report.shards
    assert (shards / FILE).is_file() and sorted(read_neutral_scans(shards / FILE)) == ["F001"]
    for vid in (ANGER, HAPPY):
        with open_file(shard_path(shards, vid)) as shard:
            assert shard.h5["subjects/F001/neutral"].attrs["source"] == "neutral_scan"


def test_a_resumed_build_starts_from_the_neutral_the_first_run_fitted(built, tmp_path):
    root, report = built
    folder = shard_folder(tmp_path / "again.h5")
    shutil.copytree(report.shards, folder)
    shard_path(folder, HAPPY).unlink()
    again = build(root, tmp_path / "again.h5", resume=True)
    assert again.built == [HAPPY] and again.reused == [ANGER]
    assert again.content_id == report.content_id


def test_a_hand_fitted_neutral_wins_over_the_neutral_folder(simulated, true_neutral, tmp_path):
    root = with_neutral(simulated, tmp_path / "scans", videos=("Happy",))
    notes = tmp_path / "annotations"
    write_annotations(notes, {}, {"F001": true_neutral})
    report = build(root, tmp_path / "db.h5", annotations=notes, keep_shards=True)
    with open_file(report.output) as db:
        assert db.h5["subjects/F001/neutral"].attrs["source"] == "annotated"
    assert not (report.shards / FILE).exists()  # the folder was not registered


def test_a_textured_neutral_folder_gives_the_neutral_its_image(scans, tmp_path):
    """Textured scans: the Neutral folder's first image is the neutral's texture, of the
    videos' camera's size (one database, one image size)."""
    textured = scans("textured", videos=("S01_happiness", "S01_anger"))
    root = with_neutral(textured, tmp_path / "scans", videos=("Happy",), start=0)
    report = build(root, tmp_path / "db.h5")
    assert validate(report.output) == []
    first = np.asarray(Image.open(root / "F001" / "Neutral" / "0000.png").convert("RGB"))
    with open_file(report.output) as db:
        node = db.h5["subjects/F001/neutral"]
        assert node.attrs["source"] == "neutral_scan" and node.attrs["scanned"]
        assert node["texture"].shape == db.video(HAPPY)["texture"].shape[1:]
        assert np.array_equal(node["texture"][()], first)


def test_the_real_scan_as_its_own_neutral(tmp_path):
    """The james scan as Neutral/0000 and as its video's one frame: the video starts from the
    folder's fit and reads neutral against it (two workers: the neutral crosses processes)."""
    root = james_folder(james_folder(tmp_path / "scans"), folder="Neutral")
    report = build(root, tmp_path / "james.h5", workers_count=2)
    assert validate(report.output) == []
    with open_file(report.output) as db:
        node = db.h5[f"subjects/{SUBJECT}/neutral"]
        assert node.attrs["source"] == "neutral_scan" and node.attrs["video"] == "J001/Neutral"
        video = db.video(VIDEO)
        R, t = video["pose/rotation"][0].astype(np.float64), video["pose/translation"][0]
        first = (video["coarse"][0] - t) @ R
        assert video["labels/intensity"][()].max() <= 0.05
        assert rms(first, node["coarse"][()]) < 0.5  # the same scan, fitted from it


def test_a_neutral_folder_without_a_usable_frame_is_one_error_line(tmp_path):
    root = james_folder(tmp_path / "scans")
    neutral = root / SUBJECT / "Neutral"
    neutral.mkdir()
    shutil.copy(next((root / SUBJECT / "Happy").glob("0000.ljson")), neutral / "0000.ljson")
    (neutral / "0000.obj").write_text("not a mesh\n")
    out = tmp_path / "db.h5"
    probe = run(["-q", "build", str(root), "-o", str(out)], tmp_path)
    probe.assert_clean_failure(1)
    assert str(neutral) in probe.lines[0] and "no valid first frame" in probe.lines[0]
    assert not out.exists() and not shard_folder(out).exists()


def registered(coarse: np.ndarray, dense: np.ndarray, valid: np.ndarray) -> RegisteredVideo:
    """A registered video of these meshes (T, ., 3), identity pose."""
    T = len(coarse)
    return RegisteredVideo(
        "F001_neutral", {"subject": "F001", "scanned": True}, None, None, None, None,
        coarse.astype(np.float32), dense.astype(np.float32),
        np.tile(np.eye(3, dtype=np.float32), (T, 1, 1)), np.zeros((T, 3), np.float32),
        np.zeros(T, np.float32), "derived", 0, valid, (~valid).astype(np.uint8),
    )  # fmt: skip


def test_the_neutral_is_the_aligned_mean_of_the_valid_frames(simulated, true_neutral, tmp_path):
    """Four noisy frames of one face, each moved rigidly, one of them flagged: the mean of
    the valid ones, in the first valid frame's place, dense moved with coarse."""
    rng = np.random.default_rng(3)
    dense_face = rng.normal(0, 40, (50, 3))
    turns = [np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(4)]
    turns = [q * np.sign(np.linalg.det(q)) for q in turns]
    coarse = np.stack([(true_neutral + rng.normal(0, 0.5, true_neutral.shape)) @ q.T + 20 * k
                       for k, q in enumerate(turns)])  # fmt: skip
    dense = np.stack([dense_face @ q.T + 20 * k for k, q in enumerate(turns)])
    coarse[0] += 30 * rng.normal(size=coarse[0].shape)  # the flagged frame: nothing like it
    valid = np.array([False, True, True, True])
    with ScanFolder(with_neutral(simulated, tmp_path / "scans", videos=("Happy",))) as scans:
        folder = scans.neutral("F001")
    neutral = aligned_mean(registered(coarse, dense, valid), folder)
    assert (neutral.source, neutral.video, neutral.frame) == ("neutral_scan", "F001/Neutral", 1)
    mean = neutral.arrays["coarse"]
    assert rms(mean, true_neutral) < 0.65 < min(rms(c, true_neutral) for c in coarse[1:])
    assert np.abs(mean - coarse[1]).max() < 3  # in frame 1's place
    np.testing.assert_allclose(neutral.arrays["dense"], dense[1], atol=0.5)
    assert neutral.arrays["rotation"].shape == (3, 3) and "texture" not in neutral.arrays


def test_the_fitted_neutrals_file_round_trips_and_a_bad_one_is_one_error(tmp_path):
    rng = np.random.default_rng(4)

    def arrays(textured: bool) -> dict[str, np.ndarray]:
        out = {name: rng.normal(size=shape).astype(np.float32)
               for name, shape in (("coarse", (5, 3)), ("dense", (7, 3)), ("rotation", (3, 3)),
                                   ("translation", (3,)))}  # fmt: skip
        return out | ({"texture": np.zeros((4, 6, 3), np.uint8)} if textured else {})

    neutrals = {
        s: ScannedNeutral(
            rng.normal(size=(5, 3)).astype(np.float32),
            SubjectNeutral(arrays(s == "file"), "neutral_scan", f"{s}/Neutral", 2, True),
        )
        for s in ("S01", "file", "allow_pickle", "a_1")
    }
    path = tmp_path / FILE
    write_neutral_scans(path, neutrals)
    back = read_neutral_scans(path)
    assert sorted(back) == sorted(neutrals)
    for s, scanned in neutrals.items():
        n, b = scanned.neutral, back[s].neutral
        assert (b.source, b.video, b.frame, b.scanned) == ("neutral_scan", n.video, 2, True)
        np.testing.assert_array_equal(back[s].start, scanned.start)
        assert sorted(b.arrays) == sorted(n.arrays)
        for name, value in n.arrays.items():
            np.testing.assert_array_equal(b.arrays[name], value)
    write_neutral_scans(path, {})
    assert read_neutral_scans(path) == {}
    path.write_bytes(b"not a numpy file")
    with pytest.raises(GemFileError, match="neutrals of Neutral folders"):
        read_neutral_scans(path)
