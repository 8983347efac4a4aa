"""The add-on's command line: core's subcommands plus those that need Blender."""

from .core import cli as _core_cli

#: subcommands that live outside core (relative module names from this package)
BLENDER_COMMANDS = {}


def main(argv=None):
    """Run a subcommand; see :func:`core.cli.main`."""
    return _core_cli.main(argv, extra=BLENDER_COMMANDS)
