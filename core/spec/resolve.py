"""From a spec dict and library paths to a parsed spec with its libraries open.

Actors name their library by index into the given libraries or by path
(relative to the spec's folder). :func:`resolve_spec` opens each library once,
numbers them, and parses the spec against their frame rate and tags: what the
``solve`` command and Blender's *Solve* both need before
:func:`core.search.solve.solve_animation`.
"""

import os
from dataclasses import dataclass

from ..errors import SpecError, VideoSpritesError
from ..io.library import load_library
from .parse import library_refs, parse_spec

__all__ = ["ResolvedSpec", "resolve_spec"]


@dataclass(frozen=True)
class ResolvedSpec:
    """A parsed spec and the libraries its actors' ``library`` indices refer to.

    Attributes
    ----------
    spec : core.spec.types.AnimationSpec
    libraries : list of core.io.library.Library
    paths : list of str
        Absolute folder of each library, in the same order (the solution names
        libraries by these).
    """

    spec: object
    libraries: list
    paths: list


def resolve_spec(data, libraries=(), base_dir=None, seed=None, cache=None):
    """Open the libraries a spec uses and parse it against them.

    Parameters
    ----------
    data : dict
        The spec JSON object (not modified). An actor's ``"library"`` is an
        index into ``libraries`` (default 0) or a path.
    libraries : sequence of str or os.PathLike
        Library folders, the targets of the indices. Libraries named by path
        in the spec follow them, in the order actors first name them.
    base_dir : str, optional
        Folder that library paths in the spec are relative to (the spec's
        folder); default the working directory.
    seed : int, optional
        Overrides the spec's ``seed``.
    cache : dict, optional
        Absolute library path -> already open :class:`core.io.library.Library`,
        used instead of opening the folder again (Blender keeps its libraries
        open). Not modified.

    Returns
    -------
    ResolvedSpec

    Raises
    ------
    SpecError
        For a bad spec, or an index past the given libraries (naming the actor).
    VideoSpritesError
        For a library that cannot be opened, naming the first actor using it.
    """
    if not isinstance(data, dict):
        raise SpecError("spec: the top level must be an object")
    refs = library_refs(data, base_dir)
    given = [os.path.abspath(os.fspath(p)) for p in libraries]
    paths = list(given)
    actors = [dict(a) for a in data["actors"]]
    for i, ref in enumerate(refs):
        if isinstance(ref, str):
            if ref not in paths:
                paths.append(ref)
            actors[i]["library"] = paths.index(ref)
        elif not 0 <= ref < len(given):
            name = actors[i].get("name", f"#{i}")
            raise SpecError(f"actor {name!r}: names library {ref}, but {len(given)} "
                            f"librar{'y was' if len(given) == 1 else 'ies were'} given",
                            actor=name if isinstance(name, str) else None)
    # Keys as resolve_spec spells paths, so that '/a/b/' finds '/a/b'.
    known = {os.path.abspath(os.fspath(k)): v for k, v in (cache or {}).items()}
    opened = {}
    libs = []
    for k, p in enumerate(paths):
        if p not in opened:
            if p in known:
                opened[p] = known[p]
            else:
                try:
                    opened[p] = load_library(p)
                except VideoSpritesError as err:
                    users = [a.get("name") for a in actors if paths[a.get("library", 0)] == p]
                    if not users:
                        raise
                    raise VideoSpritesError(f"actor {users[0]!r}: {err}", path=p, actor=users[0]) from None
        libs.append(opened[p])
    fps = libs[0].fps if libs else None
    spec = parse_spec(dict(data, actors=actors), fps=fps, library_count=len(libs),
                      library_tags=[set(lib.tags) for lib in libs], seed=seed)
    return ResolvedSpec(spec, libs, paths)
