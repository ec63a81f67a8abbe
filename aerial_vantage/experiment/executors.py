"""Where batch episodes run: a local process pool, or a Dask cluster.

Both executors offer the same small, ``concurrent.futures``-style surface that the batch
runner needs — ``submit(fn, *args) -> future``, ``as_completed(futures)``, ``future.result()``
and ``close()`` — so the batch loop is written once:

* :class:`LocalExecutor` — ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn``
  start method: every worker is a fresh interpreter, so no MuJoCo or OpenGL state is ever
  inherited through ``fork``.
* :class:`DaskExecutor` — ``distributed.Client`` (the ``[cluster]`` extra), either joining an
  existing scheduler (``address``) or starting a ``LocalCluster`` of single-threaded worker
  processes.

Functions: :func:`make_executor` (by name, with clear errors), :data:`EXECUTORS`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib
import logging
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

from aerial_vantage.errors import UserError

EXECUTORS = ("local", "dask")
"""Names accepted by ``--executor``."""

CLUSTER_INSTALL = "pip install -e '.[cluster]'"
"""The install line of the Dask extra, for error messages."""

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-pool sizes pinned to 1 in local workers: one episode per core, no oversubscription."""


class Executor(Protocol):
    """What the batch runner needs from an executor."""

    workers: int
    description: str

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Any:
        """Schedule ``fn(*args)``; return a future with ``result()``."""

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        """Yield ``futures`` as they finish."""

    def cancel(self, futures: Iterable[Any]) -> None:
        """Cancel futures that have not started."""

    def restart(self) -> None:
        """Replace workers after one died and broke the pool (a no-op where the scheduler
        replaces dead workers itself)."""

    def close(self) -> None:
        """Release the workers (and a cluster started for this batch)."""


PARENT_POLL_S = 0.5
"""How often a local worker checks that the batch process that started it is alive."""
WATCH_POLL_S = 0.2
"""How often the batch process checks its workers' episodes against ``episode_timeout``."""

_EVENTS: Any = None
"""In a local worker: the queue on which :func:`announce` reports episode starts and ends."""


def _watch_parent(parent: int) -> None:
    """Exit this worker as soon as its parent is gone (killed, crashed): no orphan keeps
    running episodes that nobody collects."""
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:
            os._exit(1)


def _preload(modules: tuple[str, ...], parent: int | None = None, events: Any = None) -> None:
    """Worker initializer: import ``modules`` (MuJoCo, perception, ...) once at start-up;
    with ``parent``, exit when that process dies, ignore Ctrl-C (the parent stops the
    workers itself, at once) and report episodes on ``events`` (:func:`announce`).

    A module that fails to import is left for the episode itself to report: an initializer
    that raised would break the whole pool.
    """
    global _EVENTS
    if parent is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    _EVENTS = events
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001, S110 - reported by the episode that needs it
            pass


def _noop() -> None:
    """A task that only makes the pool start a worker."""


@contextlib.contextmanager
def announce(key: Any) -> Iterator[None]:
    """Around one episode in a worker: tell the batch process that ``key`` started and
    ended in this process, so that it can stop an episode that runs over its timeout (a
    no-op outside a local pool's worker)."""
    if _EVENTS is None:
        yield
        return
    _EVENTS.put(("start", os.getpid(), key))
    try:
        yield
    finally:
        _EVENTS.put(("end", os.getpid(), key))


class LocalExecutor:
    """A process pool on this machine (``spawn`` start method).

    Parameters
    ----------
    workers : int
        Number of worker processes (>= 1).
    preload : tuple of str
        Modules each worker imports as soon as it starts. The workers are started at once,
        so their imports overlap with the parent's own checks instead of delaying the first
        episodes (a short batch otherwise spends a large share of its time importing).
    episode_timeout : float, optional
        Seconds an episode may run (from its start in a worker, see :func:`announce`);
        the worker of one that runs longer is killed, its key is added to
        :attr:`timed_out` and the pool breaks (``BrokenProcessPool``), to be replaced by
        :meth:`restart`.

    Workers exit when this process dies, and ignore SIGINT: :meth:`terminate` stops them.
    """

    def __init__(
        self, workers: int, preload: tuple[str, ...] = (), episode_timeout: float | None = None
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self.description = f"local process pool, {self.workers} worker(s), spawn"
        # Children inherit the environment at spawn time; the previous values are restored
        # on close so that an in-process caller (tests) is left as it was.
        self._saved_env = {k: os.environ.get(k) for k in THREAD_VARIABLES}
        for key in THREAD_VARIABLES:
            os.environ.setdefault(key, "1")
        self.preload = tuple(preload)
        self.episode_timeout = episode_timeout
        self.timed_out: set[Any] = set()
        """Keys of the episodes whose worker was killed for running over the timeout."""
        self._context = multiprocessing.get_context("spawn")
        self._events = self._context.Queue()
        self._running: dict[int, tuple[Any, float]] = {}
        self._pool = self._new_pool()

    def _new_pool(self) -> concurrent.futures.ProcessPoolExecutor:
        self._running = {}
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=self._context,
            initializer=_preload,
            initargs=(self.preload, os.getpid(), self._events),
        )
        if self.preload:
            # Each submit with no idle worker starts one: this starts them all now.
            for _ in range(self.workers):
                pool.submit(_noop)
        return pool

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> concurrent.futures.Future:
        return self._pool.submit(fn, *args)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        """Yield ``futures`` as they finish, stopping episodes over the timeout meanwhile."""
        pending = set(futures)
        while pending:
            done, pending = concurrent.futures.wait(
                pending, timeout=WATCH_POLL_S, return_when=concurrent.futures.FIRST_COMPLETED
            )
            yield from done
            self._watch()

    def _watch(self) -> None:
        """Read the workers' start / end reports; kill a worker whose episode is over time."""
        while True:
            try:
                what, pid, key = self._events.get_nowait()
            except Exception:  # noqa: BLE001 - queue.Empty (or a queue closed on shutdown)
                break
            if what == "start":
                self._running[pid] = (key, time.monotonic())
            else:
                self._running.pop(pid, None)
        if self.episode_timeout is None:
            return
        now = time.monotonic()
        for pid, (key, started) in list(self._running.items()):
            if now - started > self.episode_timeout:
                self.timed_out.add(key)
                del self._running[pid]
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)

    def cancel(self, futures: Iterable[Any]) -> None:
        for future in futures:
            future.cancel()

    def _kill_workers(self) -> None:
        for process in list((getattr(self._pool, "_processes", None) or {}).values()):
            with contextlib.suppress(Exception):
                process.kill()

    def restart(self) -> None:
        # A broken pool may still hold a hung worker: kill them all, then wait.
        self._kill_workers()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = self._new_pool()

    def terminate(self) -> None:
        """Stop at once (Ctrl-C, an error): kill the workers, running or hung, and close."""
        self._kill_workers()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._restore_env()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._restore_env()

    def _restore_env(self) -> None:
        for key, value in self._saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class DaskExecutor:
    """A Dask ``distributed`` client: an existing cluster, or a LocalCluster of processes.

    Parameters
    ----------
    workers : int
        Worker processes of the LocalCluster started when ``address`` is None.
    address : str, optional
        Scheduler address (``tcp://host:8786``) of an existing cluster to join.
    """

    def __init__(self, workers: int, address: str | None = None) -> None:
        try:
            import distributed
        except ImportError:
            raise UserError(
                f"--executor dask needs the cluster extra (dask[distributed]): {CLUSTER_INSTALL}"
            ) from None
        self._distributed = distributed
        self._cluster = None
        if address is None:
            self._cluster = distributed.LocalCluster(
                n_workers=int(workers),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.WARNING,
            )
            self._client = distributed.Client(self._cluster)
            self.description = f"dask LocalCluster, {int(workers)} worker process(es)"
        else:
            try:
                self._client = distributed.Client(address, timeout=10)
            except (OSError, TimeoutError) as err:
                raise UserError(f"--scheduler: cannot connect to {address!r}: {err}") from None
            self.description = f"dask cluster at {address}"
        self.workers = max(1, sum(self._client.nthreads().values()))

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Any:
        # pure=False: two identical episodes are still two runs (their wall times differ).
        return self._client.submit(fn, *args, pure=False)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        return iter(self._distributed.as_completed(list(futures)))

    def cancel(self, futures: Iterable[Any]) -> None:
        self._client.cancel(list(futures))

    def restart(self) -> None:
        """Dask's nannies restart dead workers and reschedule their tasks themselves."""

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def terminate(self) -> None:
        """Stop at once: the cluster's nannies stop their workers on close."""
        self.close()


WORKER_PRELOAD = ("aerial_vantage.experiment.jobs", "aerial_vantage.experiment.episode")
"""What local batch workers import at start-up."""


def make_executor(
    name: str, workers: int, scheduler: str | None = None, episode_timeout: float | None = None
) -> Executor:
    """The executor called ``name`` (see :data:`EXECUTORS`).

    Raises
    ------
    UserError
        Unknown name, ``scheduler`` given for the local executor, ``episode_timeout`` for
        Dask, or the Dask extra missing.
    """
    if name == "local":
        if scheduler is not None:
            raise UserError("--scheduler: only used with --executor dask")
        return LocalExecutor(workers, preload=WORKER_PRELOAD, episode_timeout=episode_timeout)
    if episode_timeout is not None:
        raise UserError("--episode-timeout: only used with --executor local")
    if name == "dask":
        return DaskExecutor(workers, scheduler)
    raise UserError(f"--executor: expected one of {', '.join(EXECUTORS)}, got {name!r}")


def dask_available() -> bool:
    """True if ``distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
