"""The interface every recognition method is scored through, built-in or a user's own.

A method is fitted on the training subjects of one fold and then gives, for every video of
the held-out subjects, a posterior over the six expressions per frame. Its parameters are
fixed before a protocol runs (no inner model selection) and written in the results file, so
a method is rebuilt in a worker from its class and parameters alone.
"""

from __future__ import annotations

import importlib
import os
import sys
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from gem3d.dataset.reader import GemFile


class Recognizer(ABC):
    """A method fitted on one fold's training subjects. One that can also edit sets
    ``edits`` and implements ``edit(f, video_id, mapping) -> EditedVideo`` (Sec. 5.3); the
    evaluation then scores its edits too."""

    edits: bool = False

    @abstractmethod
    def predict(self, f: GemFile, video_id: str) -> np.ndarray:
        """The posterior (T, 6) of a held-out video: each row sums to 1, the fixed
        expression order (`gem3d.dataset.schema.EXPRESSIONS`)."""


class Method(ABC):
    """A recognition method: a name, parameters with defaults, and `fit`."""

    name: ClassVar[str]
    summary: ClassVar[str]
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, **parameters: Any) -> None:
        unknown = sorted(set(parameters) - set(self.defaults))
        if unknown:
            raise ValueError(
                f"method {self.name}: unknown parameter {unknown[0]!r} "
                f"(it takes {', '.join(sorted(self.defaults)) or 'none'})"
            )
        self.parameters = {**self.defaults, **parameters}

    @abstractmethod
    def fit(self, f: GemFile, subjects: Sequence[str]) -> Recognizer:
        """Learn from the basic videos of `subjects` only (the fold's training subjects)."""


class MethodError(ValueError):
    """An unknown method or one that cannot be loaded (one line)."""


def load_method(spec: str, registry: dict[str, type[Method]]) -> type[Method]:
    """A method class by registered name, or by import path ``package.module:Class`` (the
    working folder is searched too)."""
    if spec in registry:
        return registry[spec]
    if ":" not in spec:
        raise MethodError(
            f"unknown method {spec!r}: give one of {', '.join(sorted(registry))} "
            "or an import path package.module:Class"
        )
    module_name, _, attr = spec.partition(":")
    if os.getcwd() not in sys.path:  # a user's module in the working folder, as `python -m`
        sys.path.append(os.getcwd())
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise MethodError(f"method {spec}: cannot load it ({exc})") from None
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise MethodError(f"method {spec}: not a gem3d.eval.method.Method subclass")
    return cls
