"""Editing a held-out subject's sadness to anger (Eq. 7) on a --direct database."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFile, validate
from gem3d.tools.cli.main import cli
from gem3d.tools.edit.editor import EditParams, edit_video
from gem3d.tools.edit.mapping import swap_map
from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.local_deformation import neutral_meshes
from gem3d.tools.manifold.model_file import read_model, write_model
from gem3d.tools.manifold.training import TrainingParams, train
from gem3d.tools.recognize.recognizer import ExpressionRecognizer

PARAMS = TrainingParams(length=20, n_clusters=12, n_components=20, n_neighbors=8)
VIDEO = "S03_sadness"


@pytest.fixture(scope="module")
def model_file(direct_db, tmp_path_factory):
    path = tmp_path_factory.mktemp("edit-model") / "model.h5"
    with GemFile(direct_db) as f:
        write_model(path, train(f, ["S01", "S02"], PARAMS), f)
    return path


@pytest.fixture(scope="module")
def edited(direct_db, model_file):
    with GemFile(direct_db) as f:
        return edit_video(f, VIDEO, read_model(model_file), swap_map("sadness=anger", 0.5))


def test_fired_frames_use_anger_frames_and_the_rest_is_the_input(direct_db, model_file, edited):
    model = read_model(model_file)
    assert edited.fired.any()
    chosen = edited.source_point[edited.fired]
    assert (model.point_expression[chosen] == 0).all()  # anger, the target
    assert all(model.videos[model.point_video[i]].endswith("_anger") for i in chosen)
    with GemFile(direct_db) as f:
        original = f.video(VIDEO)["dense"][()]
    assert np.array_equal(edited.dense[~edited.changed], original[~edited.changed])
    assert (np.abs(edited.dense[edited.fired] - original[edited.fired]).max(axis=(1, 2)) > 1).all()
    assert (edited.changed >= edited.fired).all()  # every fired frame changed
    np.testing.assert_allclose(np.nansum(edited.target[edited.fired], axis=1), 1)


def test_the_recogniser_reads_the_edit_as_anger(direct_db, model_file, edited):
    model = read_model(model_file)
    m = generic_model()
    with GemFile(direct_db) as f:
        video = f.video(VIDEO)
        R, t = video["pose/rotation"][()].astype(float), video["pose/translation"][()]
        neutral = neutral_meshes(f, "S03")[0]
    coarse = edited.dense[:, m.coarse_to_dense].astype(float)
    local = np.einsum("tvj,tji->tvi", coarse - t[:, None], R)
    posterior = ExpressionRecognizer(model).predict_proba(local, neutral)
    anger = posterior[edited.fired, 0]
    assert np.mean(anger > posterior[edited.fired, 3]) > 0.5  # more anger than sadness


def test_the_cross_fade_leaves_frames_outside_it_alone(direct_db, model_file):
    with GemFile(direct_db) as f:
        model = read_model(model_file)
        plain = edit_video(f, VIDEO, model, swap_map("sadness=anger", 0.5), EditParams(crossfade=0))
        faded = edit_video(f, VIDEO, model, swap_map("sadness=anger", 0.5), EditParams(crossfade=4))
    assert plain.changed.sum() == plain.fired.sum()
    assert faded.changed.sum() > faded.fired.sum()
    last = np.flatnonzero(faded.fired)[-1]
    assert faded.changed[last + 1] and not faded.changed[last + 5 :].any()


@pytest.fixture(scope="module")
def paper_edit(paper_direct_db):
    """The paper preset with S06 held out, its sadness edited to anger (Eq. 7, gamma 0.5)."""
    with GemFile(paper_direct_db) as f:
        model = train(f, ["S01", "S02", "S03", "S04", "S05"])
        edited = edit_video(f, "S06_sadness", model, swap_map("sadness=anger", 0.5))
        original = f.video("S06_sadness")["dense"][()]
        neutral = neutral_meshes(f, "S06")[0]
        video = f.video("S06_sadness")
        R, t = video["pose/rotation"][()].astype(float), video["pose/translation"][()]
    return model, edited, original, neutral, R, t


def test_paper_preset_held_out_edit_takes_anger_frames_and_reads_as_anger(paper_edit):
    model, edited, original, neutral, R, t = paper_edit
    assert edited.fired.sum() >= 10
    chosen = edited.source_point[edited.fired]
    assert (model.point_expression[chosen] == 0).all()  # every replacement is labelled anger
    assert all(v.endswith("_anger") for v in np.asarray(edited.source_video)[edited.fired])
    assert np.array_equal(edited.dense[~edited.changed], original[~edited.changed])
    assert (np.abs(edited.dense[edited.fired] - original[edited.fired]).max(axis=(1, 2)) > 1).all()
    coarse = edited.dense[:, generic_model().coarse_to_dense].astype(float)
    local = np.einsum("tvj,tji->tvi", coarse - t[:, None], R)
    posterior = ExpressionRecognizer(model).predict_proba(local, neutral)[edited.fired]
    assert np.mean(posterior[:, 0] > posterior[:, 3]) > 0.5  # more anger than sadness


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def test_edit_command_writes_the_edit_its_frames_and_a_gif(direct_db, model_file, tmp_path):
    out = tmp_path / "edit"
    result = run("edit", direct_db, "--video", VIDEO, "--model", model_file,
                 "--map", "sadness=anger", "-o", out)  # fmt: skip
    assert "F fired on" in result.stdout
    assert validate(out / "edit.h5") == []
    with GemFile(out / "edit.h5") as e:
        fired = e["edit/fired"][()]
        assert e["edit"].attrs["video"] == VIDEO and fired.any()
        assert all(v.endswith("_anger") for v in np.asarray(e["edit/source_video"][()])[fired])
    assert len(list((out / "frames").glob("*.png"))) == len(fired)
    assert (out / "edit.gif").stat().st_size > 10_000
    assert (out / "edit.mp4").stat().st_size > 1_000


@pytest.mark.parametrize(
    ("args", "message", "code"),
    [
        (["--map", "sadnes=anger"], "valid names: anger, disgust", 2),
        (["--map", "sadness=anger", "--gamma", "1.5"], "gamma", 2),
        (["--map", "surprise=anger", "--gamma", "0.99"], "nothing to edit", 1),
        (["--map", "sadness=anger", "--video", "S01_sadness"], "--allow-train-subject", 1),
    ],
)
def test_bad_edits_are_one_line_and_write_nothing(direct_db, model_file, tmp_path, args,
                                                  message, code):  # fmt: skip
    out = tmp_path / "edit"
    video = [] if "--video" in args else ["--video", VIDEO]
    result = run("edit", direct_db, "--model", model_file, *video, *args, "-o", out, code=code)
    errors = [line for line in result.stderr.splitlines() if line.startswith("Error")]
    assert len(errors) == 1 and message in errors[0] and not out.exists()


def test_a_database_without_camera_is_drawn_by_a_default_one(direct_db, model_file, tmp_path):
    """No session for the video and no neutral texture (as scans without images): both the
    input and the edit are its shaded dense meshes, seen by the default camera."""
    db = tmp_path / "no-camera.h5"
    shutil.copy(direct_db, db)
    with h5py.File(db, "a") as f:
        del f[f"videos/{VIDEO}"].attrs["session"]
        del f["subjects/S03/neutral/texture"]
    out = tmp_path / "edit"
    result = run("edit", db, "--video", VIDEO, "--model", model_file,
                 "--map", "sadness=anger", "-o", out)  # fmt: skip
    assert "default one facing it" in result.stderr
    with GemFile(out / "edit.h5") as e:
        images, changed = e["edit/image"][()], e["edit/changed"][()]
    assert images.shape[1:] == (400, 400, 3)
    grey = images[:, 0, 0]
    assert (grey == grey[0]).all() and (images[:, 200, 200] > grey + 60).all()  # a lit face
    assert (images[changed] != images[np.flatnonzero(~changed)[0]]).any(axis=(1, 2, 3)).all()
