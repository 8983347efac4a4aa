"""Fixtures for the Blender tier (tests that use the ``bpy`` module).

Blender's user folders (preferences, extensions, their site-packages) are
pointed at a temporary folder before ``bpy`` is imported, once per process,
so tests never touch the real user's Blender setup. Import ``bpy`` in test
modules as usual; this conftest has already imported it.

Fixtures
--------
blender_user_dir : pathlib.Path, session
    The temporary ``BLENDER_USER_RESOURCES`` folder.
build_tool : module, session
    ``tools/build_extension.py`` loaded as a module (``build()``,
    ``blender_ext_script()``, ``BuildError``).
extension_zip : pathlib.Path, session
    The extension zip for this machine's platform (``linux-x64`` on CI), built
    once per session with Blender's own builder into a temp folder, offline:
    the wheels come from the repo's ``wheels/`` cache, and when some are
    missing the session fails saying how to fetch them
    (``.venv/bin/python tools/build_extension.py --fetch-wheels``, which
    ``./dev test`` runs first). The test session never uses the network.
installed_addon : str, session
    Installs ``extension_zip`` into the ``user_default`` repository with
    ``bpy.ops.extensions.package_install_files`` and returns the add-on's
    module name, ``"bl_ext.user_default.video_sprites"``.
addon : module, function
    The installed add-on's package (``bl_ext.user_default.video_sprites``),
    enabled. Its submodules are reached as attributes after importing them,
    e.g. ``importlib.import_module(addon.__name__ + ".core.io.library")``.
    Operators are reached as ``bpy.ops.video_sprites.<name>``.
motion_library : str, session
    A 2,000-sprite synthetic motion library with transitions
    (``tests/core/motion_library.py``, seed 3): blank sprites, real motion.
    Shared by the solve and animate tests (its shortest-path cache too).
fresh_file : None, function, autouse
    Every test starts on an empty file: ``bpy.ops.wm.read_homefile(use_empty=True)``.
    Add-ons stay enabled across it.

Helpers (``from tests.blender.conftest import _digest, _mod``)
-------------------------------------------------------------
_mod(addon, name)
    The add-on's submodule ``name`` (``"scene.solve"``), imported.
_digest(path)
    SHA-256 of a file's bytes: "this .blend is as it was".

Example::

    def test_import_footage(addon, tmp_path):
        scene = bpy.context.scene
        assert bpy.ops.video_sprites.import_footage(filepath=..., directory=str(tmp_path)) == {"FINISHED"}
        assert len(scene.video_sprites.libraries) == 1
"""

import atexit
import hashlib
import importlib
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ADDON_MODULE = "bl_ext.user_default.video_sprites"

_USER_DIR = Path(tempfile.mkdtemp(prefix="video-sprites-blender-user-"))
atexit.register(shutil.rmtree, _USER_DIR, ignore_errors=True)
# The specific variables would override the umbrella one.
for _var in ("BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_DATAFILES", "BLENDER_USER_EXTENSIONS"):
    os.environ.pop(_var, None)
os.environ["BLENDER_USER_RESOURCES"] = str(_USER_DIR)
_BPY_WAS_LOADED = "bpy" in sys.modules

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES on purpose)

if not Path(bpy.utils.user_resource("EXTENSIONS")).resolve().is_relative_to(_USER_DIR.resolve()):
    raise pytest.UsageError(
        "bpy was imported before tests/blender/conftest.py could point BLENDER_USER_RESOURCES at a "
        f"temporary folder (bpy preloaded: {_BPY_WAS_LOADED}); refusing to install into the real "
        "Blender user folder")


def _mod(addon, name):
    """The installed add-on's submodule ``name`` (e.g. ``"scene.solve"``)."""
    return importlib.import_module(f"{addon.__name__}.{name}")


def _digest(path):
    """SHA-256 of the file at ``path``, to check that it was left byte for byte as it was."""
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


@pytest.fixture(scope="session")
def blender_user_dir():
    return _USER_DIR


@pytest.fixture(scope="session")
def build_tool():
    spec = importlib.util.spec_from_file_location("video_sprites_build_extension",
                                                  REPO / "tools" / "build_extension.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def extension_zip(build_tool, tmp_path_factory):
    ext = build_tool._load_blender_ext(build_tool.blender_ext_script())
    platform = ext.platform_from_this_system()
    if platform not in build_tool.PIP_PLATFORM_TAGS:
        pytest.skip(f"the extension is not built for this platform ({platform})")
    missing = build_tool.missing_wheels([platform])
    if missing:
        pytest.fail(f"the wheel cache {REPO / build_tool.WHEEL_FOLDER} lacks {', '.join(missing)}; the tests "
                    f"build offline: fetch them once with `{build_tool.FETCH_COMMAND}` (or run `./dev test`, "
                    "which does that first)", pytrace=False)
    try:
        (zip_path,) = build_tool.build([platform], output_dir=tmp_path_factory.mktemp("dist"),
                                       log=lambda msg: None)
    except build_tool.BuildError as err:
        pytest.fail(f"building the extension failed: {err}")
    return zip_path


@pytest.fixture(scope="session")
def installed_addon(extension_zip):
    result = bpy.ops.extensions.package_install_files(
        filepath=str(extension_zip), repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}, f"installing {extension_zip.name} returned {result}"
    return ADDON_MODULE


@pytest.fixture
def addon(installed_addon):
    import addon_utils

    if not addon_utils.check(installed_addon)[1]:
        assert bpy.ops.preferences.addon_enable(module=installed_addon) == {"FINISHED"}
    return importlib.import_module(installed_addon)


@pytest.fixture(scope="session")
def motion_library(tmp_path_factory):
    from motion_library import make_motion_library

    path = tmp_path_factory.mktemp("motion") / "walk.sprites"
    make_motion_library(str(path), 2000, seed=3)
    return str(path)


@pytest.fixture(autouse=True)
def fresh_file():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield
