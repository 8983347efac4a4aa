"""A bpy-free runner for long work in a worker thread, with typed messages.

The work is a plain function ``work(progress, cancel, improve) -> value``
(:mod:`core.progress` conventions for the first two; ``improve(value)`` hands
out an intermediate result, such as a better solution so far). A front end
starts a :class:`Job` and polls it from its own thread (Blender's timer, a
terminal loop): :meth:`Job.poll` drains what happened since the last poll as
typed messages. Only the latest :class:`Progress` and the latest
:class:`Improved` are kept between polls, so a slow poller never falls behind
and never sees stale values; the final :class:`Done`, :class:`Failed` or
:class:`Cancelled` comes once, after them, when the work has ended.

Errors are sorted for the person reading them: a
:class:`~core.errors.VideoSpritesError` is their input's fault (its message as
is), anything else is a bug (``internal``, with the traceback).
"""

import threading
import traceback
from dataclasses import dataclass
from typing import Any

from .errors import Cancelled as CancelledError
from .errors import VideoSpritesError

__all__ = ["Progress", "Improved", "Done", "Failed", "Cancelled", "Job"]


@dataclass(frozen=True)
class Progress:
    """The work's latest ``progress(fraction, message)`` call; ``fraction`` in [0, 1]."""

    fraction: float
    message: str = ""


@dataclass(frozen=True)
class Improved:
    """The work's latest ``improve(value)`` call."""

    value: Any


@dataclass(frozen=True)
class Done:
    """The work returned ``value``."""

    value: Any


@dataclass(frozen=True)
class Failed:
    """The work raised. ``internal`` is true for a bug (the message then holds the traceback)."""

    message: str
    internal: bool = False


@dataclass(frozen=True)
class Cancelled:
    """The work stopped because :meth:`Job.cancel` was called (it raised ``core.errors.Cancelled``)."""


class Job:
    """Run ``work(progress, cancel, improve)`` in a daemon thread; poll for what happened.

    Parameters
    ----------
    work : callable
        ``work(progress, cancel, improve) -> value``. It must not touch
        anything the polling thread uses (for Blender: no bpy).
    name : str
        Thread name, for debuggers and logs.

    Examples
    --------
    >>> job = Job(lambda progress, cancel, improve: 42)
    >>> job.start()
    >>> job.join()
    True
    >>> job.poll()
    [Done(value=42)]
    >>> job.poll()
    []
    """

    def __init__(self, work, name="job"):
        if not callable(work):
            raise TypeError(f"work must be callable, not {type(work).__name__}")
        self.work = work
        self.name = str(name)
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._ended = threading.Event()
        self._progress = None
        self._improved = None
        self._final = None
        self._final_sent = False
        self._thread = None

    # -- the work's side (worker thread) -----------------------------------
    def _on_progress(self, fraction, message=""):
        msg = Progress(min(max(float(fraction), 0.0), 1.0), str(message))
        with self._lock:
            self._progress = msg

    def _on_improve(self, value):
        with self._lock:
            self._improved = Improved(value)

    def _run(self):
        try:
            final = Done(self.work(self._on_progress, self._cancel.is_set, self._on_improve))
        except CancelledError:
            final = Cancelled()
        except VideoSpritesError as err:
            final = Failed(str(err), False)
        except BaseException as err:  # a bug: the front end stays alive and shows it
            final = Failed(f"internal error: {type(err).__name__}: {err}\n{traceback.format_exc()}", True)
        with self._lock:
            self._final = final
        self._ended.set()

    # -- the front end's side ------------------------------------------------
    def start(self):
        """Start the work in its thread (once).

        Raises
        ------
        RuntimeError
            When the job was started before.
        """
        if self._thread is not None:
            raise RuntimeError(f"job {self.name!r} was already started")
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def cancel(self):
        """Ask the work to stop: its ``cancel()`` returns true from now on."""
        self._cancel.set()

    @property
    def cancelled(self):
        """Whether :meth:`cancel` was called."""
        return self._cancel.is_set()

    @property
    def running(self):
        """True from :meth:`start` until the work has returned or raised."""
        return self._thread is not None and not self._ended.is_set()

    def join(self, timeout=None):
        """Wait for the work to end, at most ``timeout`` seconds; returns whether it ended."""
        if self._thread is None:
            return False
        return self._ended.wait(timeout)

    def poll(self):
        """What happened since the last poll, oldest kind first.

        Returns
        -------
        list
            At most one :class:`Progress` (the latest), then at most one
            :class:`Improved` (the latest), then, once the work has ended and
            only on the first poll after it, its :class:`Done`,
            :class:`Failed` or :class:`Cancelled`. Empty when nothing new.
        """
        with self._lock:
            out = [m for m in (self._progress, self._improved) if m is not None]
            self._progress = self._improved = None
            if self._final is not None and not self._final_sent:
                out.append(self._final)
                self._final_sent = True
        return out
