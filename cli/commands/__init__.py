"""Subcommands of the command line, one module each.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. They parse and validate, then call the algorithm modules
of :mod:`core`; no algorithm lives here.
"""
