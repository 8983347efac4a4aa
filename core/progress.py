"""Progress reporting and cancellation for long work.

Long core functions take two optional callables: ``progress(fraction, message)``
with ``fraction`` in [0, 1], and ``cancel()`` returning true to stop. They call
:func:`check_cancel` at safe points, which raises :class:`~core.errors.Cancelled`.
Blender's modal operators pass callables that push into a queue and read a
flag; the CLI passes :class:`TextProgress`.
"""

import sys
import time

from .errors import Cancelled

__all__ = ["check_cancel", "TextProgress", "report"]


def check_cancel(cancel):
    """Raise :class:`Cancelled` when ``cancel`` is given and returns true."""
    if cancel is not None and cancel():
        raise Cancelled()


def report(progress, fraction, message=""):
    """Call ``progress`` if given, clamping ``fraction`` to [0, 1]."""
    if progress is not None:
        progress(min(max(float(fraction), 0.0), 1.0), message)


class TextProgress:
    """Print progress to a stream, at most every ``interval`` seconds.

    On a terminal the line is redrawn in place; otherwise (logs, CI) a new line
    is written each time at least 10% has passed.
    """

    def __init__(self, stream=None, interval=0.5):
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self._last_t = 0.0
        self._last_f = -1.0
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def __call__(self, fraction, message=""):
        now = time.monotonic()
        done = fraction >= 1.0
        if self._tty:
            if done or now - self._last_t >= self.interval:
                self.stream.write(f"\r{fraction * 100:5.1f}% {message[:70]:<70}" + ("\n" if done else ""))
                self.stream.flush()
                self._last_t = now
        elif done or fraction - self._last_f >= 0.1:
            self.stream.write(f"{fraction * 100:5.1f}% {message}\n")
            self.stream.flush()
            self._last_f = fraction
