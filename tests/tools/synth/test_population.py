"""The generator: determinism, labels, styles, realism figures, files, contact sheet."""

from dataclasses import replace

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import open_file, validate
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.cli.main import cli
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth import population
from gem3d.tools.synth.expressions import STYLES
from gem3d.tools.synth.preview import contact_sheet
from gem3d.tools.synth.stats import realism_report
from gem3d.tools.synth.subjects_file import write_direct_database, write_subjects

TINY = replace(population.PRESETS["quick"], name="tiny", n_subjects=2, texture_size=128)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("synth")
    plan = population.Plan(TINY, 5)
    write_subjects(folder / "a.h5", plan)
    write_subjects(folder / "b.h5", plan)
    write_direct_database(folder / "db.h5", plan)
    return folder


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None
        )
        attrs = {n: dict(f[n].attrs) for n in ["/", *out]}
    attrs["/"].pop("created")
    return out, attrs


def test_same_seed_gives_identical_files(files):
    (da, aa), (db, ab) = datasets(files / "a.h5"), datasets(files / "b.h5")
    assert da.keys() == db.keys()
    for name in da:
        assert np.array_equal(da[name], db[name]), name
    assert str(aa) == str(ab)


def test_files_validate(files):
    assert validate(files / "a.h5") == []
    assert validate(files / "db.h5") == []
    with open_file(files / "db.h5") as f:
        assert f.kind == "database" and "loso" in f["splits"]
        video = next(iter(f.videos.values()))
        assert video.attrs["direct"] and "ground_truth" in video and "texture" not in video


def test_videos_cover_every_expression_and_probe(files):
    with open_file(files / "a.h5") as f:
        table = f.videos_frame()
    basic = table[table.kind == "basic"]
    assert sorted(basic.expression.unique()) == sorted(EXPRESSIONS) and len(basic) == 12
    assert set(table.kind) == {"basic", "transition", "blend"}


def test_intensity_labels_follow_the_deformation():
    m = generic_model()
    subject, seq = next(population.subjects(population.Plan(TINY, 1), m))
    for video in population.videos(subject, seq, TINY):
        if video.kind != "basic" or video.expression != "happiness":
            continue
        mouth = m.dense_regions["mouth"]
        motion = np.linalg.norm(video.dense[:, mouth] - subject.neutral[mouth], axis=2).mean(axis=1)
        assert video.intensity[0] == 0 and video.intensity.max() == 1
        assert np.corrcoef(motion, video.intensity)[0, 1] > 0.9


def test_apex_differs_where_units_act_and_rigid_vertices_stay(files):
    m = generic_model()
    with open_file(files / "a.h5") as f:
        for video in f.videos.values():
            if video.attrs["kind"] != "basic":
                continue
            t = video["labels"].attrs["apex_frame"]
            d = np.linalg.norm(
                video["dense"][t] - f[f"subjects/{video.subject}/neutral/dense"][()], axis=1
            )
            assert d.max() > 2.0, video.id
            assert d[np.asarray(m.dense_rigid)].max() < 0.5, video.id


def test_styles_of_one_expression_differ():
    m = generic_model()
    subject, _ = next(population.subjects(population.Plan(TINY, 2), m))
    for expression, styles in STYLES.items():
        a, b = (
            subject.units.displacement(*subject.performance.apex(expression, s)) for s in styles
        )
        assert np.sqrt(((a - b) ** 2).sum(axis=1).mean()) > 0.5, expression


def test_realism_figures_from_subjects_and_direct_database_agree(files):
    a, b = realism_report(files / "a.h5"), realism_report(files / "db.h5")
    assert a.n_subjects == 2 and a.n_apex_frames > 20
    assert a.identity_rms == pytest.approx(b.identity_rms, rel=1e-5)
    assert a.knn_local == pytest.approx(b.knn_local)
    for e, v in a.expression_rms.items():
        assert v == pytest.approx(b.expression_rms[e], rel=1e-3)
    assert "identity RMS" in a.format()


def test_contact_sheet_is_a_grid_of_faces(files):
    sheet = contact_sheet(files / "a.h5")
    assert sheet.dtype == np.uint8 and sheet.shape[0] > 2 * 200 and sheet.shape[1] > 7 * 190
    tile = sheet[30:250, 40:230]
    assert 0.2 < (tile.mean(axis=2) > 60).mean() < 0.9  # a face covers a sensible part
    assert contact_sheet(files / "db.h5").shape == sheet.shape


def test_synth_commands(tmp_path, monkeypatch):
    monkeypatch.setitem(population.PRESETS, "quick", TINY)
    runner = CliRunner()
    out = tmp_path / "s.h5"
    assert (
        runner.invoke(cli, ["-q", "synth", "subjects", "-o", str(out), "--seed", "3"]).exit_code
        == 0
    )
    result = runner.invoke(cli, ["synth", "stats", str(out)])
    assert result.exit_code == 0 and "1-NN local deformation" in result.output
    assert (
        runner.invoke(cli, ["synth", "preview", str(out), "-o", str(tmp_path / "p.png")]).exit_code
        == 0
    )
    assert (tmp_path / "p.png").stat().st_size > 10_000
    bad = runner.invoke(cli, ["synth", "stats", str(tmp_path / "p.png")])
    assert bad.exit_code == 1 and "not an HDF5 file" in bad.output


def test_a_plan_round_trips_through_json_and_draws_one_subject_alone():
    plan = population.Plan(replace(population.PRESETS["quick"], texture_size=128), 7)
    back = population.Plan.from_json(plan.to_json())
    assert back == plan
    every = {s.id: s for s, _ in population.subjects(plan)}
    alone = population.subject(back, "S03")
    np.testing.assert_array_equal(alone.neutral, every["S03"].neutral)
    assert alone.performance.styles == every["S03"].performance.styles
    with pytest.raises(KeyError, match="S09"):
        population.subject(plan, "S09")
