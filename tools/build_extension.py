"""Build the installable extension zips (``./dev build``).

One zip per platform in ``dist/``, made by Blender's own extension builder
(``bl_pkg/cli/blender_ext.py``, shipped inside the bpy wheel) with
``--split-platforms``, so each zip carries only its own platform's wheels::

    ./dev build                          # every platform in blender_manifest.toml
    ./dev build --platform linux-x64     # just one (repeatable)
    ./dev build --output-dir /tmp/zips
    ./dev build --fetch-wheels           # only download the missing wheels, build nothing

The wheels named in the manifest are fetched with ``pip download`` into
``wheels/`` (kept out of git) the first time and reused afterwards. Fetching
is a step of its own (``fetch_wheels``, ``--fetch-wheels``): ``build()`` never
touches the network and names the missing wheels instead, so the test session
builds offline; the command line fetches before it builds. Because
Blender's builder wants every listed wheel to exist and builds every listed
platform, the add-on is staged into a temporary folder holding a manifest
narrowed to the chosen platforms and only their wheels; the build and the
validation of each zip run there.

Exit status: 0 on success, 1 with a one-line ``error:`` message otherwise.
"""

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

__all__ = ["PIP_PLATFORM_TAGS", "BuildError", "blender_ext_script", "build", "fetch_wheels", "main",
           "missing_wheels"]

REPO = Path(__file__).resolve().parents[1]
MANIFEST = "blender_manifest.toml"
WHEEL_FOLDER = "wheels"

#: Blender platform -> pip ``--platform`` tags, most preferred first. pip does
#: not fall back to older manylinux tags by itself (OpenCV 4.11 is only built
#: for manylinux2014 = manylinux_2_17, SciPy 1.17 for manylinux_2_28), while a
#: macOS tag also admits older macOS releases. macOS 13 is what OpenCV 4.11 needs.
PIP_PLATFORM_TAGS = {
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_17_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_13_0_arm64",),
    "macos-x64": ("macosx_13_0_x86_64",),
}

#: the Python of Blender 4.2 to 5.0, which the wheels must match
PYTHON_VERSION = "3.11"

#: what to run to fill ``wheels/`` (the one step that needs the network)
FETCH_COMMAND = ".venv/bin/python tools/build_extension.py --fetch-wheels"


class BuildError(Exception):
    """A build step failed; the message is one line saying what to do."""


def blender_ext_script():
    """Path of Blender's ``blender_ext.py`` inside the installed bpy module.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    BuildError
        When bpy is not installed in this Python.
    """
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError("Blender's extension builder comes with the bpy module, which this Python "
                         f"({sys.executable}) lacks; run ./dev build")
    for root in spec.submodule_search_locations:
        found = sorted(Path(root).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if found:
            return found[-1]
    raise BuildError("bpy is installed but bl_pkg/cli/blender_ext.py is missing from it")


def _load_blender_ext(script):
    # Imported for its wheel-platform matching and path patterns, so the
    # staging below selects exactly what Blender's builder would.
    spec = importlib.util.spec_from_file_location("_video_sprites_blender_ext", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _read_manifest(repo):
    path = repo / MANIFEST
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise BuildError(f"{path} not found") from None
    except tomllib.TOMLDecodeError as err:
        raise BuildError(f"{path}: {err}") from None


def _toml_value(value):
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise BuildError(f"{MANIFEST}: values of type {type(value).__name__} are not supported by the staging writer")


def _toml_dumps(manifest):
    """TOML text of a manifest made of strings, lists of strings and one level of tables."""
    top = [f"{k} = {_toml_value(v)}" for k, v in manifest.items() if not isinstance(v, dict)]
    tables = []
    for name, table in manifest.items():
        if isinstance(table, dict):
            tables.append(f"\n[{name}]")
            tables.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
    return "\n".join(top + tables) + "\n"


def _requirement(wheel_name):
    # PEP 427: {distribution}-{version}(-{build})?-{python}-{abi}-{platform}.whl
    dist, version = wheel_name.split("-")[:2]
    return f"{dist}=={version}"


def _download(platform, names, wheel_dir, log):
    """Download the wheels ``names`` for ``platform`` into ``wheel_dir``."""
    missing = [n for n in names if not (wheel_dir / n).is_file()]
    if not missing:
        return
    log(f"fetching {len(missing)} wheel(s) for {platform} ...")
    wheel_dir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:",
           "--disable-pip-version-check", "--progress-bar", "off",
           "--python-version", PYTHON_VERSION]
    for tag in PIP_PLATFORM_TAGS[platform]:
        cmd += ["--platform", tag]
    cmd += [_requirement(n) for n in missing]
    # Download next to the cache and move in afterwards, so an interrupted
    # download never leaves a truncated wheel that later builds would trust.
    with tempfile.TemporaryDirectory(prefix=".download-", dir=wheel_dir) as tmp:
        proc = subprocess.run(cmd + ["--dest", tmp], capture_output=True, text=True)
        if proc.returncode != 0:
            lines = [ln.strip() for ln in (proc.stdout + "\n" + proc.stderr).splitlines() if ln.strip()]
            errors = [ln for ln in lines if ln.startswith("ERROR:")] or lines or [f"exit status {proc.returncode}"]
            reason = errors[-1].removeprefix("ERROR:").strip()
            raise BuildError(f"pip could not download {' '.join(_requirement(n) for n in missing)} for "
                             f"{platform} ({reason}); check the network, or put the wheels in {wheel_dir}")
        for name in missing:
            got = Path(tmp) / name
            if not got.is_file():
                fetched = ", ".join(sorted(p.name for p in Path(tmp).glob("*.whl"))) or "nothing"
                raise BuildError(f"{MANIFEST} names {name} for {platform} but pip fetched {fetched}; "
                                 "update the manifest's wheels list")
            os.replace(got, wheel_dir / name)


def _plan(platforms, repo):
    """Read and check the manifest: ``(manifest, platforms, ext, wheels)``.

    ``wheels`` maps each chosen platform to the manifest's ``./wheels/...``
    entries Blender's builder would bundle for it.
    """
    manifest = _read_manifest(repo)
    declared = list(manifest.get("platforms") or ())
    if not declared:
        raise BuildError(f"{repo / MANIFEST} declares no platforms")
    platforms = list(dict.fromkeys(platforms or declared))
    for p in platforms:
        if p not in declared:
            raise BuildError(f"platform {p!r} is not declared in {MANIFEST} (declared: {', '.join(declared)})")
        if p not in PIP_PLATFORM_TAGS:
            raise BuildError(f"no pip platform tags known for {p!r}; add it to PIP_PLATFORM_TAGS")
    ext = _load_blender_ext(blender_ext_script())
    listed = list(manifest.get("wheels") or ())
    for w in listed:
        if os.path.dirname(w) != f"./{WHEEL_FOLDER}":
            raise BuildError(f"{MANIFEST}: wheel {w!r} must be listed as ./{WHEEL_FOLDER}/<file>.whl")
    wheels = {p: list(ext.paths_filter_wheels_by_platform(listed, p)) for p in platforms}
    return manifest, platforms, ext, wheels


def _paths(repo, wheel_dir):
    repo = Path(repo).resolve()
    return repo, Path(wheel_dir if wheel_dir is not None else repo / WHEEL_FOLDER).resolve()


def missing_wheels(platforms=None, repo=REPO, wheel_dir=None):
    """The wheel files the manifest lists for ``platforms`` that the cache lacks.

    Parameters
    ----------
    platforms : sequence of str, optional
        Blender platform names; all those the manifest declares by default.
    repo : path-like, optional
        The add-on source folder (holding ``blender_manifest.toml``).
    wheel_dir : path-like, optional
        The wheel cache; ``<repo>/wheels`` by default.

    Returns
    -------
    list of str
        File names, in manifest order; empty when the cache is complete.
    """
    repo, wheel_dir = _paths(repo, wheel_dir)
    _, _, _, wheels = _plan(platforms, repo)
    names = dict.fromkeys(os.path.basename(w) for ws in wheels.values() for w in ws)
    return [n for n in names if not (wheel_dir / n).is_file()]


def fetch_wheels(platforms=None, repo=REPO, wheel_dir=None, log=print):
    """Download the wheels the manifest lists for ``platforms`` into the cache (missing ones only).

    The only step of the build that uses the network.

    Parameters
    ----------
    platforms : sequence of str, optional
        Blender platform names; all those the manifest declares by default.
    repo : path-like, optional
        The add-on source folder (holding ``blender_manifest.toml``).
    wheel_dir : path-like, optional
        The wheel cache; ``<repo>/wheels`` by default. Created if missing.
    log : callable, optional
        Receives one-line status messages.

    Returns
    -------
    list of pathlib.Path
        Every wheel of those platforms, now in the cache.

    Raises
    ------
    BuildError
        Unknown platform, or pip failed or fetched other files than listed.
    """
    repo, wheel_dir = _paths(repo, wheel_dir)
    _, platforms, _, wheels = _plan(platforms, repo)
    for p in platforms:
        _download(p, [os.path.basename(w) for w in wheels[p]], wheel_dir, log)
    names = dict.fromkeys(os.path.basename(w) for p in platforms for w in wheels[p])
    return [wheel_dir / n for n in names]


def _place(src, dst):
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)  # the builder only reads; a hard link saves copying ~100 MB of wheels
    except OSError:
        shutil.copy2(src, dst)


def _run_blender_ext(script, args):
    proc = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
    lines = [ln.strip() for ln in (proc.stdout + "\n" + proc.stderr).splitlines() if ln.strip()]
    return proc.returncode, lines


def build(platforms=None, output_dir=None, repo=REPO, wheel_dir=None, log=print):
    """Build, then validate, one extension zip per platform, from the wheel cache (no network).

    Parameters
    ----------
    platforms : sequence of str, optional
        Blender platform names (``"linux-x64"`` ...); all those the manifest
        declares by default.
    output_dir : path-like, optional
        Where the zips go; ``<repo>/dist`` by default. Created if missing.
    repo : path-like, optional
        The add-on source folder (holding ``blender_manifest.toml``).
    wheel_dir : path-like, optional
        The wheel cache; ``<repo>/wheels`` by default. It must hold every
        wheel of ``platforms`` (``fetch_wheels`` fills it).
    log : callable, optional
        Receives one-line status messages.

    Returns
    -------
    list of pathlib.Path
        The zips, in the order of ``platforms``.

    Raises
    ------
    BuildError
        Unknown platform, wheels missing from the cache (the message names
        them and the command that fetches them), or Blender's builder or
        validator rejected the package. Zips already in ``output_dir`` stay as they were
        for the platforms that were not rebuilt.
    """
    repo, wheel_dir = _paths(repo, wheel_dir)
    output_dir = Path(output_dir if output_dir is not None else repo / "dist").resolve()
    manifest, platforms, ext, wheels = _plan(platforms, repo)
    script = blender_ext_script()
    chosen = list(dict.fromkeys(w for p in platforms for w in wheels[p]))
    missing = [os.path.basename(w) for w in chosen if not (wheel_dir / os.path.basename(w)).is_file()]
    if missing:
        raise BuildError(f"{wheel_dir} lacks {len(missing)} wheel(s) for {', '.join(platforms)} "
                         f"({', '.join(missing)}); fetch them first: {FETCH_COMMAND}")
    log(f"building {', '.join(platforms)} ...")

    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".stage-", dir=output_dir) as tmp:
        stage = Path(tmp) / manifest["id"]
        stage.mkdir()
        patterns = (manifest.get("build") or {}).get("paths_exclude_pattern")
        match = ext.PathPatternMatch(patterns) if patterns else None

        def keep(rel, is_dir):
            rel = rel.replace(os.sep, "/")
            if rel == MANIFEST:
                return False
            if match is None:
                return not os.path.basename(rel).startswith(".")
            return not match.test_path(rel + "/" if is_dir else rel)

        for abs_path, rel in ext.scandir_recursive(str(repo), filter_fn=keep):
            _place(Path(abs_path), stage / rel)
        for w in chosen:
            _place(wheel_dir / os.path.basename(w), stage / w)
        staged = dict(manifest, platforms=platforms, wheels=chosen)
        (stage / MANIFEST).write_text(_toml_dumps(staged), encoding="utf-8")

        rc, lines = _run_blender_ext(script, ["build", "--source-dir", str(stage),
                                              "--output-dir", str(output_dir), "--split-platforms"])
        if rc != 0:
            errors = [ln for ln in lines if "error" in ln.lower()] or lines or [f"exit status {rc}"]
            raise BuildError("Blender's extension builder failed: " + errors[-1])

    zips = []
    for p in platforms:
        path = output_dir / f"{manifest['id']}-{manifest['version']}-{p.replace('-', '_')}.zip"
        if not path.is_file():
            raise BuildError(f"Blender's builder reported success but {path} is missing")
        rc, lines = _run_blender_ext(script, ["validate", str(path)])
        if rc != 0:
            raise BuildError(f"{path.name} failed Blender's validation: " + (lines[-1] if lines else f"exit {rc}"))
        zips.append(path)
    return zips


def main(argv=None):
    """Command line of ``./dev build``; returns the exit status."""
    parser = argparse.ArgumentParser(prog="./dev build", description="Build the installable extension zip(s).")
    parser.add_argument("--platform", action="append", dest="platforms", metavar="PLATFORM",
                        help="Blender platform to build (repeatable): "
                             + ", ".join(PIP_PLATFORM_TAGS) + "; default: all in the manifest")
    parser.add_argument("--output-dir", type=Path, default=None, help="where the zips go (default: dist/)")
    parser.add_argument("--fetch-wheels", action="store_true",
                        help="only download the missing wheels of the chosen platforms into wheels/, "
                             "build nothing (the one step that needs the network)")
    args = parser.parse_args(argv)
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    try:
        fetched = fetch_wheels(platforms=args.platforms, log=log)
        if args.fetch_wheels:
            for w in fetched:
                print(w)
            return 0
        zips = build(platforms=args.platforms, output_dir=args.output_dir, log=log)
    except BuildError as err:
        print(f"build_extension: error: {err}", file=sys.stderr)
        return 1
    for z in zips:
        print(f"{z}  {z.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
