"""Where a campaign runs: a local process pool, a Dask cluster (local or remote), or any Executor.

:func:`dask_executor` opens a Dask ``distributed`` client: on an existing
scheduler (``tcp://host:port``; e.g. a cluster of dask-jobqueue on SLURM or
PBS), or on a :class:`~distributed.LocalCluster` of one-threaded worker
processes. Either way every worker is prepared (one BLAS thread, the compiled
loop loaded: :func:`shaketable.campaign.worker.prepare_worker`) and the campaign gets the
client's :class:`concurrent.futures.Executor`. :func:`process_executor` is
the same without Dask. :func:`share` places the data every chunk reads on
the workers once (Dask's scatter) instead of sending it with every chunk.

Ctrl-C: the local workers ignore SIGINT (:func:`interrupts_ignored`), so that
the terminal's interrupt, sent to every process of the command, stops the
command alone, which closes its cluster (its workers with it) and says so in
one line, instead of every worker printing its own traceback. Workers of a
cluster given by ``--scheduler`` keep their own handling.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from ..errors import ShaketableError
from .worker import prepare_worker

#: Environment of local workers: one thread for every BLAS and OpenMP library (the processes are the parallelism).
THREAD_ENV = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                      "NUMBA_NUM_THREADS")}


#: Dask settings of the local cluster (its scheduler, nannies and workers; a cluster given by ``--scheduler``
#: keeps its own): the statistical profiler off (it samples the worker's stack every 10 ms) and the monitors at
#: 1-2 s instead of every 20-500 ms. Measured idle on this 2-core machine with two workers: 0.12 cores
#: (6 % of the machine) with Dask's defaults, 0.022 with these. A campaign's chunks are seconds of compiled
#: loop and numpy work, which needs neither.
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.system-monitor.gil.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "2s"}


def default_workers(workers: int | None) -> int:
    """``workers``, or the machine's cores."""
    if workers is not None and workers < 1:
        raise ShaketableError(f"--workers: must be >= 1, got {workers}")
    return workers or os.cpu_count() or 1


@contextlib.contextmanager
def interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored in this process while the block runs (in the main thread; elsewhere nothing changes).

    A process started meanwhile inherits the ignored SIGINT and keeps it (Python installs its
    KeyboardInterrupt handler only over the default one, and asyncio's runner likewise).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _pool_worker() -> None:
    """Initializer of a local pool's process: SIGINT ignored (module docstring), then prepared."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prepare_worker()


@contextlib.contextmanager
def process_executor(workers: int | None = None) -> Iterator[Executor]:
    """A pool of ``workers`` prepared processes (default: the cores)."""
    with ProcessPoolExecutor(max_workers=default_workers(workers), initializer=_pool_worker) as pool:
        yield pool


@contextlib.contextmanager
def dask_executor(scheduler: str | None = None, workers: int | None = None, processes: bool = True,
                  timeout_s: float = 10.0) -> Iterator[Executor]:
    """The Executor of a Dask client: on ``scheduler``, or on a local cluster of ``workers`` processes.

    ``processes=False`` runs the local workers as threads of this process (tests); ``timeout_s`` is how long a
    scheduler is waited for.
    """
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise ShaketableError("campaigns on Dask need the 'dask' extra: pip install 'shaketable[dask]'") from None
    quieted: dict[str, int] = {}  # the levels of TEARDOWN_LOGGERS before a Ctrl-C, restored once the cluster is closed
    try:
        with contextlib.ExitStack() as stack:
            if scheduler is not None:
                try:
                    client = stack.enter_context(Client(scheduler, timeout=f"{timeout_s}s"))
                except (OSError, TimeoutError) as exc:
                    raise ShaketableError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
            else:
                stack.enter_context(dask.config.set(LOCAL_CLUSTER_CONFIG))
                with interrupts_ignored() if processes else contextlib.nullcontext():  # the workers' SIGINT
                    cluster = stack.enter_context(LocalCluster(
                        # ":0": any free port for the scheduler's HTTP server (it starts even without a dashboard)
                        n_workers=default_workers(workers), threads_per_worker=1, processes=processes,
                        dashboard_address=":0", silence_logs=logging.ERROR, **({"env": THREAD_ENV} if processes else {})))
                client = stack.enter_context(Client(cluster))
            client.run(prepare_worker)
            try:
                yield client.get_executor()
            except KeyboardInterrupt:
                for name in TEARDOWN_LOGGERS:
                    quieted[name] = logging.getLogger(name).level
                    logging.getLogger(name).setLevel(logging.CRITICAL)
                raise
    finally:
        for name, level in quieted.items():
            logging.getLogger(name).setLevel(level)


#: Loggers of Dask's comms (and of tornado, which runs them) that report as errors the connections a Ctrl-C cuts when
#: the interrupted command closes its cluster (:func:`dask_executor`): that closing, not news, and the command says it
#: in one line; quieted until the cluster is closed.
TEARDOWN_LOGGERS = ("tornado.application", "distributed")


def share(executor: Executor, data):
    """``data`` as the chunks should receive it: scattered to every worker of a Dask executor, else as it is. A
    scheduler whose workers are still starting (a batch queue's) is waited for: Dask's scatter gives up after the
    client's timeout without a worker."""
    client = getattr(executor, "_client", None)
    if client is None or not hasattr(client, "scatter"):
        return data
    client.wait_for_workers(1)
    return client.scatter(data, broadcast=True, hash=False)
