"""Recognising a held-out subject's videos with a model trained on a --direct database."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.cli.main import cli
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.model_file import read_model, write_model
from gem3d.tools.manifold.training import TrainingParams, train
from gem3d.tools.recognize.recognizer import ExpressionRecognizer, decision, recognize_video

from .test_expression_filter import forward

PARAMS = TrainingParams(length=20, n_clusters=12, n_components=20, n_neighbors=8)


@pytest.fixture(scope="module")
def model_file(direct_db, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.h5"
    with GemFile(direct_db) as f:
        write_model(path, train(f, ["S01", "S02"], PARAMS), f)
    return path


def test_the_posterior_of_a_real_model_is_an_hmm_forward_recursion(direct_db, model_file):
    model = read_model(model_file)
    recognizer = ExpressionRecognizer(model)
    with GemFile(direct_db) as f:
        video = f.video("S03_surprise")
        local, neutral = local_meshes(video, "coarse"), neutral_meshes(f, "S03")[0]
    posterior = recognizer.predict_proba(local, neutral)
    moved = recognizer.transfer_.transform(local)
    points = model.embedding.transform(model.deformation_vectors(moved))
    np.testing.assert_allclose(posterior, forward(recognizer.filter, points), rtol=1e-7, atol=1e-10)
    recognizer.start(neutral)  # streaming, one frame at a time, gives the same
    stream = np.array([recognizer.update(frame) for frame in local])
    np.testing.assert_allclose(stream, posterior, atol=1e-9)


def test_most_held_out_videos_are_recognised(direct_db, model_file):
    model = read_model(model_file)
    with GemFile(direct_db) as f:
        held = [v for v in sorted(f.videos) if v.startswith("S03")]
        right = sum(decision(*recognize_video(f, v, model)) == f.video(v).expression for v in held)
    assert right >= 4, f"{right} of {len(held)}"


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def test_recognize_command(direct_db, model_file, tmp_path):
    result = run("recognize", direct_db, "--video", "S03_happiness", "--model", model_file,
                 "--csv", "--plot", tmp_path / "p.png")  # fmt: skip
    lines = result.stdout.strip().splitlines()
    assert lines[0] == "frame," + ",".join(EXPRESSIONS) + ",most_probable"
    rows = np.array([[float(x) for x in line.split(",")[1:7]] for line in lines[1:]])
    np.testing.assert_allclose(rows.sum(axis=1), 1, atol=1e-5)
    assert (tmp_path / "p.png").stat().st_size > 5_000
    table = run("recognize", direct_db, "--video", "S03_happiness", "--model", model_file)
    assert "decision:" in table.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--video", "S01_anger"], "--allow-train-subject"),
        (["--video", "S09_anger"], "no video 'S09_anger'"),
    ],
)
def test_recognize_refuses_what_it_should(direct_db, model_file, args, message):
    result = run("recognize", direct_db, "--model", model_file, *args, code=1)
    assert message in result.stderr and "Traceback" not in result.output
    assert len([x for x in result.stderr.splitlines() if x.startswith("Error")]) == 1


def test_a_model_of_another_database_is_refused(model_file, tmp_path, example):
    other = example()
    with GemFile(other) as f:
        video = next(iter(f.videos))
    result = run("recognize", other, "--video", video, "--model", model_file, code=1)
    assert "--allow-other-db" in result.stderr
