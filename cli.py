"""The add-on's command line: core's subcommands plus those that need Blender."""

from .core import cli as _core_cli

#: subcommands that live outside core (relative module names from this package); their
#: modules import bpy only when they run, so ``--help`` and core's commands work without it
BLENDER_COMMANDS = {
    "animate": ".animate",
}


def main(argv=None):
    """Run a subcommand; see :func:`core.cli.main`."""
    return _core_cli.main(argv, extra=BLENDER_COMMANDS)
