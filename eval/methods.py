"""The methods the evaluation suite knows by name (`gem3d eval methods` lists them)."""

from __future__ import annotations

from .baselines import NearestNeighbour, PcaLinear
from .manifold_methods import (
    EuclideanManifold,
    ManifoldMethod,
    NoTransferManifold,
    UnfilteredManifold,
)
from .method import Method, load_method

METHODS: dict[str, type[Method]] = {
    cls.name: cls
    for cls in (
        ManifoldMethod,
        EuclideanManifold,
        NoTransferManifold,
        UnfilteredManifold,
        NearestNeighbour,
        PcaLinear,
    )
}


def method_class(spec: str) -> type[Method]:
    """A registered method by name, or a user's own by ``package.module:Class``."""
    return load_method(spec, METHODS)
