"""
Where a study's trials run: this process, local worker processes, or a Ray cluster.

Every backend keeps at most a few trials per CPU in flight and yields rows as they
finish, so the caller stores each at once.  ``run(payloads, stop)`` polls ``stop()`` at
least every half second: once it is true nothing new starts, and the trials already
running finish and are yielded, so a stop never loses finished work.  (The caller's
Ctrl-C handler sets the flag; a KeyboardInterrupt cannot be relied on, as a C extension
waiting inside, Ray's among them, may swallow it.)

Ray.  ``address`` None starts a local Ray runtime of ``workers`` CPUs that listens on
127.0.0.1 only (Ray's single-node switch ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, set
before ray is imported; without it Ray's servers listen on every interface), with usage
statistics off and no dashboard.  ``auto`` or ``HOST:PORT`` joins an existing cluster and
ships this package's sources with the tasks (``runtime_env`` ``py_modules``); its nodes
need the Python requirements installed.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
import logging
import multiprocessing
import os
from pathlib import Path
import signal
import threading
import time
from typing import Callable, Iterator, Optional, Sequence

from asoc_ros.design.trial import run_point

LOG = logging.getLogger('asoc_ros.design')
#: Trials in flight per worker: enough to keep workers busy between polls, few enough
#: that a stop waits for little.
IN_FLIGHT_PER_WORKER = 2
#: How often a local worker checks that the study's process is alive, s.
PARENT_POLL_S = 0.5


def _failed(payload: dict, error: str) -> dict:
    return {'key': payload['key'], 'version': payload['version'], 'status': 'failed',
            'error': error, 'wall_s': float('nan')}


class Backend:
    """Runs payloads, yielding result rows as they finish (module docstring)."""

    name = 'base'
    workers = 1

    def __enter__(self) -> 'Backend':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release workers and runtimes."""

    def run(self, payloads: Sequence[dict],
            stop: Callable[[], bool] = lambda: False) -> Iterator[dict]:
        """Yield one row per payload in the order they finish, until ``stop()``."""
        raise NotImplementedError

    @property
    def running(self) -> int:
        """Trials submitted and not finished."""
        return len(getattr(self, '_running', ()))


class InlineBackend(Backend):
    """Trials one after another in this process (for debugging; Ctrl-C stops at once)."""

    name = 'inline'

    def run(self, payloads, stop=lambda: False):
        for payload in payloads:
            if stop():
                return
            yield run_point(payload)


def _worker_init(parent: int) -> None:
    # The study's process handles Ctrl-C (and lets running trials finish); a worker that
    # got the terminal's SIGINT too would die mid-trial with a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A worker outlives a killed parent (SIGKILL, the OOM killer), blocked on its queue
    # and holding the parent's stdout open; it leaves within a second of the parent.

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, name='parent-watch', daemon=True).start()


class _Scheduler(Backend):
    """Keeps ``workers * IN_FLIGHT_PER_WORKER`` trials submitted; subclasses submit/wait."""

    def __init__(self) -> None:
        self._running: dict = {}

    def _submit(self, payload: dict):
        raise NotImplementedError

    def _wait(self, handles: list, timeout: float) -> list:
        raise NotImplementedError

    def _result(self, handle, payload: dict) -> dict:
        raise NotImplementedError

    def run(self, payloads, stop=lambda: False):
        todo = list(reversed(payloads))
        limit = max(1, self.workers * IN_FLIGHT_PER_WORKER)
        while todo or self._running:
            if stop():
                todo.clear()
            while todo and len(self._running) < limit:
                payload = todo.pop()
                self._running[self._submit(payload)] = payload
            yield from self._collect(0.5)

    def _collect(self, timeout: float) -> Iterator[dict]:
        for handle in self._wait(list(self._running), timeout):
            payload = self._running.pop(handle)
            yield self._result(handle, payload)


class LocalBackend(_Scheduler):
    """
    Trials in ``workers`` processes of this machine (0: one per core).

    Workers are spawned (not forked) processes, as Ray's are: nothing of the parent's
    state leaks in.  A worker that dies (a crash in MuJoCo, the OOM killer) fails the
    trials then in flight, and a new pool takes the rest.
    """

    name = 'local'

    def __init__(self, workers: int = 0) -> None:
        super().__init__()
        self.workers = workers or os.cpu_count() or 1
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self.workers, multiprocessing.get_context('spawn'),
                                   initializer=_worker_init, initargs=(os.getpid(),))

    def _submit(self, payload):
        try:
            return self._pool.submit(run_point, payload)
        except BrokenProcessPool:
            self._pool = self._new_pool()
            return self._pool.submit(run_point, payload)

    def _wait(self, handles, timeout):
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def _result(self, future, payload):
        try:
            return future.result()
        except BrokenProcessPool as exc:
            LOG.error('a worker process died; the trials in flight are recorded as failed')
            return _failed(payload, f'worker process died ({exc})')

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayBackend(_Scheduler):
    """
    Trials as Ray tasks of one CPU each (module docstring for the runtime).

    :param address: None for a local runtime of ``workers`` CPUs, ``auto`` or
        ``HOST:PORT`` for an existing cluster.
    :param workers: CPUs of the local runtime (0: one per core).
    """

    name = 'ray'

    def __init__(self, address: Optional[str] = None, workers: int = 0) -> None:
        super().__init__()
        os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
        if address is None:
            os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
        try:
            import ray
        except ImportError:
            raise RuntimeError('the ray backend needs Ray: pip install "ray>=2.40,<3" '
                               '(run.sh installs it)') from None
        self._ray = ray
        options = {'include_dashboard': False, 'logging_level': logging.WARNING,
                   'log_to_driver': True}
        if address is None:
            ray.init(num_cpus=workers or os.cpu_count() or 1, **options)
        else:
            package = Path(__file__).resolve().parent.parent
            ray.init(address=address, runtime_env={'py_modules': [str(package)]}, **options)
        self.workers = max(1, int(ray.cluster_resources().get('CPU', 1)))
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_point)

    def _submit(self, payload):
        return self._task.remote(payload)

    def _wait(self, handles, timeout):
        done, _ = self._ray.wait(handles, num_returns=1, timeout=timeout)
        # Take every other finished one too, without waiting again.
        rest = [h for h in handles if h not in done]
        if done and rest:
            more, _ = self._ray.wait(rest, num_returns=len(rest), timeout=0)
            done += more
        return done

    def _result(self, ref, payload):
        try:
            return self._ray.get(ref)
        except Exception as exc:  # noqa: B902 - RayTaskError, WorkerCrashedError, ...
            return _failed(payload, f'{type(exc).__name__}: {str(exc).splitlines()[0]}')

    def close(self):
        for ref in list(self._running):
            self._ray.cancel(ref, force=True)
        self._running.clear()
        self._ray.shutdown()


def make_backend(name: str, workers: int = 0, address: Optional[str] = None) -> Backend:
    """
    Return the named backend (``inline``, ``local`` or ``ray``).

    :raises ValueError: for an unknown name.
    """
    if name == 'inline':
        return InlineBackend()
    if name == 'local':
        return LocalBackend(workers)
    if name == 'ray':
        start = time.monotonic()
        backend = RayBackend(address, workers)
        LOG.info('ray: %d CPUs ready in %.1f s', backend.workers, time.monotonic() - start)
        return backend
    raise ValueError(f'unknown backend {name!r}: inline, local or ray')
