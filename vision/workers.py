"""The verification's per-hypothesis work (:func:`vision.verify.verify`) spread over the
machine's cores.

:class:`Workers` forks a pool once per scene, after the scene's
:class:`vision.depth_check.DepthCheck` is built, so that each worker holds the check (its maps and
CAD samples) without copying it; each call then sends only poses and pixel indices. A
hypothesis's answer does not depend on the others worked on with it
(:meth:`~vision.depth_check.DepthCheck.placed_many` gives each pose what it gives it alone), so
the answers do not depend on the number of workers (one worker, or a platform without
``fork``, runs the same functions in this process).
"""

import multiprocessing
import numbers
import os
from concurrent.futures import ProcessPoolExecutor

from threadpoolctl import threadpool_limits

from scenes.errors import InputError

_CHECK = None  # in a worker: the DepthCheck it inherited (set by _hold as it starts; never in the parent)


def cores():
    """``int``: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def processes(workers):
    """``int``: the number of worker processes ``workers`` asks for (None: :func:`cores`),
    checked."""
    if workers is None:
        return cores()
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise InputError(f"workers: {workers!r}; expected a whole number of processes, at least 1")
    return int(workers)


def _fit_and_check(check, job):
    T, region, coarse, anchor, also = job
    return check.fit_and_check(T, region, coarse=coarse, anchor=anchor, also=also)


def _hold(check):
    global _CHECK
    _CHECK = check
    # one BLAS thread a worker: the workers are one a core already, and BLAS's own threads on top of
    # them made two workers slower than one (DEVELOPERS)
    threadpool_limits(1, user_api="blas")


def _ready():
    return True


def _placed(job):
    Ts, region_half = job
    return _CHECK.placed_many(Ts, region_half)


def _fitted(job):
    return _fit_and_check(_CHECK, job)


class Workers:
    """``workers`` processes (default: :func:`cores`) that verify hypotheses against ``check``
    (a :class:`vision.depth_check.DepthCheck`); a context manager (the pool is closed on exit).

    A worker that dies (killed for memory) makes the next call raise
    ``concurrent.futures.process.BrokenProcessPool``; none is forked again later, when the
    parent's state may no longer be safe to fork."""

    def __init__(self, check, workers=None):
        self.check = check
        self.count = processes(workers)
        self.pool = None
        if self.count > 1 and "fork" in multiprocessing.get_all_start_methods():
            import cv2

            # OpenCV's thread pool does not survive a fork (a worker that touches it hangs): stop it
            # for the fork, so that the workers run OpenCV on their own thread, then give it back.
            # Under fork the check reaches the workers as it is, not pickled.
            threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
            try:
                self.pool = ProcessPoolExecutor(self.count, mp_context=multiprocessing.get_context("fork"),
                                                initializer=_hold, initargs=(check,))
                self.pool.submit(_ready).result()  # the first call forks every worker, now
            except BaseException:
                self.close()
                raise
            finally:
                cv2.setNumThreads(threads)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Stop the workers (again: nothing). After a worker died, the others are killed first: one
        killed while it held the pool's call queue leaves the others blocked on it for good, and
        ``shutdown(wait=True)`` then waits for ever (seen once in 4 runs of the suite under load)."""
        if self.pool is not None:
            if getattr(self.pool, "_broken", False):
                for process in list(getattr(self.pool, "_processes", {}).values()):
                    process.kill()
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def placed(self, poses, region_half):
        """``check.placed_many(poses, region_half)``, over the workers in blocks."""
        poses = list(poses)
        if self.pool is None or len(poses) < 2 * self.count:
            return self.check.placed_many(poses, region_half)
        size = -(-len(poses) // (2 * self.count))
        blocks = [(poses[k:k + size], region_half) for k in range(0, len(poses), size)]
        return [r for block in self.pool.map(_placed, blocks) for r in block]

    def fitted(self, jobs):
        """``[check.fit_and_check(T, region, coarse=, anchor=, also=) for (T, region, coarse,
        anchor, also) in jobs]``, one job per worker call."""
        jobs = list(jobs)
        if self.pool is None or len(jobs) < 2:
            return [_fit_and_check(self.check, j) for j in jobs]
        return list(self.pool.map(_fitted, jobs))
