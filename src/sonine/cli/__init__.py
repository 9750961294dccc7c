"""The ``sonine`` command: parses flags into the API and prints tables or JSON.

Errors a user can act on (bad parameters, a foreign store, ...) are printed as
one line on stderr with exit status 2 and no traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from sonine._validate import SonineError
from sonine._version import __version__

# Sub-commands live in their own modules: name -> (module, attribute).
_COMMANDS = {
    "theory": ("sonine.cli.theory", "theory"),
    "solve": ("sonine.cli.solve", "solve"),
    "run": ("sonine.cli.run", "run"),
    "evolve": ("sonine.cli.evolve", "evolve"),
    "bench": ("sonine.cli.run", "bench"),
    "sweep": ("sonine.cli.sweep", "sweep"),
    "export": ("sonine.cli.sweep", "export"),
    "report": ("sonine.cli.report", "report"),
    "paper": ("sonine.cli.paper", "paper"),
}


class _LazyGroup(click.Group):
    """Imports a sub-command only when it is used (keeps ``sonine theory`` fast)."""

    def list_commands(self, ctx):
        return sorted(_COMMANDS)

    def get_command(self, ctx, name):
        if name not in _COMMANDS:
            return None
        module, attr = _COMMANDS[name]
        try:
            return getattr(importlib.import_module(module), attr)
        except ModuleNotFoundError as err:
            if err.name != module:  # a real import error inside the command: let it show
                raise
            return None


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="sonine")
def cli():
    """sonine: Sonine coefficients and tails of the homogeneous cooling state of granular gases.

    Reference: N. V. Brilliantov and T. Poeschel, "Breakdown of the Sonine
    expansion for the velocity distribution of Granular Gases", Europhys. Lett.
    Velocities are reduced, c = v / sqrt(2T/m); time is counted in collisions
    per particle.
    """


def main(argv=None) -> int:
    """Console entry point: one-line errors, exit status 2 for bad input.

    ``sonine sweep`` and ``sonine paper`` with several local workers start the workers'
    forkserver first, so that its imports run beside the command's own.
    """
    from sonine import _forkserver

    _forkserver.start_for_command(sys.argv[1:] if argv is None else list(argv))
    try:
        cli.main(args=argv, prog_name="sonine", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("sonine: aborted", err=True)
        return 130
    except click.UsageError as exc:
        message = exc.format_message().replace("\n", " ")
        click.echo(f"sonine: error: {message}", err=True)
        return 2
    except SonineError as exc:
        click.echo(f"sonine: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", err=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
