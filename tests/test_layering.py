"""The pipeline's layering (pyproject.toml's import-linter contracts), with the CLI's lazy loads."""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

import pytest
from importlinter.cli import lint_imports

from gem3d.eval import cli as eval_cli
from gem3d.tools.cli import main

ROOT = Path(__file__).resolve().parents[1]
CONTRACTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
LAYERS = next(c for c in CONTRACTS["contracts"] if c["type"] == "layers")["layers"]


def _layer(module: str) -> tuple[int, str]:
    """(index from the top, sibling) of the layer holding `module`; the sibling is the layer
    member it falls in, so independent siblings (`a | b`) can be told apart."""
    for index, layer in enumerate(LAYERS):
        for sibling in layer.strip("()").split("|"):
            sibling = sibling.strip()
            if module == sibling or module.startswith(sibling + "."):
                return index, sibling
    raise AssertionError(f"{module} is in no layer of the contract")


def lazy_loads() -> list[tuple[str, str]]:
    """(importer, imported) of every module the command line loads by name at run time."""
    edges = [(main.__name__, target.split(":")[0]) for target in main.COMMANDS.values()]
    for table in (eval_cli.BENCHMARKS, eval_cli.ACCURACY):
        edges += [(eval_cli.__name__, target) for target in table.values()]
    return edges


def allowed(importer: str, imported: str) -> bool:
    """Whether the layers contract lets `importer` import `imported`."""
    (a, sibling_a), (b, sibling_b) = _layer(importer), _layer(imported)
    independent = "|" in LAYERS[a]
    return a < b or (a == b and (sibling_a == sibling_b or not independent))


def test_the_import_contracts_are_kept(monkeypatch) -> None:
    monkeypatch.chdir(ROOT)
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


@pytest.mark.parametrize(("importer", "imported"), lazy_loads())
def test_every_lazily_loaded_module_keeps_the_layers(importer: str, imported: str) -> None:
    assert allowed(importer, imported), f"{importer} may not load {imported}"
    importlib.import_module(imported)


def test_the_lazy_load_check_catches_an_upward_load() -> None:
    assert not allowed("gem3d.tools.register.frame_fit", "gem3d.tools.build.database")
    assert not allowed("gem3d.tools.synth.population", "gem3d.tools.register.tracking")
    assert not allowed("gem3d.eval.cli", "gem3d.tools.cli.main")
    assert allowed("gem3d.tools.cli.main", "gem3d.eval.cli")
    assert allowed("gem3d.tools.build.database", "gem3d.tools.register.captured_video")
