"""Every registered method: a valid posterior for held-out videos, and nothing of the
held-out subjects read while fitting."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from gem3d.dataset import GemFile
from gem3d.eval.method import MethodError
from gem3d.eval.methods import METHODS, method_class

SMALL = {"length": 20, "n_clusters": 12, "n_components": 20, "n_neighbors": 8}


def small(name: str):
    cls = METHODS[name]
    return cls(**{k: v for k, v in SMALL.items() if k in cls.defaults})


@pytest.fixture(scope="module")
def poisoned(direct_db, tmp_path_factory):
    """The database with every float array of S03 (the held-out subject) NaN."""
    path = tmp_path_factory.mktemp("poisoned") / "poisoned.h5"
    shutil.copy(direct_db, path)
    with h5py.File(path, "r+") as h5:
        groups = [h5["subjects/S03"]] + [h5[f"videos/{v}"] for v in h5["videos"] if "S03" in v]

        def fill(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
                obj[...] = np.full(obj.shape, np.nan, obj.dtype)

        for group in groups:
            group.visititems(fill)
    return path


@pytest.mark.parametrize("name", sorted(METHODS))
def test_a_method_predicts_held_out_videos_without_reading_them_in_fit(name, direct_db, poisoned):
    with GemFile(direct_db) as clean, GemFile(poisoned) as dirty:
        fitted = small(name).fit(clean, ["S01", "S02"])
        blind = small(name).fit(dirty, ["S01", "S02"])
        for video in ("S03_anger", "S03_surprise"):
            p = fitted.predict(clean, video)
            assert p.shape == (clean.video(video).n_frames, 6)
            np.testing.assert_allclose(p.sum(axis=1), 1, atol=1e-9)
            assert (p >= 0).all()
            np.testing.assert_array_equal(blind.predict(clean, video), p)


def test_methods_by_name_or_import_path_and_their_parameters():
    assert method_class("nn-raw") is METHODS["nn-raw"]
    assert method_class("gem3d.eval.baselines:PcaLinear") is METHODS["pca-linear"]
    with pytest.raises(MethodError, match="give one of gem3d"):
        method_class("svm")
    with pytest.raises(MethodError, match="not a gem3d.eval.method.Method"):
        method_class("gem3d.eval.baselines:raw_deformation")
    with pytest.raises(ValueError, match="unknown parameter 'k'"):
        METHODS["nn-raw"](k=3)
    assert METHODS["gem3d-euclidean"]().parameters["metric"] == "euclidean"
    assert METHODS["gem3d-no-filter"]().parameters["filter"] is False
