"""Fixtures for every tier: the add-on folder as the package ``video_sprites``.

Core tests import ``core.*`` directly (``pytest.ini`` puts the repo root and
``tests/core``, the home of the shared library builders, on ``sys.path``). The
command line lives outside core and reaches it by relative imports, so it is
loaded the way ``__main__.py`` and Blender load it: the repo folder as a package,
here ``video_sprites``. Test modules then import ``video_sprites.cli``.
"""

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _load_package(name="video_sprites"):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, REPO / "__init__.py",
                                                  submodule_search_locations=[str(REPO)])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    return pkg


_load_package()
