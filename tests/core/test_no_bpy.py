"""core/ and the plain-Python command line work where Blender cannot be imported."""

import graphlib
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# Installed first in the child: any import of Blender's modules fails, as it
# would in a Python without bpy (this venv has bpy, so it must be hidden).
BLOCKER = r"""
import importlib.abc, sys
BLOCKED = ("bpy", "mathutils", "bpy_extras", "_bpy", "bmesh", "gpu")
class _NoBlender(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{name} is blocked: this must run without Blender")
        return None
sys.meta_path.insert(0, _NoBlender())
try:
    import bpy
except ImportError:
    pass
else:
    raise SystemExit("blocker failed: bpy imported")
"""

IMPORT_ALL_CORE = BLOCKER + r"""
import importlib, importlib.util, os, pkgutil
repo = sys.argv[1]
# Load the repo as the package video_sprites, as __main__.py and Blender do,
# so the relative imports inside core resolve exactly as in use.
spec = importlib.util.spec_from_file_location(
    "video_sprites", os.path.join(repo, "__init__.py"), submodule_search_locations=[repo])
pkg = importlib.util.module_from_spec(spec)
sys.modules["video_sprites"] = pkg
spec.loader.exec_module(pkg)
core = importlib.import_module("video_sprites.core")

def fail(name):
    raise

cli = importlib.import_module("video_sprites.cli")
names = ["video_sprites.core", "video_sprites.cli"]
for top, path in (("video_sprites.core.", core.__path__), ("video_sprites.cli.", cli.__path__)):
    for info in pkgutil.walk_packages(path, top, onerror=fail):
        importlib.import_module(info.name)
        names.append(info.name)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
assert not leaked, leaked
print("\n".join(names))
"""


def _run(code, *args):
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


def test_every_core_module_imports_without_blender():
    proc = _run(IMPORT_ALL_CORE, str(REPO))
    assert proc.returncode == 0, proc.stderr
    imported = set(proc.stdout.split())
    expected = {"video_sprites.core." + p.relative_to(REPO / "core").with_suffix("").as_posix().replace("/", ".")
                for p in (REPO / "core").rglob("*.py") if p.name != "__init__.py"}
    assert expected <= imported, f"not imported: {sorted(expected - imported)}"
    assert {"video_sprites.cli", "video_sprites.cli.commands.solve", "video_sprites.cli.commands.animate"} <= imported


def test_blocker_really_blocks_bpy():
    proc = _run(BLOCKER + "\nimport bpy\n")
    assert proc.returncode != 0
    assert "bpy is blocked" in proc.stderr


def test_command_line_help_runs_without_blender():
    code = BLOCKER + r"""
import runpy
sys.argv = [sys.argv[1], "--help"]
try:
    runpy.run_path(sys.argv[0], run_name="__main__")
finally:
    leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    assert not leaked, leaked
"""
    proc = _run(code, str(REPO))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: video_sprites")


# --------------------------------------------------------------------------- core reaches nothing outside it

_THIRD_PARTY = {"numpy", "scipy", "cv2"}


def _core_imports():
    """``{module: [(imported module, at module level), ...]}`` for every module under core/."""
    import ast

    out = {}
    for path in sorted((REPO / "core").rglob("*.py")):
        rel = path.relative_to(REPO).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        name = ".".join(parts)
        package = parts if is_pkg else parts[:-1]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = set(map(id, tree.body))
        found = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found += [(a.name, id(node) in top) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                    targets = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
                else:
                    targets = [node.module]
                found += [(t, id(node) in top) for t in targets]
        out[name] = found
    return out


def test_core_imports_only_itself_the_standard_library_numpy_scipy_and_opencv():
    allowed = set(sys.stdlib_module_names) | _THIRD_PARTY
    bad = [(mod, t) for mod, found in _core_imports().items() for t, _ in found
           if t.split(".")[0] != "core" and t.split(".")[0] not in allowed]
    assert bad == []


def test_core_has_no_import_circle():
    imports = _core_imports()
    modules = set(imports)

    def owner(target):
        # "core.io.atomic.atomic_write" names a module or a name inside one: take the longest module
        while target and target not in modules:
            target = target.rpartition(".")[0]
        return target

    graph = {m: {owner(t) for t, at_top in found if at_top and owner(t) and owner(t) != m}
             for m, found in imports.items()}
    # a package's __init__ importing its own submodules is not a circle through them
    graph = {m: {t for t in deps if not m.startswith(t + ".")} for m, deps in graph.items()}
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as err:
        raise AssertionError(f"import circle: {' -> '.join(err.args[1])}") from None
