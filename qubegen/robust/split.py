"""How a Monte Carlo's rows are split and run: in this process, on worker processes, or on Dask.

Shared by the runs from upright (:mod:`qubegen.robust.montecarlo`) and from
hanging (:mod:`qubegen.robust.montecarlo_hanging`). Every row of a study is
drawn before the split, and a batch row does not depend on the other rows of
its chunk, so the results do not depend on how the rows are split.
"""
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from qubegen.errors import QubegenError

#: Runs per chunk are a multiple of this (the C plant integrates four runs at once).
LANES = 4
#: Chunks per worker: a worker slowed by other load then takes fewer of them
#: (the results do not depend on the chunks).
CHUNKS_PER_WORKER = 4
#: How long to wait for a Dask scheduler to answer, in seconds.
CONNECT_TIMEOUT = 10.0


def check_count(name, value, low):
    """``value`` as an int ``>= low``, or a QubegenError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise QubegenError(f"{name}: expected an integer >= {low}, got {value!r}")
    return int(value)


def check_counts(runs, seed, workers):
    """``runs >= 1``, ``seed >= 0`` and ``workers`` (None or ``>= 1``) checked, as ints."""
    return (check_count("runs", runs, 1), check_count("seed", seed, 0),
            None if workers is None else check_count("workers", workers, 1))


def split_rows(n_runs, parts):
    """Contiguous ``(start, stop)`` chunks of ``n_runs`` rows for ``parts`` workers.

    Chunks are as equal as possible in multiples of :data:`LANES` runs (the
    last one takes the rest); there are at most ``parts`` of them.
    """
    size = -(-n_runs // max(parts, 1))
    size = -(-size // LANES) * LANES
    return [(start, min(start + size, n_runs)) for start in range(0, n_runs, size)]


def _pool_context():
    """Fork on Linux: the workers inherit the loaded C module instead of importing and loading it again.

    A spawned worker pays about 2 s (NumPy, CasADi, the module's hash) before
    its first run, a fifth of a 10,000-run study on two cores.
    """
    if sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def _run_processes(function, tasks, workers):
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                             mp_context=_pool_context()) as pool:
        futures = [pool.submit(function, *task) for task in tasks]
        return [f.result() for f in futures]


def _dask_client(scheduler, timeout):
    """A ``dask.distributed.Client`` for an address (or the client given), and whether we own it."""
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise QubegenError("scheduler: expected dask.distributed (install the 'cluster' extra: "
                           f"pip install 'qubegen[cluster]'), got ImportError: {exc}") from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=timeout, set_as_default=False), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise QubegenError(f"scheduler: could not connect to {scheduler!r}: {exc}") from exc


def _run_dask(function, scheduler, make_tasks, workers, timeout):
    client, owned = _dask_client(scheduler, timeout)
    try:
        parts = workers or max(sum(client.nthreads().values()), 1)
        tasks = make_tasks(parts * CHUNKS_PER_WORKER)
        futures = client.map(function, *zip(*tasks), pure=False)
        return tasks, client.gather(futures)
    finally:
        if owned:
            client.close()


def run_split(function, make_tasks, workers=None, scheduler=None, timeout=CONNECT_TIMEOUT):
    """Run ``function(*task)`` for the tasks of ``make_tasks(parts)``, in order.

    Parameters
    ----------
    function : callable
        A module-level function (it is pickled to the workers).
    make_tasks : callable
        ``parts -> list of argument tuples``, one per chunk.
    workers : int, optional
        Worker processes (default ``os.cpu_count()``; 1: this process); with
        ``scheduler``, the cluster's threads to plan for (default: all).
    scheduler : str or dask.distributed.Client, optional
    timeout : float
        s to wait for the scheduler.

    Returns
    -------
    tuple
        ``(tasks, results, backend)``, ``backend`` one of ``"serial"``,
        ``"processes"``, ``"dask"``.
    """
    if scheduler is not None:
        tasks, results = _run_dask(function, scheduler, make_tasks, workers, timeout)
        return tasks, results, "dask"
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        tasks = make_tasks(1)
        return tasks, [function(*tasks[0])], "serial"
    tasks = make_tasks(workers * CHUNKS_PER_WORKER)
    return tasks, _run_processes(function, tasks, workers), "processes"
