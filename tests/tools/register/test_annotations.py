"""Hand annotations beside the captures: first-frame points and neutral meshes, read, checked,
exported and used by registration and the build."""

import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.eval.accuracy_registration import score_video
from gem3d.tools.cli.main import cli
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.annotations import Annotations, annotations_in, write_annotations
from gem3d.tools.register.captured_video import register_video

VIDEO = "S01_surprise"
MODEL = generic_model()


@pytest.fixture(scope="module")
def folder(tiny_captures):
    return tiny_captures(5, [VIDEO])


@pytest.fixture(scope="module")
def stripped(folder, tmp_path_factory):
    """The captures without their annotation group, and its export as an annotations folder
    with the subject's true neutral (a perfect hand fit)."""
    root = tmp_path_factory.mktemp("annotated")
    out = CliRunner().invoke(
        cli, ["export", "annotations", str(folder / "captures.h5"), "-o", str(root / "notes")]
    )
    assert out.exit_code == 0, out.output
    assert "first-frame points of 1 videos" in out.output
    out = CliRunner().invoke(
        cli, ["export", "annotations", str(folder / "subjects.h5"), "-o", str(root / "notes")]
    )
    assert out.exit_code == 0 and "1 neutral meshes" in out.output, out.output
    shutil.copy(folder / "captures.h5", root / "captures.h5")
    with h5py.File(root / "captures.h5", "r+") as f:
        del f[f"videos/{VIDEO}/annotation"]
    return root


@pytest.fixture(scope="module")
def plain(folder):
    with open_file(folder / "captures.h5") as f:
        return register_video(f, VIDEO)


def test_folder_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.uniform(50, 300, (22, 2))
    neutral = MODEL.coarse_vertices + rng.normal(0, 1, MODEL.coarse_vertices.shape)
    write_annotations(tmp_path, {"S07_fear": points}, {"S07": neutral})
    (tmp_path / "notes.txt").write_text("ignored")
    notes = Annotations.read(tmp_path)
    assert list(notes.feature_points) == ["S07_fear"] and list(notes.neutrals) == ["S07"]
    np.testing.assert_allclose(notes.feature_points["S07_fear"], points, atol=1e-3)
    np.testing.assert_allclose(notes.neutrals["S07"], neutral, atol=1e-4)
    notes.check(["S07_fear", "S07_anger"], ["S07"], "captures")


@pytest.mark.parametrize(
    "name, text, why",
    [
        ("S01_anger.json", '{"frame": 2, "points": {}}', "points"),
        ("S01_anger.json", '{"frame": 0, "points": {"nose_tip": [1, 2]}}', "no "),
        ("S01_anger.json", "{not json", "not an annotation file"),
        ("S01.ply", "ply\nformat nonsense\n", "does not parse"),
        ("S01.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "has 3 vertices"),
    ],
)
def test_a_bad_file_is_one_line(tmp_path, name, text, why):
    (tmp_path / name).write_text(text)
    with pytest.raises(GemFileError) as error:
        Annotations.read(tmp_path)
    assert why in str(error.value) and "\n" not in str(error.value)


def test_first_frame_points_must_be_of_frame_0(tmp_path):
    points = {n: [10.0, 20.0] for n in MODEL.feature_names}
    (tmp_path / "S01_anger.json").write_text(str({"frame": 3, "points": points}).replace("'", '"'))
    with pytest.raises(GemFileError, match="tracking starts at frame 0"):
        Annotations.read(tmp_path)


def test_check_refuses_what_the_source_lacks(tmp_path):
    write_annotations(tmp_path, {"S01_anger": np.zeros((22, 2))}, {"S09": MODEL.coarse_vertices})
    notes = Annotations.read(tmp_path)
    with pytest.raises(GemFileError, match="no subject of the source: S09"):
        notes.check(["S01_anger"], ["S01"], "captures")
    with pytest.raises(GemFileError, match="no video of the source: S01_anger"):
        notes.check(["S01_fear"], ["S09"], "captures")
    with pytest.raises(GemFileError, match="annotation.json"):
        notes.check(["S01_anger"], ["S09"], "scans")
    with pytest.raises(GemFileError, match="not an annotations folder"):
        Annotations.read(tmp_path / "S01_anger.json")


def test_exported_first_frame_points_register_the_same(folder, stripped, plain):
    with open_file(folder / "captures.h5") as f:
        exported, neutrals = annotations_in(f)
    assert list(exported) == [VIDEO] and neutrals == {}
    notes = Annotations(feature_points=Annotations.read(stripped / "notes").feature_points)
    with open_file(stripped / "captures.h5") as f:
        with pytest.raises(GemFileError, match="no first-frame annotation"):
            register_video(f, VIDEO)
        again = register_video(f, VIDEO, annotations=notes)
    assert again.neutral_source == "first_frame"
    np.testing.assert_allclose(again.feature_points[0], plain.feature_points[0], atol=1e-3)
    # the first frame alike; later frames within the tracker's rounding: most vertices to
    # a hundredth of a mm, a few by a fraction of a mm (a point kept or lost, or an eyelid
    # vertex drawn onto the surface or not at the eye's hole, on a sub-millipixel
    # difference moves part of a frame's fit, and the fit that follows it)
    np.testing.assert_allclose(again.coarse[0], plain.coarse[0], atol=0.01)
    apart = np.linalg.norm(again.coarse - plain.coarse, axis=2)
    assert np.median(apart) < 0.01 and np.sqrt((apart**2).mean()) < 0.3


def test_a_neutral_fitted_by_hand_makes_the_reference_frame_better(stripped, plain, tmp_path):
    out = CliRunner().invoke(
        cli,
        ["build", str(stripped / "captures.h5"), "-o", str(tmp_path / "db.h5"),
         "--annotations", str(stripped / "notes")],
    )  # fmt: skip
    assert out.exit_code == 0, out.output
    assert "first-frame points of 1 videos, 1 neutral meshes" in out.output
    assert validate(tmp_path / "db.h5") == []
    with open_file(tmp_path / "db.h5") as db:
        assert db["subjects/S01/neutral"].attrs["source"] == "annotated"
    with open_file(stripped / "captures.h5") as f:
        annotated = register_video(f, VIDEO, annotations=Annotations.read(stripped / "notes"))
    before, after = score_video(plain), score_video(annotated)
    assert after["reference_rms_mm"] < 0.75 * before["reference_rms_mm"]
    assert after["coarse_rms_mm"] < before["coarse_rms_mm"]


def test_build_refuses_annotations_of_another_source(stripped, tmp_path):
    notes = tmp_path / "notes"
    shutil.copytree(stripped / "notes", notes)
    shutil.copy(notes / "S01.obj", notes / "S02.obj")
    out = CliRunner().invoke(
        cli,
        ["build", str(stripped / "captures.h5"), "-o", str(tmp_path / "db.h5"),
         "--annotations", str(notes)],
    )  # fmt: skip
    assert out.exit_code != 0 and "annotates no subject of the source: S02" in out.output
    assert not (tmp_path / "db.h5").exists()


def test_a_subjects_neutral_is_the_hand_fit_else_its_neutral_scans_else_the_consensus():
    hand, agreed, start, seen = (np.full((4, 3), k, np.float64) for k in range(4))
    notes = Annotations(
        neutrals={"S01": hand},
        neutral_scans={"S01": (start, seen), "S02": (start, seen)},
        consensus={"S01": agreed, "S02": agreed, "S03": agreed},
    )
    assert notes.neutral_of("S01") == (hand, "annotated")
    assert notes.neutral_of("S02") == (start, "neutral_scan")  # it starts from the first fit
    assert notes.neutral_of("S03") == (agreed, "consensus")
    assert notes.neutral_of("S04") == (None, "first_frame")


def test_a_population_is_read_and_must_be_two_or_more(tmp_path):
    rng = np.random.default_rng(1)
    faces = {f"P{k}": MODEL.coarse_vertices + rng.normal(0, 1, MODEL.coarse_vertices.shape)
             for k in range(3)}  # fmt: skip
    write_annotations(tmp_path / "population", {}, faces)
    notes = Annotations.read(tmp_path)
    assert sorted(notes.population) == ["P0", "P1", "P2"] and notes.neutrals == {}
    notes.check([], [], "captures")  # population meshes name no subject of the source
    assert len(notes.shape_model(30).sd) == 2  # three faces vary in two modes
    (tmp_path / "population" / "P1.obj").unlink()
    (tmp_path / "population" / "P2.obj").unlink()
    with pytest.raises(GemFileError, match="2 or more meshes"):
        Annotations.read(tmp_path).check([], [], "captures")


def test_registration_learns_its_shape_model_from_a_population(stripped, plain, tmp_path):
    """A population of the subject's own face, moved and a little varied: the learned model's
    most probable face is nearly the subject's, so the first frame starts much closer."""
    rng = np.random.default_rng(2)
    truth = Annotations.read(stripped / "notes").neutrals["S01"]
    population = {}
    for k in range(6):
        turn, _ = np.linalg.qr(np.eye(3) + rng.normal(0, 0.05, (3, 3)))
        turn *= np.sign(np.linalg.det(turn))
        population[f"P{k}"] = (truth + rng.normal(0, 0.3, truth.shape)) @ turn.T + rng.normal(
            0, 5, 3
        )
    write_annotations(tmp_path / "notes" / "population", {}, population)
    with open_file(stripped / "captures.h5") as f:
        notes = Annotations(
            feature_points=Annotations.read(stripped / "notes").feature_points,
            population=Annotations.read(tmp_path / "notes").population,
        )
        learned = register_video(f, VIDEO, annotations=notes)
    assert learned.neutral_source == "first_frame"
    before, after = score_video(plain), score_video(learned)
    assert after["reference_rms_mm"] < 0.75 * before["reference_rms_mm"], (before, after)
