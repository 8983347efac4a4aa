"""Transitions on disk: a sparse cost matrix inside the library folder.

Layout (format version :data:`TRANSITIONS_VERSION`)::

    LIBRARY/transitions/
      transitions.json     format, version, count, nnz, the classifier weights and
                           thresholds that made it, statistics
      cost_data.npy        (nnz,)   float32  C[i, j], the cost of playing j right after i
      cost_indices.npy     (nnz,)   int32    column j of each entry
      cost_indptr.npy      (N + 1,) int64    CSR row pointers

Natural successors (``library.successor``) are stored as explicit zero-cost
entries: SciPy's ``csgraph`` treats explicit zeros of a sparse matrix as edges,
so nothing here may call ``eliminate_zeros()``. Memory grows like ``N * k``.
"""

import json
import os

import numpy as np
import scipy.sparse as sp

from ..errors import VideoSpritesError
from .atomic import atomic_directory
from .json_files import read_json
from .library import transitions_dir

__all__ = ["TRANSITIONS_FORMAT", "TRANSITIONS_VERSION", "save_transitions", "load_transitions",
           "has_transitions"]

TRANSITIONS_FORMAT = "video-sprites-transitions"
TRANSITIONS_VERSION = 1


def save_transitions(library_path, costs, info):
    """Write ``costs`` (N x N CSR) and ``info`` (JSON-able dict) atomically.

    An existing ``transitions/`` folder is replaced only once the new one is
    complete.

    Parameters
    ----------
    library_path : str
        Library directory.
    costs : scipy.sparse.csr_matrix or csr_array
        Transition costs, square, non-negative, with explicit zeros kept.
    info : dict
        Classifier weights, thresholds and statistics to record.
    """
    costs = sp.csr_matrix(costs)
    n = costs.shape[0]
    if costs.shape != (n, n):
        raise ValueError(f"transition matrix must be square, got {costs.shape}")
    if costs.nnz and (not np.all(np.isfinite(costs.data)) or costs.data.min() < 0):
        raise ValueError("transition costs must be finite and non-negative")
    costs.sort_indices()
    meta = dict(info)
    meta.update(format=TRANSITIONS_FORMAT, version=TRANSITIONS_VERSION, count=int(n), nnz=int(costs.nnz))
    with atomic_directory(transitions_dir(library_path), overwrite=True) as tmp:
        np.save(os.path.join(tmp, "cost_data.npy"), costs.data.astype(np.float32), allow_pickle=False)
        np.save(os.path.join(tmp, "cost_indices.npy"), costs.indices.astype(np.int32), allow_pickle=False)
        np.save(os.path.join(tmp, "cost_indptr.npy"), costs.indptr.astype(np.int64), allow_pickle=False)
        with open(os.path.join(tmp, "transitions.json"), "w", encoding="utf-8") as fh:
            json.dump(meta, fh, indent=2)


def has_transitions(library):
    """True when the library folder holds a transitions folder with its JSON."""
    return os.path.isfile(os.path.join(library.transitions_dir, "transitions.json"))


def load_transitions(library):
    """Read the transition costs of ``library``.

    Parameters
    ----------
    library : core.io.library.Library

    Returns
    -------
    costs : scipy.sparse.csr_matrix
        ``(N, N)`` float32 with explicit zero entries for natural successors.
    info : dict
        The contents of ``transitions.json``.

    Raises
    ------
    VideoSpritesError
        When the library has no transitions, they are of another version, or
        they do not match the library's sprite count.
    """
    folder = library.transitions_dir
    jpath = os.path.join(folder, "transitions.json")
    if not os.path.isfile(jpath):
        raise VideoSpritesError(f"sprite library {library.path} has no transitions yet; "
                                "run 'transitions' on it (Find Transitions in Blender) first")
    info = read_json(jpath, "transitions record")
    try:
        data = np.load(os.path.join(folder, "cost_data.npy"), allow_pickle=False)
        indices = np.load(os.path.join(folder, "cost_indices.npy"), allow_pickle=False)
        indptr = np.load(os.path.join(folder, "cost_indptr.npy"), allow_pickle=False)
    except (OSError, ValueError) as err:
        raise VideoSpritesError(f"transitions of {library.path} are unreadable: {err}") from None
    if info.get("format") != TRANSITIONS_FORMAT or info.get("version") != TRANSITIONS_VERSION:
        raise VideoSpritesError(f"transitions of {library.path} are of another format or version "
                                f"({info.get('format')} {info.get('version')}); find transitions again")
    n = len(library)
    if info.get("count") != n or len(indptr) != n + 1 or len(data) != len(indices) or indptr[-1] != len(data):
        raise VideoSpritesError(f"transitions of {library.path} do not match its {n} sprites; "
                                "find transitions again")
    if len(indices) and (indices.min() < 0 or indices.max() >= n):
        raise VideoSpritesError(f"transitions of {library.path} point outside the library")
    return sp.csr_matrix((data, indices, indptr), shape=(n, n)), info
