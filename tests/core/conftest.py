"""Fixtures for the core tier.

motion_library_2000 : session
    The 2,000-sprite synthetic motion library with transitions
    (``motion_library.make_motion_library``, seed 3), built once for every
    module that solves on it (its shortest-path cache is shared too). Read
    only: a test that changes a library builds its own.

counting_clock : function
    The search's clock (``time`` in :mod:`core.search.solve`,
    :mod:`core.search.replacement`, :mod:`core.search.moves` and
    :mod:`core.search.beam`) replaced by one that moves a fixed step at every
    reading. A time-limited solve then stops after a fixed amount of work,
    whatever share of the CPU the test gets: the same result on a busy CI
    machine as on an idle one.
"""

import time

import pytest

import core.search.beam
import core.search.moves
import core.search.replacement
import core.search.solve
from motion_library import make_motion_library


class CountingClock:
    """``time`` with a ``monotonic()`` that advances ``step`` seconds per call."""

    def __init__(self, step):
        self.step = step
        self.now = 0.0
        self.readings = 0

    def monotonic(self):
        self.readings += 1
        self.now += self.step
        return self.now

    def __getattr__(self, name):
        return getattr(time, name)


@pytest.fixture
def counting_clock(monkeypatch):
    clock = CountingClock(0.002)
    for mod in (core.search.solve, core.search.replacement, core.search.moves, core.search.beam):
        monkeypatch.setattr(mod, "time", clock)
    return clock


@pytest.fixture(scope="session")
def motion_library_2000(tmp_path_factory):
    return make_motion_library(str(tmp_path_factory.mktemp("motion2000") / "lib"), 2000, seed=3)
