"""The installable extension: built and validated by Blender's own tools,
installed like a user would, registered and unregistered without leftovers."""

import importlib
import os
import subprocess
import sys
import tomllib
import types
import zipfile
from pathlib import Path

import addon_utils
import bpy
import pytest

REPO = Path(__file__).resolve().parents[2]
PREFIXES = ("VSPRITES_", "VIDEO_SPRITES_OT_")


def _validate(build_tool, path):
    proc = subprocess.run([sys.executable, str(build_tool.blender_ext_script()), "validate", str(path)],
                          capture_output=True, text=True)
    return proc.returncode, proc.stdout + proc.stderr


def _leftovers():
    """Everything the add-on registers that is still there."""
    found = [name for name in dir(bpy.types) if name.startswith(PREFIXES)]
    for owner, attrs in ((bpy.types.Scene, ("video_sprites",)), (bpy.types.Object, ("video_sprites_actor",)),
                         (bpy.types.WindowManager, ("video_sprites_job", "video_sprites_transitions",
                                                    "video_sprites_browser"))):
        found += [f"{owner.__name__}.{a}" for a in attrs if hasattr(owner, a)]
    found += [f"handler {h.__name__}" for hs in (bpy.app.handlers.frame_change_post, bpy.app.handlers.load_post,
                                                   bpy.app.handlers.save_pre, bpy.app.handlers.undo_post,
                                                   bpy.app.handlers.redo_post)
              for h in hs if h.__module__.startswith("bl_ext.user_default.video_sprites")]
    return found


def _addon_classes(addon):
    registration = importlib.import_module(addon.__name__ + ".registration")
    return list(registration.CLASSES)


def test_source_manifest_passes_blender_validator(build_tool):
    rc, out = _validate(build_tool, REPO)
    assert rc == 0, out
    with open(REPO / "blender_manifest.toml", "rb") as fh:
        manifest = tomllib.load(fh)
    assert manifest["id"] == "video_sprites" and manifest["type"] == "add-on"
    assert isinstance(manifest["permissions"], dict) and manifest["permissions"]["files"]
    wheels = [os.path.basename(w) for w in manifest["wheels"]]
    assert not [w for w in wheels if w.lower().startswith("numpy")], "Blender ships numpy"
    assert {w.split("-")[0] for w in wheels} == {"scipy", "opencv_contrib_python_headless"}


def test_build_never_downloads_and_names_the_missing_wheels_and_the_fetch_step(build_tool, tmp_path,
                                                                               monkeypatch):
    calls = []
    real_run = subprocess.run

    def run(cmd, *args, **kw):
        calls.append(cmd)
        assert "pip" not in cmd, f"build() ran pip: {cmd}"
        return real_run(cmd, *args, **kw)

    monkeypatch.setattr(build_tool.subprocess, "run", run)
    empty = tmp_path / "wheels"
    assert build_tool.missing_wheels(["linux-x64"], wheel_dir=empty) == [
        "scipy-1.17.1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl",
        "opencv_contrib_python_headless-4.11.0.86-cp37-abi3-manylinux_2_17_x86_64.manylinux2014_x86_64.whl"]
    with pytest.raises(build_tool.BuildError, match="--fetch-wheels") as err:
        build_tool.build(["linux-x64"], output_dir=tmp_path / "dist", wheel_dir=empty, log=lambda msg: None)
    assert "scipy-1.17.1" in str(err.value) and "opencv_contrib_python_headless" in str(err.value)
    assert calls == [] and not empty.exists() and not (tmp_path / "dist").exists()


def test_zip_is_valid_and_holds_the_addon_and_only_its_platform_wheels(build_tool, extension_zip):
    rc, out = _validate(build_tool, extension_zip)
    assert rc == 0, out
    with zipfile.ZipFile(extension_zip) as zf:
        names = zf.namelist()
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode("utf-8"))
    for required in ("__init__.py", "registration.py", "properties.py", "panels/main_panel.py",
                     "cli/__init__.py", "core/io/library.py", "operators/_job.py"):
        assert required in names
    top = {n.split("/")[0] for n in names}
    for dev_only in ("tests", "tools", "bench", "docs", ".ci", ".venv", "dist", "out",
                     "dev", "pytest.ini", "requirements.txt", "README.md", ".gitignore"):
        assert dev_only not in top, f"{dev_only} must not ship"
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]

    wheels = sorted(n for n in names if n.endswith(".whl"))
    assert [w.split("/")[1].split("-")[0] for w in wheels] == ["opencv_contrib_python_headless", "scipy"]
    assert all("x86_64" in w and "linux" in w for w in wheels), wheels
    assert manifest["platforms"] == ["linux-x64"]
    assert sorted(manifest["build"]["generated"]["wheels"]) == sorted("./" + w for w in wheels)


def test_installed_addon_registers_its_classes_panel_and_properties(addon):
    assert addon.__name__ == "bl_ext.user_default.video_sprites"
    assert addon_utils.check(addon.__name__) == (True, True)
    classes = _addon_classes(addon)
    assert classes and all(cls.is_registered for cls in classes)
    for cls in classes:
        if issubclass(cls, bpy.types.Operator):
            assert hasattr(bpy.types, cls.bl_idname.split(".")[0].upper() + "_OT_" + cls.bl_idname.split(".")[1])

    panel = bpy.types.VSPRITES_PT_main
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ("VIEW_3D", "UI", "Video Sprites")
    assert hasattr(bpy.types, "VSPRITES_UL_libraries")

    scene = bpy.context.scene
    lib = scene.video_sprites.libraries.add()
    lib.name, lib.count = "dog", 12
    assert scene.video_sprites.libraries[0].count == 12
    assert bpy.context.window_manager.video_sprites_job.running is False


def test_bundled_wheels_import_from_the_extension_site_packages(addon, blender_user_dir):
    extensions = Path(bpy.utils.user_resource("EXTENSIONS")).resolve()
    site = [p for p in sys.path if Path(p).resolve().is_relative_to(extensions) and p.endswith("site-packages")]
    assert len(site) == 1, f"Blender put no extension site-packages on sys.path: {sys.path}"
    site = site[0]
    installed = sorted(os.listdir(site))
    assert "cv2" in installed and "scipy" in installed
    assert "opencv_contrib_python_headless-4.11.0.86.dist-info" in installed
    assert "scipy-1.17.1.dist-info" in installed
    assert not [n for n in installed if n.lower().startswith("numpy")]
    # This venv has its own cv2/scipy earlier on sys.path, so load the bundled
    # ones in a child where the extension's folder comes first (numpy still
    # from the venv, as Blender's own numpy would be).
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import cv2, scipy.sparse.csgraph, numpy; "
            "assert cv2.__file__.startswith(sys.argv[1]), cv2.__file__; "
            "assert scipy.__file__.startswith(sys.argv[1]), scipy.__file__; "
            "assert not numpy.__file__.startswith(sys.argv[1]); "
            "print(cv2.__version__, scipy.__version__, hasattr(cv2, 'ximgproc'))")
    proc = subprocess.run([sys.executable, "-c", code, site], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["4.11.0", "1.17.1", "True"]  # ximgproc: the contrib build

    # And inside Blender, the add-on's core (which imports them) loads.
    importlib.import_module(addon.__name__ + ".core.io.library")


def test_cli_command_is_registered_and_lists_subcommands(addon, capsys):
    registration = importlib.import_module(addon.__name__ + ".registration")
    core_cli = importlib.import_module(addon.__name__ + ".cli")
    assert type(registration._cli_handle).__name__ == "PyCapsule"
    capsys.readouterr()
    assert registration._cli_handler(["--help"]) == 0
    out = capsys.readouterr().out
    assert "usage: video_sprites" in out
    for name in core_cli.COMMANDS:
        assert name in out
    assert registration._cli_handler(["no-such-command"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_disable_enable_disable_leaves_nothing_behind(addon):
    name = addon.__name__
    classes = _addon_classes(addon)
    registration = importlib.import_module(name + ".registration")
    try:
        assert bpy.ops.preferences.addon_disable(module=name) == {"FINISHED"}
        assert addon_utils.check(name)[1] is False
        assert _leftovers() == []
        assert not any(cls.is_registered for cls in classes)
        assert registration._cli_handle is None

        assert bpy.ops.preferences.addon_enable(module=name) == {"FINISHED"}
        enabled = importlib.import_module(name)
        assert addon_utils.check(name) == (True, True)
        assert isinstance(enabled, types.ModuleType) and hasattr(bpy.types.Scene, "video_sprites")
        assert importlib.import_module(name + ".registration")._cli_handle is not None
        assert "VSPRITES_PT_main" in dir(bpy.types)

        assert bpy.ops.preferences.addon_disable(module=name) == {"FINISHED"}
        assert _leftovers() == []
    finally:
        # Later tests expect the add-on enabled (the addon fixture re-enables
        # it too, but leave the session as found).
        if not addon_utils.check(name)[1]:
            bpy.ops.preferences.addon_enable(module=name)


class _Recorder:
    """A stand-in for UILayout that records what draw() asks for."""

    def __init__(self, log):
        self._log = log

    def __getattr__(self, method):
        def call(*args, **kwargs):
            self._log.append((method, args, kwargs))
            return _Recorder(self._log)
        return call


def _draw_panel(context):
    log = []
    bpy.types.VSPRITES_PT_main.draw(types.SimpleNamespace(layout=_Recorder(log)), context)
    return log


def test_panel_draws_the_library_list_and_the_running_jobs_progress(addon):
    context = bpy.context
    settings = context.scene.video_sprites
    job = context.window_manager.video_sprites_job

    log = _draw_panel(context)
    (tl,) = [c for c in log if c[0] == "template_list"]
    assert tl[1][0] == "VSPRITES_UL_libraries"
    assert tl[1][2] == settings and tl[1][3] == "libraries" and tl[1][5] == "active_library"
    assert not [c for c in log if c[0] == "progress" or c[2].get("text") == "Esc cancels"], "no job is running"
    for method, args, _ in log:
        if method == "operator":
            assert hasattr(bpy.types, args[0].split(".")[0].upper() + "_OT_" + args[0].split(".")[1])

    lib = settings.libraries.add()
    lib.name, lib.path, lib.count = "cat", "/tmp/cat_library", 7
    settings.active_library = 0
    job.running, job.label, job.progress = True, "Import Footage", 0.25
    try:
        log = _draw_panel(context)
    finally:
        job.running, job.progress = False, 0.0
    assert ("label", (), {"text": "/tmp/cat_library", "icon": "FILE_FOLDER"}) in log  # shown; Relink edits it
    bars = [c for c in log if c[0] == "progress" or (c[0] == "prop" and c[1][:2] == (job, "progress"))]
    assert len(bars) == 1
    method, args, kwargs = bars[0]
    if method == "progress":
        assert kwargs["factor"] == pytest.approx(0.25) and kwargs["text"] == "Import Footage"

    row_log = []
    bpy.types.VSPRITES_UL_libraries.draw_item(None, context, _Recorder(row_log), settings, lib, 0,
                                              settings, "active_library", 0)
    assert ("label", (), {"text": "7"}) in row_log
    assert ("label", (), {"text": "cat", "icon": "RENDERLAYERS"}) in row_log  # not editable: actors use the name
