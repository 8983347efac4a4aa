"""Atomic writes: files and whole directories appear complete or not at all."""

import contextlib
import json
import os
import shutil
import tempfile

from .errors import VideoSpritesError

__all__ = ["atomic_write_bytes", "atomic_write_json", "atomic_directory"]


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temp file in the same folder and a rename.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.
    data : bytes
        Content.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_json(path, obj):
    """Write ``obj`` as indented UTF-8 JSON, atomically."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode("utf-8"))


@contextlib.contextmanager
def atomic_directory(dest, overwrite=False):
    """Build a directory in a hidden sibling temp folder, then rename it into place.

    Yields the temp folder's path. If the body raises (including
    ``KeyboardInterrupt`` or :class:`~core.errors.Cancelled`), the temp folder is
    removed and ``dest`` is untouched. An existing ``dest`` is replaced only when
    ``overwrite`` is true, and only once the new one is complete.

    Parameters
    ----------
    dest : str or os.PathLike
        Final directory path.
    overwrite : bool
        Replace an existing ``dest``.
    """
    dest = os.path.abspath(os.fspath(dest))
    if os.path.exists(dest) and not overwrite:
        raise VideoSpritesError(f"{dest} already exists; pass --overwrite to replace it")
    parent = os.path.dirname(dest)
    if not os.path.isdir(parent):
        raise VideoSpritesError(f"cannot write {dest}: folder {parent} does not exist")
    tmp = tempfile.mkdtemp(prefix="." + os.path.basename(dest) + ".", suffix=".partial", dir=parent)
    try:
        yield tmp
        if os.path.exists(dest):
            old = tempfile.mkdtemp(prefix="." + os.path.basename(dest) + ".", suffix=".old", dir=parent)
            os.rmdir(old)
            os.rename(dest, old)
            try:
                os.rename(tmp, dest)
            except BaseException:
                os.rename(old, dest)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
