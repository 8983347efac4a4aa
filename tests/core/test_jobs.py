"""core.jobs: the worker-thread runner behind Blender's background operators.

Every test steps the worker with ``threading.Event`` handshakes, so what a
poll sees is fixed and nothing depends on timing.
"""

import threading

import pytest

from core import errors
from core.jobs import Cancelled, Done, Failed, Improved, Job, Progress

WAIT = 10.0  # seconds; only reached when something is broken


class Steps:
    """Lets the test say "go" to the worker and the worker say "reached" back, step by step."""

    def __init__(self, n):
        self.go = [threading.Event() for _ in range(n)]
        self.reached = [threading.Event() for _ in range(n)]

    def worker_at(self, k):
        self.reached[k].set()
        assert self.go[k].wait(WAIT), f"test never released step {k}"

    def step(self, k):
        """Wait until the worker is parked at step ``k`` (it has done everything before it)."""
        assert self.reached[k].wait(WAIT), f"worker never reached step {k}"

    def release(self, k):
        self.go[k].set()


def finished(job):
    assert job.join(WAIT), "the work did not end"
    return job.poll()


def test_progress_only_the_latest_between_polls():
    steps = Steps(2)

    def work(progress, cancel, improve):
        progress(0.1, "a")
        progress(0.4, "b")
        steps.worker_at(0)
        progress(0.7, "c")
        progress(1.5, "over")  # clamped
        steps.worker_at(1)
        return "ok"

    job = Job(work)
    job.start()
    steps.step(0)
    assert job.running
    assert job.poll() == [Progress(0.4, "b")]
    assert job.poll() == []
    steps.release(0)
    steps.step(1)
    assert job.poll() == [Progress(1.0, "over")]
    steps.release(1)
    assert finished(job) == [Done("ok")]
    assert not job.running


def test_improvements_only_the_latest_kept_and_before_done():
    steps = Steps(1)

    def work(progress, cancel, improve):
        for k in range(5):
            improve({"cost": 10 - k})
        steps.worker_at(0)
        improve({"cost": 1})
        progress(0.9, "almost")
        improve({"cost": 0.5})
        return "best"

    job = Job(work)
    job.start()
    steps.step(0)
    assert job.poll() == [Improved({"cost": 6})]
    steps.release(0)
    # the last improvement is not lost when the work ends before the next poll
    assert finished(job) == [Progress(0.9, "almost"), Improved({"cost": 0.5}), Done("best")]


def test_cancel_reaches_the_work_and_ends_cancelled():
    steps = Steps(1)
    seen = []

    def work(progress, cancel, improve):
        seen.append(cancel())
        steps.worker_at(0)
        seen.append(cancel())
        if cancel():
            raise errors.Cancelled()
        return "not cancelled"

    job = Job(work)
    job.start()
    steps.step(0)
    assert not job.cancelled
    job.cancel()
    assert job.cancelled
    steps.release(0)
    assert finished(job) == [Cancelled()]
    assert seen == [False, True]


def test_user_error_is_failed_not_internal():
    def work(progress, cancel, improve):
        progress(0.5, "reading")
        raise errors.VideoSpritesError("clip.mp4: cannot be decoded", path="clip.mp4")

    job = Job(work)
    job.start()
    assert finished(job) == [Progress(0.5, "reading"), Failed("clip.mp4: cannot be decoded", False)]


def test_a_bug_is_internal_with_the_traceback():
    def broken_helper():
        return {}["missing key"]

    def work(progress, cancel, improve):
        return broken_helper()

    job = Job(work, name="buggy")
    job.start()
    (msg,) = finished(job)
    assert isinstance(msg, Failed) and msg.internal
    assert msg.message.startswith("internal error: KeyError")
    assert "Traceback (most recent call last)" in msg.message
    assert "broken_helper" in msg.message  # the frame where it broke


def test_poll_after_the_end_returns_nothing_more():
    job = Job(lambda progress, cancel, improve: 7)
    job.start()
    assert finished(job) == [Done(7)]
    assert job.poll() == []
    assert job.poll() == []
    assert job.join(0) is True and not job.running
    with pytest.raises(RuntimeError, match="already started"):
        job.start()


def test_message_order_is_the_same_every_run():
    def run_once():
        steps = Steps(3)

        def work(progress, cancel, improve):
            improve("first")
            progress(0.2, "p1")
            steps.worker_at(0)
            progress(0.5, "p2")
            steps.worker_at(1)
            improve("second")
            steps.worker_at(2)
            progress(0.8, "p3")
            improve("third")
            return "end"

        job = Job(work)
        job.start()
        polls = []
        for k in range(3):
            steps.step(k)
            polls.append(job.poll())
            steps.release(k)
        polls.append(finished(job))
        return polls

    expected = [[Progress(0.2, "p1"), Improved("first")], [Progress(0.5, "p2")], [Improved("second")],
                [Progress(0.8, "p3"), Improved("third"), Done("end")]]
    for _ in range(5):
        assert run_once() == expected


def test_not_started_and_bad_work():
    job = Job(lambda progress, cancel, improve: None)
    assert not job.running and job.join(0) is False and job.poll() == []
    with pytest.raises(TypeError, match="callable"):
        Job("not a function")


def test_messages_are_frozen():
    msg = Progress(0.5, "x")
    with pytest.raises(AttributeError):
        msg.fraction = 1.0
