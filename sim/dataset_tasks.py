"""One scene per task, and the two ways of running the tasks for :mod:`sim.dataset`: a local
pool of spawned processes and a Ray cluster.

:func:`render_task` is the task: a top-level function (so that both pickle it by name) that
drops and renders one scene with a given number of drjit threads and returns its files as
bytes; it writes nothing. :class:`PoolRunner` and :class:`RayRunner` run a list of tasks and
yield each :class:`RenderedScene` as it completes; the driver (:func:`sim.dataset.build_dataset`)
writes them.

Pool workers are spawned, never forked: the driver has Mitsuba and drjit (and maybe OpenCV's
thread pool) initialised, and neither survives a fork. Each worker ends with its driver, even
one killed by SIGKILL (``PR_SET_PDEATHSIG``), and leaves Ctrl-C to it.
"""

import contextlib
import dataclasses
import logging
import multiprocessing
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from scenes.errors import InputError, MissingDependencyError
from scenes.recipe import SceneRecipe
from sim.rig import Quality

RAY_INSTALL = "pip install 'binpick[ray]'"


def cores():
    """``int``: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def thread_share(workers, cpus):
    """``int``: drjit threads per worker when ``workers`` share ``cpus`` cores: ``max(1, cpus // workers)``."""
    return max(1, int(cpus) // max(1, int(workers)))


@dataclass(frozen=True)
class SceneTask:
    """What a worker needs to render one scene: its index, its recipe (already with its
    seed), the quality and the drjit threads to use."""

    index: int
    recipe: SceneRecipe
    quality: Quality
    threads: int


@dataclass(frozen=True, eq=False)
class RenderedScene:
    """A worker's answer.

    Attributes
    ----------
    index, seed : int
    files : dict of str -> bytes
        The scene folder's files, ``scene.json`` last (:func:`sim.scene_folder.scene_files`).
    seconds : float
        Wall-clock seconds in the worker (parts, drop, images, ground truth, encoding).
    cpu_seconds : float
        CPU seconds of the worker process meanwhile, all its threads.
    threads : int
        ``drjit.thread_count()`` while it rendered.
    """

    index: int
    seed: int
    files: dict
    seconds: float
    cpu_seconds: float
    threads: int


_PARTS = {}  # per worker process: (part, units, density) -> Part, loaded once for all its scenes


def render_task(task):
    """Render scene ``task.index`` and return it as :class:`RenderedScene` (nothing is written).

    Sets drjit's (and OpenCV's) thread count of the calling process to ``task.threads``.
    """
    from scenes.library import load_part
    from sim.scene_folder import render_scene, scene_files

    t0, c0 = time.perf_counter(), time.process_time()
    threads = use_threads(task.threads)
    parts = {}
    for pc in task.recipe.parts:
        key = (pc.part, pc.units, pc.density)
        if key not in _PARTS:
            _PARTS[key] = load_part(pc.part, units=pc.units, density=pc.density)
        parts[pc.part] = _PARTS[key]
    scene = render_scene(task.recipe, task.quality, parts=parts)
    files = scene_files(scene)
    return RenderedScene(task.index, task.recipe.seed, files, time.perf_counter() - t0, time.process_time() - c0,
                         threads)


def use_threads(threads):
    """Choose Mitsuba's variant (:func:`sim.backend.mitsuba`), then give drjit's thread pool (which
    Mitsuba's LLVM backend renders on) and OpenCV ``threads`` threads. Returns
    ``drjit.thread_count()``."""
    from sim.backend import mitsuba

    mitsuba()  # before drjit is imported: it chooses the LLVM library
    import cv2
    import drjit

    drjit.set_thread_count(int(threads))
    cv2.setNumThreads(int(threads))
    return int(drjit.thread_count())


def import_ray():
    """The ``ray`` module, or a one-line :class:`MissingDependencyError` with the install command."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(f"--ray needs Ray, which is not installed: {RAY_INSTALL}") from None
    return ray


class _Runner:
    """What both runners are: started with a list of :class:`SceneTask` (their ``threads``
    replaced by the runner's share), an iterator over the :class:`RenderedScene` as they
    complete, and ``close()``, which stops what still runs. ``workers`` (tasks at a time) and
    ``threads`` (drjit threads per task) say how they run."""

    workers = threads = 0

    def __iter__(self):
        return self

    def close(self):
        pass


class PoolRunner(_Runner):
    """The tasks on a local pool of spawned processes."""

    def __init__(self, tasks, workers):
        self.workers = min(workers or cores(), len(tasks))
        self.threads = thread_share(self.workers, cores())
        tasks = [dataclasses.replace(t, threads=self.threads) for t in tasks]
        # spawn, never fork: this process has drjit (and maybe OpenCV's thread pool) initialised
        self.pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_worker_start, initargs=(os.getpid(),))
        self.futures = {self.pool.submit(render_task, t): t.index for t in tasks}
        self.done = as_completed(self.futures)

    def __next__(self):
        future = next(self.done)
        try:
            return future.result()
        except BrokenProcessPool:
            raise RuntimeError(f"a worker process died (killed, or out of memory) while rendering scene "
                               f"{self.futures[future]:06d}; the completed scenes are kept: run again to "
                               "resume") from None

    def close(self):
        if not all(f.done() for f in self.futures):
            # interrupted: stop the workers now, as shutdown() alone waits for the scenes they render
            # (Python 3.14's terminate_workers(); before it, the pool's private process table)
            for process in list((getattr(self.pool, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    process.kill()
        self.pool.shutdown(wait=True, cancel_futures=True)


def _worker_start(parent):
    """A pool worker's start: it ends with its driver (even a driver killed by SIGKILL), and leaves
    Ctrl-C to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    if os.getppid() != parent:  # the driver died before prctl
        os._exit(1)


class RayRunner(_Runner):
    """The tasks on a Ray cluster: ``address``, or a local instance started for the run."""

    def __init__(self, ray, address, tasks, workers):
        self.ray, self.started = ray, False
        if not ray.is_initialized():
            if address != "local":
                _check_reachable(address)
            kwargs = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING}
            try:
                if address == "local":
                    ray.init(address="local", num_cpus=cores(), **kwargs)
                else:
                    ray.init(address=address, **kwargs)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise InputError(f"--ray {address}: cannot connect ({str(exc).splitlines()[0]}); expected the "
                                 "address of a running Ray cluster (ray start --head), or local") from None
            self.started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        per_node = max([int(n["Resources"].get("CPU", 0)) for n in ray.nodes() if n.get("Alive")] or [1])
        self.workers = min(workers or cpus, len(tasks))
        self.threads = min(thread_share(self.workers, cpus), max(1, per_node))
        remote = ray.remote(num_cpus=self.threads)(render_task)
        self.pending = [remote.remote(dataclasses.replace(t, threads=self.threads)) for t in tasks]

    def __next__(self):
        if not self.pending:
            raise StopIteration
        ready, self.pending = self.ray.wait(self.pending, num_returns=1)
        return self.ray.get(ready[0])

    def close(self):
        for ref in self.pending:
            with contextlib.suppress(Exception):
                self.ray.cancel(ref, force=True)
        self.pending = []
        if self.started:
            self.ray.shutdown()


def _check_reachable(address, timeout=5.0):
    """Refuse a ``host:port`` (or ``ray://host:port``) where nothing answers: Ray itself retries
    such an address for minutes before it gives up."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return  # "auto" and other forms Ray resolves itself
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise InputError(f"--ray {address}: nothing answers at {host}:{port} ({exc.strerror or exc}); expected the "
                         "address of a running Ray cluster (ray start --head), or local") from None
