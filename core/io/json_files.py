"""Reading the project's JSON files: one reader, one shape of error.

Every JSON file the project reads (spec, manifest, tags, transitions, path
cache, solution, camera, bake record, synth truth) goes through
:func:`read_json`, so a missing file, a file that is not JSON (or nests deeper
than the parser can follow) and a top level that is not an object are each
one message that names the file.
"""

import json
import os

from ..errors import VideoSpritesError

__all__ = ["read_json"]


def read_json(path, what, error=VideoSpritesError, missing_ok=False):
    """Read a JSON object from ``path``.

    Parameters
    ----------
    path : str or os.PathLike
    what : str
        What the file is, for messages (``"spec"``, ``"camera file"``, ...).
    error : type, optional
        The :class:`~core.errors.VideoSpritesError` subclass to raise.
    missing_ok : bool, optional
        Return None instead of raising when the file does not exist.

    Returns
    -------
    dict or None

    Raises
    ------
    VideoSpritesError
        ``"<what> <path>: no such file"``, ``"...: does not parse as JSON (...)"``
        or ``"...: the top level must be an object"``, with ``path`` set.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        if missing_ok:
            return None
        raise error(f"{what} {path}: no such file", path=path) from None
    except RecursionError:
        raise error(f"{what} {path}: does not parse as JSON (nested too deeply)", path=path) from None
    except (OSError, ValueError) as err:
        raise error(f"{what} {path}: does not parse as JSON ({err})", path=path) from None
    if not isinstance(data, dict):
        raise error(f"{what} {path}: the top level must be an object", path=path)
    return data
