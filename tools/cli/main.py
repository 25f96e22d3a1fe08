"""The `gem3d` command: a thin click group whose subcommands load on first use."""

from __future__ import annotations

import importlib
import sys
import traceback
from typing import Any, NoReturn

from . import signals

signals.arm_script()  # a Ctrl-C from here on is one line, even while click loads

import click  # noqa: E402

from .options import quiet_option  # noqa: E402

# name -> "module:attribute"; each module holds one command or command group.
COMMANDS = {
    "validate": "gem3d.tools.cli.validate:validate",
    "info": "gem3d.tools.cli.info:info",
    "build": "gem3d.tools.cli.build:build_command",
    "capture": "gem3d.tools.cli.capture:capture",
    "curate": "gem3d.tools.cli.curate:curate",
    "export": "gem3d.tools.cli.export:export",
    "publish": "gem3d.tools.cli.publish:publish",
    "verify": "gem3d.tools.cli.publish:verify",
    "demo": "gem3d.tools.cli.demo:demo",
    "schema": "gem3d.tools.cli.schema:schema",
    "synth": "gem3d.tools.cli.synth:synth_group",
    "train": "gem3d.tools.cli.train:train_command",
    "plot": "gem3d.tools.cli.plot:plot",
    "recognize": "gem3d.tools.cli.recognize:recognize",
    "edit": "gem3d.tools.cli.edit:edit",
    "eval": "gem3d.tools.cli.evaluate:eval_group",
}


class LazyGroup(click.Group):
    """Loads each subcommand's module only when it is listed or run; bad input, I/O failures
    and interrupts become one line."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attr)

    def main(self, *args: Any, **kwargs: Any) -> Any:
        with signals.handled():  # before the subcommand's module (numpy, h5py) loads
            return super().main(*args, **kwargs)

    def invoke(self, ctx: click.Context) -> object:
        if "gem3d.dataset.atomic" in sys.modules:  # (several commands in one process: tests)
            sys.modules["gem3d.dataset.atomic"].published.clear()
        try:
            result = super().invoke(ctx)
        except BaseException as exc:  # noqa: B036 - every way out removes the temporaries
            signals.settle()
            stop(exc)
        signals.settle()
        return result


def stop(exc: BaseException) -> NoReturn:
    """End a failed or interrupted command: one line on stderr and its exit code.

    SIGINT and SIGTERM end it with 130 and 143 whatever exception they caused on the way
    out; bad input and I/O failures with 1. A process holding an HDF5 file whose write failed
    ends without HDF5's shutdown, which would crash on it (`gem3d.dataset.h5failures`).
    """
    # Only what is loaded already: an interrupt may have stopped numpy half-way through its
    # import, which cannot be imported again; and what is not loaded wrote nothing.
    atomic = sys.modules.get("gem3d.dataset.atomic")
    h5failures = sys.modules.get("gem3d.dataset.h5failures")
    errors = sys.modules.get("gem3d.dataset.errors")
    broken = h5failures is not None and h5failures.kept()
    if atomic is not None:
        atomic.discard_all()  # the temporaries an exception skipped past
    signum = signals.received()
    if signum is not None:
        note = exc.note if isinstance(exc, signals.Interrupted) else signals.NOTHING_WRITTEN
        done = [p for p in atomic.published if p.exists()] if atomic is not None else []
        if note == signals.NOTHING_WRITTEN and done:  # stopped after an output was complete
            note = f"interrupted; wrote {', '.join(map(str, done))} (complete)"
        line, code = note, 128 + signum
    elif isinstance(exc, OSError) or (errors is not None and isinstance(exc, errors.GemFileError)):
        line, code = f"Error: {exc}", 1
    else:
        if broken:  # a bug, with a file HDF5 cannot close: its traceback, then out
            traceback.print_exception(exc)
            h5failures.exit_now(1)
        raise exc  # click's own exits and usage errors; a bug keeps its traceback
    click.echo(line, err=True)
    if broken:
        h5failures.exit_now(code)
    raise click.exceptions.Exit(code)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gem3d", prog_name="gem3d")
@quiet_option
@click.pass_context
def cli(ctx: click.Context, quiet: bool) -> None:
    """gem3d: build, curate, score and edit 3D facial-expression video databases.

    Data go to stdout, messages and progress bars to stderr.
    """
    ctx.ensure_object(dict)["quiet"] = quiet
