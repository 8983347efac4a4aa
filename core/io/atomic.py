"""Atomic writes: files and whole directories appear complete or not at all.

Temporary names are made here rather than with :mod:`tempfile`: ``mkstemp``
and ``mkdtemp`` create owner-only files (0600) and folders (0700), and the
rename would carry that onto the library, which a render farm running as
another user then cannot read. Ours get the usual permissions from the umask,
like any file a program writes.
"""

import contextlib
import json
import os
import secrets
import shutil

from ..errors import VideoSpritesError

__all__ = ["make_temp", "probe_writable", "atomic_write_bytes", "atomic_write_json", "atomic_directory"]


_BINARY = getattr(os, "O_BINARY", 0)  # Windows: no newline translation


def make_temp(folder, prefix, suffix, directory=False):
    """Create a fresh file (returns an open fd and its path) or folder (its path) in ``folder``.

    Modes are 0666 / 0777 less the umask, as for ``open()`` and ``os.mkdir``.
    """
    for _attempt in range(100):
        path = os.path.join(folder, f"{prefix}{secrets.token_hex(4)}{suffix}")
        try:
            if directory:
                os.mkdir(path, 0o777)
                return path
            return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _BINARY, 0o666), path
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name in {folder}")


def probe_writable(folder):
    """Make and remove a hidden folder in ``folder``: proof that something can be written there.

    A real write rather than ``os.access``: root passes ``os.access`` checks
    even in a read-only or immutable folder, and a network or FUSE mount may
    refuse a write its modes allow.

    Parameters
    ----------
    folder : str or os.PathLike
        An existing folder.

    Raises
    ------
    OSError
        When nothing can be made there (``strerror`` says why); callers word
        the message for their front end.
    """
    os.rmdir(make_temp(os.fspath(folder), ".probe.", ".tmp", directory=True))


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
    fd, tmp = make_temp(folder, "." + os.path.basename(path) + ".", ".tmp")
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
    tmp = make_temp(parent, "." + os.path.basename(dest) + ".", ".partial", directory=True)
    try:
        yield tmp
        if os.path.exists(dest):
            old = make_temp(parent, "." + os.path.basename(dest) + ".", ".old", directory=True)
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
