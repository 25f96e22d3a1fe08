"""The mapping function F: Eq. 7, general mixes from JSON, and every way to get it wrong."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.edit.mapping import ExpressionMap, MappingError, read_map, swap_map

SAD, ANGER = EXPRESSIONS.index("sadness"), EXPRESSIONS.index("anger")


def test_eq_7_swaps_sadness_and_anger_when_sadness_passes_gamma():
    F = swap_map("sadness=anger", 0.5)
    p = np.array([0.1, 0.05, 0.05, 0.6, 0.1, 0.1])
    assert F.fires(p) and not F.fires(np.full(6, 1 / 6))
    q = F(p)
    assert q[ANGER] == pytest.approx(0.6) and q[SAD] == pytest.approx(0.1)
    assert q.sum() == pytest.approx(1) and F.targets == ("anger",)


def test_a_general_mix_from_json(tmp_path):
    path = tmp_path / "F.json"
    path.write_text(json.dumps({"mix": {"sadness": {"anger": 0.7, "disgust": 0.3}},
                                "triggers": ["sadness"], "gamma": 0.4}))  # fmt: skip
    F = read_map(path)
    q = F(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]))
    assert q[ANGER] == pytest.approx(0.7) and q.sum() == pytest.approx(1)
    rng = np.random.default_rng(0)
    for p in rng.dirichlet(np.ones(6), 20):  # q always sums to 1
        assert F(p).sum() == pytest.approx(1)
    array = tmp_path / "A.json"
    array.write_text(json.dumps({"mix": F.mix.tolist(), "triggers": ["sadness"], "gamma": 0.4}))
    assert np.array_equal(read_map(array).mix, F.mix)


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"mix": {"sadness": {"joy": 1.0}}, "triggers": ["sadness"], "gamma": 0.5}, "joy"),
        (
            {"mix": {"sadness": {"anger": 0.5}}, "triggers": ["sadness"], "gamma": 0.5},
            "row-stochastic",
        ),
        ({"mix": {}, "triggers": ["sadness"], "gamma": 1.5}, "gamma"),
        ({"mix": {}, "triggers": [], "gamma": 0.5}, "triggers"),
        ({"mix": [[1.0] * 6] * 6, "triggers": ["anger"], "gamma": 0.5}, "row-stochastic"),
        ({"mix": {}, "triggers": ["anger"], "gamma": 0.5, "code": "import os"}, "code"),
    ],
)
def test_bad_files_are_refused_with_the_reason(tmp_path, doc, message):
    path = tmp_path / "F.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(MappingError, match=message):
        read_map(path)


def test_bad_command_line_maps_are_refused():
    with pytest.raises(MappingError, match="valid names: anger, disgust"):
        swap_map("sadnes=anger", 0.5)
    with pytest.raises(MappingError, match="FROM=TO"):
        swap_map("sadness", 0.5)
    with pytest.raises(MappingError, match="gamma"):
        swap_map("sadness=anger", 0.0)
    with pytest.raises(MappingError, match="onto itself"):
        swap_map("anger=anger", 0.5)
    with pytest.raises(MappingError, match="row-stochastic"):
        ExpressionMap(np.ones((6, 6)), ("anger",), 0.5)
