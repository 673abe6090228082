"""Where many simulations run: executors, each a small object (no ``**kwargs``).

An executor maps a module-level function over picklable tasks and yields the
results *as they complete* (callers that need input order sort by the index
they put in each task).  ``SerialExecutor`` runs in this process,
``ProcessExecutor`` on local worker processes (all cores by default).  Each
worker process loads the compiled engine once (numba's on-disk cache), not once
per simulation.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

from wobblingmass.errors import ClusterError, UsageError


class Executor(Protocol):
    """Runs ``fn(task)`` for every task; yields results in completion order."""

    @property
    def workers(self) -> int: ...

    def map_unordered(self, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]: ...


@dataclass(frozen=True)
class SerialExecutor:
    """Everything in the calling process, one task after another."""

    @property
    def workers(self) -> int:
        return 1

    def map_unordered(self, fn, tasks):
        for task in tasks:
            yield fn(task)


#: Linux prctl option: the signal a process gets when its parent thread dies
_PR_SET_PDEATHSIG = 1
#: how often (s) a worker checks that its parent is still alive (the fallback
#: where PR_SET_PDEATHSIG is not available)
WATCHDOG_INTERVAL = 1.0


def _die_with_parent(parent_pid: int, pdeathsig: bool) -> None:
    """Make this worker process end when the process that started it ends (any reason).

    On Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill the
    worker when its parent dies, ``kill -9`` included (``pdeathsig`` is False
    when the pool was started from a thread other than the main one, since the
    signal follows the creating thread).  Everywhere, a daemon thread also
    checks every ``WATCHDOG_INTERVAL`` seconds that the parent is still the
    one that started it and otherwise ends the worker.
    """
    import signal
    import threading

    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before the worker got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_INTERVAL)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="wobblingmass-parent-watchdog", daemon=True).start()


def _warm_up(parent_pid: int | None = None, pdeathsig: bool = True) -> None:
    """Start a new worker: tie it to its parent, then load the compiled kernels (numba's
    cache) unless it has them: a forked worker inherits the ones its parent loaded
    (:meth:`ProcessExecutor.map_unordered` loads them before the pool starts), and the
    warm-up landing again cost each worker 5-10 ms per pool."""
    if parent_pid is not None:
        _die_with_parent(parent_pid, pdeathsig)
    from wobblingmass.simulate import warm_up_summaries

    warm_up_summaries()


@dataclass(frozen=True)
class ProcessExecutor:
    """Local worker processes.

    Parameters
    ----------
    max_workers : int or None
        Number of processes; ``None`` uses every core (``os.cpu_count()``).
    max_pending : int
        Tasks submitted ahead of the results being consumed (bounds memory).
    """

    max_workers: int | None = None
    max_pending: int = 64

    @property
    def workers(self) -> int:
        return self.max_workers or os.cpu_count() or 1

    def map_unordered(self, fn, tasks):
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(method)
        if method == "fork":
            # load the kernels here once, so that every pool's workers inherit them (each
            # worker of each pool loaded them from numba's cache: 0.4 s a pool on 2 cores,
            # and the summary-only path's another 30-50 ms a worker)
            from wobblingmass.simulate import warm_up_summaries

            warm_up_summaries()
        it = iter(tasks)
        import threading

        init_args = (os.getpid(), threading.current_thread() is threading.main_thread())
        with ProcessPoolExecutor(
            self.workers, mp_context=ctx, initializer=_warm_up, initargs=init_args
        ) as pool:
            pending: set[Future] = set()
            try:
                for task in it:
                    pending.add(pool.submit(fn, task))
                    if len(pending) >= self.max_pending:
                        break
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        try:
                            result = fut.result()
                        except BrokenProcessPool as exc:
                            raise ClusterError(
                                f"a local worker process died ({exc}); finished results are "
                                "kept (a sweep continues with --resume)"
                            ) from None
                        yield result
                        nxt = next(it, None)
                        if nxt is not None:
                            pending.add(pool.submit(fn, nxt))
            finally:
                for fut in pending:
                    fut.cancel()


def default_executor() -> Executor:
    """All local cores (a serial executor on a one-core machine)."""
    n = os.cpu_count() or 1
    return SerialExecutor() if n == 1 else ProcessExecutor()


#: seconds to wait for a scheduler's port to accept a connection, and for the
#: Dask handshake after it
REACH_TIMEOUT = 2.0
CONNECT_TIMEOUT = 3.0


def _short_reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    text = text if len(text) <= 120 else text[:117] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def check_scheduler(address: str, timeout: float = REACH_TIMEOUT) -> tuple[str, int] | None:
    """Parse a Dask scheduler address and check that its port accepts a connection.

    Returns (host, port), or None for an in-process address (``inproc://``).

    Raises
    ------
    UsageError
        The address is malformed.
    ClusterError
        Nothing accepts a connection there within ``timeout`` seconds.
    """
    import socket

    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme == "inproc":
        return None
    if scheme not in ("tcp", "tls", "ws", "wss"):
        raise UsageError(
            f"--scheduler {text!r}: unknown protocol {scheme!r}: expected tcp://HOST:PORT "
            "(or tls://, ws://, wss://), e.g. tcp://10.0.0.5:8786"
        )
    host, colon, port_text = rest.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif "[" in rest or "]" in rest:
        host = ""
    if not colon or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise UsageError(
            f"--scheduler {text!r}: not a scheduler address: expected PROTOCOL://HOST:PORT "
            "with a port from 1 to 65535, e.g. tcp://10.0.0.5:8786 or tcp://[::1]:8786"
        )
    port = int(port_text)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except socket.gaierror as exc:
        raise ClusterError(
            f"cannot reach the Dask scheduler at {text}: unknown host {host!r} ({exc.strerror})"
        ) from None
    except TimeoutError:
        raise ClusterError(
            f"cannot reach the Dask scheduler at {text}: no answer within {timeout:g} s"
        ) from None
    except OSError as exc:
        raise ClusterError(
            f"cannot reach the Dask scheduler at {text}: {exc.strerror or exc} "
            f"(is 'dask scheduler' running there?)"
        ) from None
    return host, port


class DaskExecutor:
    """Tasks on a Dask distributed cluster.

    Parameters
    ----------
    client : dask.distributed.Client or str
        A connected client, or the address of a scheduler
        (``tcp://host:8786``), to which this executor connects when first used
        and which :meth:`close` (or leaving a ``with`` block) disconnects.
    max_pending : int or None
        Tasks submitted ahead of the results being consumed (default four per
        worker thread, at least 8); bounds memory on the scheduler.

    Notes
    -----
    Tasks go to the cluster with ``Client.submit`` and come back with
    ``as_completed``.  The workers need wobblingmass installed (the same
    version); each loads the compiled engine once from numba's cache.
    """

    def __init__(self, client: Any, max_pending: int | None = None):
        self._given = client
        self._client = None if isinstance(client, str) else client
        self._owned = isinstance(client, str)
        self.max_pending = max_pending

    @property
    def client(self):
        """The ``dask.distributed.Client`` (connects on first use when given an address)."""
        if self._client is None:
            from wobblingmass.errors import require

            Client = require("dask.distributed", "running on a Dask cluster", "dask").Client

            check_scheduler(self._given)
            try:
                self._client = Client(self._given, timeout=f"{CONNECT_TIMEOUT:g}s")
            except Exception as exc:  # noqa: BLE001 - distributed raises many kinds here
                raise ClusterError(
                    f"the Dask scheduler at {self._given} did not answer as one within "
                    f"{CONNECT_TIMEOUT:g} s ({_short_reason(exc)}): is a Dask scheduler "
                    "listening there (dask scheduler), and the same dask version?"
                ) from None
        return self._client

    @property
    def address(self) -> str:
        """The scheduler's address."""
        if isinstance(self._given, str):
            return self._given
        return str(getattr(getattr(self._client, "scheduler", None), "address", "?"))

    @property
    def workers(self) -> int:
        """Worker threads of the cluster (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def map_unordered(self, fn, tasks):
        from wobblingmass.errors import require

        as_completed = require("dask.distributed", "running on a Dask cluster", "dask").as_completed

        from concurrent.futures import CancelledError

        from distributed import KilledWorker

        # a lost connection (CommClosedError is an OSError), a task cancelled by a dying
        # scheduler, a task that killed every worker it ran on
        cluster_failures = (OSError, TimeoutError, CancelledError, KilledWorker)
        client = self.client
        limit = self.max_pending or max(8, 4 * self.workers)
        it = iter(tasks)
        pending = [client.submit(fn, t, pure=False) for _, t in zip(range(limit), it, strict=False)]
        queue = as_completed(pending)
        live = set(pending)
        try:
            for fut in queue:
                live.discard(fut)
                try:
                    result = fut.result()
                except cluster_failures as exc:  # the cluster failed, not the task
                    raise ClusterError(
                        f"the Dask cluster at {self.address} failed while running the "
                        f"simulations ({_short_reason(exc)}); finished results are kept "
                        "(a sweep continues with --resume)"
                    ) from None
                fut.release()
                nxt = next(it, _END)
                if nxt is not _END:
                    new = client.submit(fn, nxt, pure=False)
                    live.add(new)
                    queue.add(new)
                yield result
        finally:
            if live:
                client.cancel(list(live))

    def close(self) -> None:
        """Disconnect a client this executor made from an address (a given client stays open)."""
        if self._owned and self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_END = object()
