"""The README's example of a user's own method runs as written, through `gem3d eval run`."""

from __future__ import annotations

import re
import sys
from pathlib import Path

from click.testing import CliRunner

from gem3d.eval.results_file import read_results
from gem3d.tools.cli.main import cli

README = Path(__file__).parents[2] / "README.md"


def test_the_readme_method_is_scored_by_the_same_commands(direct_db, tmp_path, monkeypatch):
    text = README.read_text("utf-8")
    section = text[text.index("### Your own method") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (tmp_path / "mymethods.py").write_text(code, "utf-8")
    monkeypatch.chdir(tmp_path)  # as a user runs it, from the folder holding mymethods.py
    monkeypatch.setattr(sys, "path", list(sys.path))
    out = tmp_path / "results" / "nearest-mean.json"
    result = CliRunner().invoke(cli, ["eval", "run", str(direct_db), "--method",
                                      "mymethods:NearestMean", "-o", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    results = read_results(out)
    assert results.method["name"] == "nearest-mean" and len(results.videos) == 18
    checked = CliRunner().invoke(cli, ["eval", "check", str(out), "--db", str(direct_db)])
    assert checked.exit_code == 0 and "| 1 | nearest-mean |" in checked.stdout
    sys.modules.pop("mymethods", None)
