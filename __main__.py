"""``python <repo-dir> <subcommand> ...``: the command line without Blender.

The folder is loaded as the package ``video_sprites`` so that the same relative
imports work here and inside Blender (where it is ``bl_ext.<repo>.video_sprites``).
"""

import importlib.util
import os
import sys


def _load_package():
    here = os.path.dirname(os.path.abspath(__file__))
    spec = importlib.util.spec_from_file_location(
        "video_sprites", os.path.join(here, "__init__.py"), submodule_search_locations=[here])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["video_sprites"] = pkg
    spec.loader.exec_module(pkg)
    return pkg


if __name__ == "__main__":
    if sys.path and os.path.abspath(sys.path[0]) == os.path.dirname(os.path.abspath(__file__)):
        # The repo folder itself on sys.path would make core/ importable twice
        # under two names; everything goes through the package instead.
        sys.path.pop(0)
    _load_package()
    from video_sprites import cli

    sys.exit(cli.main(sys.argv[1:]))
