"""A built video's labels: the captures' annotation where it has one, else derived.

The simulator writes no labels into captures, so the annotation is added to a copy of a
simulated captures file (`gem3d.dataset.curate.rewrite`: a complete new file); one build of
that copy registers an annotated video and one without annotation.
"""

import h5py
import numpy as np
import pytest

from gem3d.dataset import FileWriter, open_file, validate
from gem3d.dataset.curate import copy_tree, rewrite
from gem3d.tools.build.database import build

ANNOTATED, DERIVED = "S01_happiness", "S01_anger"


def annotation(n: int) -> tuple[np.ndarray, int]:
    """An intensity rising slowly to a plateau of 1 late in the video, and an apex inside the
    plateau: neither where the expression's motion peaks nor the first 1 (the apex is read,
    not recomputed as the argmax)."""
    t = np.arange(n, dtype=np.float64)
    top, end = 0.6 * (n - 1), 0.9 * (n - 1)
    intensity = np.clip(np.minimum(t / top, (n - 1 - t) / (n - 1 - end)), 0, 1)
    apex = int(np.ceil(0.75 * (n - 1)))
    assert intensity[apex] == 1 and np.argmax(intensity) < apex
    return intensity.astype(np.float32), apex


@pytest.fixture(scope="module")
def database(tiny_captures, tmp_path_factory):
    """The database built from captures whose ANNOTATED video carries per-frame intensity."""
    simulated = tiny_captures(3, [DERIVED, ANNOTATED]) / "captures.h5"
    folder = tmp_path_factory.mktemp("labels")
    with open_file(simulated) as f:
        assert all("labels" not in f.video(v) for v in f.videos)  # the simulator writes none
        intensity, apex = annotation(f.video(ANNOTATED).n_frames)

    def annotate(src: h5py.File, out: FileWriter) -> list[str]:
        copy_tree(src, out.h5)
        out.write(f"/videos/{ANNOTATED}/labels/intensity", intensity)
        out.set_attrs(f"/videos/{ANNOTATED}/labels", source="annotated", apex_frame=apex)
        return []

    captures = folder / "captures.h5"
    rewrite(simulated, captures, annotate)
    assert validate(captures) == []
    report = build(captures, folder / "db.h5")
    assert sorted(report.built) == sorted([DERIVED, ANNOTATED])
    return report.output, intensity, apex


def labels(db_path, video_id: str) -> tuple[np.ndarray, int, str]:
    with open_file(db_path) as db:
        group = db.video(video_id)["labels"]
        return group["intensity"][()], int(group.attrs["apex_frame"]), group.attrs["source"]


def test_annotated_labels_are_the_annotation(database):
    path, annotated, apex = database
    assert validate(path) == []
    intensity, apex_frame, source = labels(path, ANNOTATED)
    assert source == "annotated"
    np.testing.assert_array_equal(intensity, annotated)
    assert apex_frame == apex


def test_labels_are_derived_without_annotation(database):
    path, _, _ = database
    intensity, apex_frame, source = labels(path, DERIVED)
    assert source == "derived"
    assert intensity[0] == 0 and intensity.max() == 1 and intensity[apex_frame] == 1
    assert np.all((intensity >= 0) & (intensity <= 1))
