from pathlib import Path

from click.testing import CliRunner

from gem3d.dataset.schema import current_schema
from gem3d.dataset.schema_doc import schema_markdown
from gem3d.tools.cli.main import cli

DOC = Path(__file__).resolve().parents[2] / "schemas" / "gem3d-1.md"


def test_committed_reference_is_up_to_date():
    assert DOC.read_text() == schema_markdown() + "\n", (
        "regenerate: gem3d schema > schemas/gem3d-1.md"
    )


def test_reference_lists_every_dataset():
    text = schema_markdown()
    for path in (
        "/videos/{video}/range/offsets",
        "/model/correspondence/dense_parent",
        "/splits/{split}/{fold}/test",
    ):
        assert f"`{path}`" in text


def test_schema_of_a_file(example):
    result = CliRunner().invoke(cli, ["schema", str(example()), "--json"])
    assert result.exit_code == 0 and f'"version": "{current_schema().version}"' in result.output
