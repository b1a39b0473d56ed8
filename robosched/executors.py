"""One seam for running many independent jobs: a local process pool, or a Dask cluster.

The report runner (:mod:`robosched.report.runner`) and the expert generation
(:mod:`robosched.learning.temporal.experts`) hand their work to :func:`run_unordered`, which
yields ``(item, result, error)`` as jobs finish, in whatever order they finish. Where the
jobs run is an :class:`Engine`:

* :class:`PoolEngine` (the default): ``concurrent.futures.ProcessPoolExecutor`` with
  *spawned* worker processes that ignore Ctrl-C and live in a session of their own.
* :class:`DaskEngine` (``cluster="tcp://host:port"`` or ``cluster="local:N"``): a
  ``dask.distributed`` client, either connected to a running scheduler or to a
  ``LocalCluster`` of N worker processes (one thread each, real TCP scheduler) that it
  starts and closes itself. Needs the ``robosched[distributed]`` extra.

Both give ``concurrent.futures.Future`` objects, so the driver loop is the same; only the
driver (the calling process) sees results, so whoever consumes them is the one writer.

Faults. A pool worker that dies breaks the pool: every job in flight fails (the caller
records it once, as an error, and retries it on its next run). A Dask worker that dies
has its jobs re-run elsewhere by the scheduler; a job that kills workers repeatedly
(``distributed.scheduler.allowed-failures``, 3 by default) fails with ``KilledWorker``,
recorded once like the pool's.

Hard per-job limit. In a pool worker the job itself arms SIGALRM (see
``robosched.report.runner.run_job``). Dask runs jobs in worker *threads*, where SIGALRM
cannot be armed, so there the driver keeps the clock: at most one job per worker
thread is handed out at a time (so a job starts when it is handed out), and a job still
running ``hard_limit`` seconds later is cancelled, its worker restarted through its
nanny, and it is yielded with a :class:`HardLimitExceeded` error. The clocks of the
jobs in flight restart when a worker leaves (their jobs may have been re-queued).

Ctrl-C (or any exception in the consumer, when :func:`run_unordered` is closed). Pool:
the worker processes are terminated at once. Dask: every future is cancelled and the
client closed; a ``local:N`` cluster is closed with it, a cluster we connected to is
left running (the jobs already running there stop at their own time limit).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from robosched.errors import InputError

LOCAL_PREFIX = "local:"
EXTRA_HINT = "install the distributed extra: pip install 'robosched[distributed]'"
CONNECT_TIMEOUT_S = 20.0
POLL_S = 0.25  # how often the Dask driver looks at its clocks
SLOTS_TTL_S = 1.0  # and at most this often asks the scheduler for its workers


@dataclass(frozen=True)
class ClusterSpec:
    """Where a distributed run goes: a scheduler ``address``, or ``local_workers`` to start."""

    address: str | None = None
    local_workers: int | None = None

    def __str__(self) -> str:
        return f"{LOCAL_PREFIX}{self.local_workers}" if self.local_workers else str(self.address)


def parse_cluster(value: str | ClusterSpec | None, field: str = "--cluster") -> ClusterSpec | None:
    """``None``/``""`` (the local pool), ``local:N`` (N >= 1) or a scheduler address.

    Addresses: ``tcp://host:port`` (``tls://`` and ``ucx://`` as Dask knows them); a bare
    ``host:port`` means ``tcp://host:port``.
    """
    if value is None or isinstance(value, ClusterSpec):
        return value
    text = str(value).strip()
    if not text:
        return None
    if text.startswith(LOCAL_PREFIX):
        n = text[len(LOCAL_PREFIX) :]
        if not n.isdigit() or int(n) < 1:
            raise InputError(field, f"local:N needs a whole number of workers N >= 1, got {text!r}")
        return ClusterSpec(local_workers=int(n))
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    if scheme not in ("tcp", "tls", "ucx") or not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(field, f"expected tcp://HOST:PORT (a Dask scheduler) or local:N, got {text!r}")
    return ClusterSpec(address=f"{scheme}://{host}:{port}")


def distributed_available() -> bool:
    """Whether ``dask.distributed`` can be imported here (the ``distributed`` extra)."""
    import importlib.util

    try:
        return importlib.util.find_spec("distributed") is not None
    except (ImportError, ValueError):
        return False


class HardLimitExceeded(Exception):
    """A job ran past its hard wall-clock limit on the cluster (the driver's clock)."""

    def __init__(self, limit: float, restarted: str | None = None) -> None:
        self.limit = limit
        self.restarted = restarted
        where = f"; worker {restarted} restarted" if restarted else ""
        super().__init__(f"exceeded the hard limit of {limit:g} s{where}")


# ---------------------------------------------------------------------------- worker set-up
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_WATCH_S = 1.0  # how often a worker checks that its parent is still there


def worker_init() -> None:
    """Workers ignore Ctrl-C: the driver decides, and stops them (rows already kept).

    A session of their own keeps the terminal's SIGINT away from them altogether (a
    solver that installs its own SIGINT handler, as CP-SAT does, would otherwise stop
    early and return a truncated run as if it were finished). Being in their own
    session, a kill of the driver's process group does not reach them either, so they
    end with their parent themselves (:func:`die_with_parent`)."""
    with contextlib.suppress(ValueError):  # not the main thread: nothing to do here
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # spawned with SIGINT blocked: a pending one is dropped now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    with contextlib.suppress(OSError, AttributeError):  # not POSIX, or already a leader
        os.setsid()
    die_with_parent()


def die_with_parent(parent: int | None = None) -> None:
    """End this process when its parent ends (``kill -9`` of the driver included).

    Why: a worker blocks in a pipe read for its next job; once the driver is gone no job
    comes and nothing else would ever end it. Linux: the kernel sends SIGKILL at the
    parent's death (``prctl(PR_SET_PDEATHSIG)``). Everywhere, and as a fallback: a
    daemon thread that ends the process once the parent pid changes (the orphan was
    re-parented). A parent already gone by now ends the process at once."""
    if parent is None:
        proc = multiprocessing.parent_process()
        parent = proc.pid if proc is not None and proc.pid else os.getppid()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the death signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_WATCH_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="robosched-parent-watch", daemon=True).start()


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """SIGINT blocked while worker processes are started: they inherit the blocking, so a
    Ctrl-C while they import cannot kill them with a traceback (their initializer then
    ignores it), and here it stays pending until the block ends, so it is not lost."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


# ---------------------------------------------------------------------------- engines
class Engine:
    """Where jobs run. Subclasses give ``concurrent.futures`` futures."""

    name = "engine"
    #: whether a job can arm its own SIGALRM cap where it runs (else the driver keeps the clock)
    alarm_in_worker = True
    #: how often the driver wakes up to look at clocks and workers (None: only when a job ends)
    poll_s: float | None = None

    def submit(self, fn: Callable[[Any], Any], item: Any) -> cf.Future[Any]:
        raise NotImplementedError

    def slots(self) -> tuple[int | None, bool]:
        """(how many jobs may be in flight now, None = no bound; whether workers left)."""
        return None, False

    def release(self, fut: cf.Future[Any]) -> None:
        """The driver has the job's result: the engine may forget it."""

    def overdue(self, fut: cf.Future[Any], limit: float) -> BaseException:
        """Stop a job past its hard limit; the error to report for it."""
        fut.cancel()
        return HardLimitExceeded(limit)

    def abort(self) -> None:
        """Stop everything now (Ctrl-C, a failure in the driver)."""

    def close(self) -> None:
        """All jobs are done: release the workers."""


class PoolEngine(Engine):
    """Spawned worker processes on this machine (the default)."""

    name = "pool"
    alarm_in_worker = True

    def __init__(self, workers: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.pool = cf.ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx, initializer=worker_init)

    def submit(self, fn: Callable[[Any], Any], item: Any) -> cf.Future[Any]:
        return self.pool.submit(fn, item)

    def abort(self) -> None:
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(timeout=5)
        self.pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self.pool.shutdown(wait=True)


def _ignore_sigint_plugin() -> Any:
    """A worker plugin that runs :func:`worker_init` on every worker, also restarted ones."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = "robosched-ignore-sigint"
        idempotent = True

        def setup(self, worker: Any) -> None:
            worker_init()

    return IgnoreSigint()


def start_local_cluster(workers: int) -> Any:
    """A Dask ``LocalCluster`` of ``workers`` processes, one thread each, on a TCP scheduler.

    Bound to 127.0.0.1 on free ports, no dashboard, warnings only for errors."""
    from distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        protocol="tcp",
        scheduler_port=0,
        dashboard_address=None,
        worker_dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its plain HTTP server (health), not 8787
        silence_logs=logging.ERROR,
    )


class DaskEngine(Engine):
    """A ``dask.distributed`` client: to a running scheduler, or to a LocalCluster it starts."""

    name = "dask"
    alarm_in_worker = False
    poll_s = POLL_S

    def __init__(self, spec: ClusterSpec) -> None:
        if not distributed_available():
            raise InputError("cluster", f"--cluster {spec} needs dask.distributed: {EXTRA_HINT}")
        from distributed import Client

        self.spec = spec
        self.cluster: Any = None
        self.client: Any = None
        self._dask: dict[cf.Future[Any], Any] = {}
        self._workers: set[str] = set()
        self._nthreads: dict[str, int] | None = None
        self._asked = 0.0
        try:
            if spec.local_workers:
                # SIGINT blocked meanwhile: a Ctrl-C now is handled once the cluster is up (and closed)
                with sigint_deferred():
                    self.cluster = start_local_cluster(spec.local_workers)
                address = self.cluster.scheduler_address
            else:
                address = spec.address
            try:
                self.client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
            except OSError as exc:
                raise InputError("cluster", f"cannot reach the Dask scheduler at {address}: {exc}") from None
            if self.cluster is not None:  # our own workers: keep the terminal's Ctrl-C from them
                self.client.register_plugin(_ignore_sigint_plugin())
        except BaseException:
            self._close(cancel=True)
            raise

    @property
    def address(self) -> str:
        return str(self.client.scheduler.address)

    def submit(self, fn: Callable[[Any], Any], item: Any) -> cf.Future[Any]:
        name = getattr(fn, "__name__", None) or getattr(getattr(fn, "func", None), "__name__", "job")
        dfut = self.client.submit(fn, item, pure=False, key=f"robosched-{name}-{uuid.uuid4().hex}")
        out: cf.Future[Any] = cf.Future()
        out.set_running_or_notify_cancel()

        def transmit(f: Any) -> None:  # runs in a thread of the client's
            if out.done():
                return
            try:
                if f.status == "cancelled":
                    out.set_exception(cf.CancelledError())
                else:
                    out.set_result(f.result())
            except BaseException as exc:
                with contextlib.suppress(cf.InvalidStateError):
                    out.set_exception(exc)

        self._dask[out] = dfut
        dfut.add_done_callback(transmit)
        return out

    def slots(self) -> tuple[int | None, bool]:
        now = time.monotonic()
        if self._nthreads is None or now - self._asked >= SLOTS_TTL_S:  # one scheduler round trip a second at most
            self._nthreads, self._asked = dict(self.client.nthreads()), now
            workers = set(self._nthreads)
            left = bool(self._workers - workers) or not workers
            self._workers = workers
        else:
            left = False
        # at least one in flight, so the run waits on the scheduler for workers to come
        return max(1, sum(self._nthreads.values())), left

    def release(self, fut: cf.Future[Any]) -> None:
        dfut = self._dask.pop(fut, None)
        if dfut is not None:
            with contextlib.suppress(Exception):
                dfut.release()

    def overdue(self, fut: cf.Future[Any], limit: float) -> BaseException:
        dfut = self._dask.get(fut)
        where = None
        if dfut is not None:
            with contextlib.suppress(Exception):
                where = next((w for w, keys in self.client.processing().items() if dfut.key in keys), None)
            with contextlib.suppress(Exception):
                self.client.cancel([dfut], force=True)
            if where is not None:  # free its thread: the job may hang for good
                try:
                    status = self.client.restart_workers([where], timeout=60, raise_for_error=False)
                    if status.get(where) != "OK":
                        where = None
                except Exception:
                    where = None
        self.release(fut)
        return HardLimitExceeded(limit, where)

    def _close(self, cancel: bool) -> None:
        if self.client is not None:
            if cancel and self._dask:
                with contextlib.suppress(Exception):
                    self.client.cancel(list(self._dask.values()), force=True)
            self._dask.clear()
            with contextlib.suppress(Exception):
                self.client.close(timeout=10)
            self.client = None
        if self.cluster is not None:  # started here: closed here (a cluster we joined is left running)
            with contextlib.suppress(Exception):
                self.cluster.close(timeout=20)
            self.cluster = None

    def abort(self) -> None:
        self._close(cancel=True)

    def close(self) -> None:
        self._close(cancel=False)


def open_engine(workers: int, cluster: str | ClusterSpec | None = None) -> Engine:
    """The pool of ``workers`` processes, or a :class:`DaskEngine` for ``cluster``."""
    spec = parse_cluster(cluster)
    if spec is None:
        return PoolEngine(workers)
    return DaskEngine(spec)


# ---------------------------------------------------------------------------- the driver loop
def run_unordered(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    workers: int = 2,
    cluster: str | ClusterSpec | None = None,
    engine: Engine | None = None,
    hard_limit: Callable[[Any], float | None] | None = None,
) -> Iterator[tuple[Any, Any, BaseException | None]]:
    """Run ``fn(item)`` for every item on the pool or ``cluster``; yield as each finishes.

    Yields ``(item, result, None)`` or ``(item, None, error)`` where the job could not
    give a result (its worker died, :class:`HardLimitExceeded`, ...); ``fn``'s own
    exceptions come back the same way. ``hard_limit(item)`` is the driver-kept cap where
    the engine cannot arm one in the worker (Dask). Use it as
    ``with contextlib.closing(run_unordered(...)) as results:`` so an exception in the
    consumer (Ctrl-C while a row is written) stops the workers too. ``engine`` (one
    made by :func:`open_engine`) is used instead of opening one here: it stays open for
    the caller to reuse and close, unless the run fails (then it is aborted).
    """
    queue = deque(items)
    if not queue:
        return
    own = engine is None
    if engine is None:
        engine = open_engine(max(1, min(workers, len(queue))), cluster)
    pending: dict[cf.Future[Any], list[Any]] = {}  # future -> [item, deadline]
    driver_clock = hard_limit is not None and not engine.alarm_in_worker
    try:
        while queue or pending:
            bound, left = engine.slots()
            now = time.monotonic()
            if left:  # a worker went away: its jobs may be queued again, restart their clocks
                for entry in pending.values():
                    entry[1] = None if entry[1] is None else now + entry[2]
            if queue and (bound is None or len(pending) < bound):
                with sigint_deferred():  # pool workers are spawned on the first submits
                    while queue and (bound is None or len(pending) < bound):
                        item = queue.popleft()
                        limit = hard_limit(item) if driver_clock and hard_limit is not None else None
                        fut = engine.submit(fn, item)
                        pending[fut] = [item, None if not limit else now + limit, limit]
            finished, _ = cf.wait(pending, timeout=engine.poll_s, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                item = pending.pop(fut)[0]
                try:
                    result, error = fut.result(), None
                except BaseException as exc:
                    if isinstance(exc, KeyboardInterrupt):
                        raise
                    result, error = None, exc
                engine.release(fut)
                yield item, result, error
            if driver_clock:
                now = time.monotonic()
                for fut in [f for f, (_, deadline, _) in pending.items() if deadline is not None and now > deadline]:
                    item, _, limit = pending.pop(fut)
                    yield item, None, engine.overdue(fut, limit)
    except BaseException:  # Ctrl-C, a failure here or in the consumer (GeneratorExit): stop now
        with sigint_deferred():  # a second Ctrl-C must not interrupt the clean-up
            engine.abort()
        raise
    if own:
        engine.close()
