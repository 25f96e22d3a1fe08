"""Every command loads and answers --help; --version works."""

import click
from click.testing import CliRunner

from gem3d.tools.cli.main import COMMANDS, cli


def walk(group: click.Group, ctx: click.Context, prefix: list[str]):
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None, name
        yield [*prefix, name], command
        if isinstance(command, click.Group):
            yield from walk(command, ctx, [*prefix, name])


def test_every_command_loads_and_has_help():
    runner = CliRunner()
    ctx = click.Context(cli)
    seen = []
    for args, _ in walk(cli, ctx, []):
        result = runner.invoke(cli, [*args, "--help"])
        assert result.exit_code == 0, (args, result.output)
        assert "Usage:" in result.output
        seen.append(" ".join(args))
    assert set(COMMANDS) <= set(seen)
    assert {"curate merge", "curate split", "export mesh", "eval bench", "eval accuracy"} <= set(
        seen
    )


def test_version():
    result = CliRunner().invoke(cli, ["--version"])
    assert result.exit_code == 0 and "gem3d" in result.output


def test_unknown_command():
    result = CliRunner().invoke(cli, ["frobnicate"])
    assert result.exit_code == 2 and "No such command" in result.output
