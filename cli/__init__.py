"""The command line: one handler for every subcommand.

Reached as ``python <repo-dir> <subcommand> ...`` (through ``__main__.py``) and
as ``blender -c video_sprites <subcommand> ...`` (registered in ``register()``).
It lives outside ``core`` so that core is a library with no upward reach: the
subcommands call core, and ``animate`` alone reaches the Blender layer, importing
bpy only when it runs, so ``--help`` and the other subcommands work without it.
"""

import argparse
import importlib
import sys

from ..core.errors import Cancelled, VideoSpritesError

__all__ = ["COMMANDS", "build_parser", "main"]

PROG = "video_sprites"

#: subcommand -> module under ``cli.commands``
COMMANDS = {
    "synth": "synth",
    "extract": "extract",
    "calibrate": "calibrate",
    "transitions": "transitions",
    "solve": "solve",
    "tag": "tag",
    "animate": "animate",
}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _load(modname):
    return importlib.import_module(".commands." + modname, __package__)


def build_parser(commands):
    """Build the parser for ``commands`` (name -> loaded command module)."""
    parser = _Parser(prog=PROG, description="Video Sprites: controlled animation of video sprites "
                                            "(Schoedl & Essa, SCA 2002).")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    sub.required = True
    for name, mod in commands.items():
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _parser=p)
    return parser


def main(argv=None):
    """Run one subcommand and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success, 1 for bad input reported by core, 2 for bad arguments,
        130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser({name: _load(mod) for name, mod in COMMANDS.items()})
    try:
        args, extra_args = parser.parse_known_args(argv)
        if extra_args:
            # argparse would blame the top-level program; name the subcommand.
            args._parser.error(f"unrecognized arguments: {' '.join(extra_args)}")
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        return int(args._run(args) or 0)
    except VideoSpritesError as err:
        sys.stderr.write(f"{PROG} {args.command}: error: {err}\n")
        return 1
    except (Cancelled, KeyboardInterrupt):
        sys.stderr.write(f"{PROG} {args.command}: cancelled; nothing was written\n")
        return 130
