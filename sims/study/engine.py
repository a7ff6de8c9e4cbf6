"""The batch engine: runs a function over many items on a Dask cluster, in tasks of about
a second, streaming results back as tasks finish. The only module of `sims` that imports
`dask.distributed`; the rest sees `run_chunks` and plain Python results.

Where the work runs:

- nothing given: a `distributed.LocalCluster` on this machine, one single-threaded
  worker process per core, bound to 127.0.0.1, no dashboard. It is started on first use
  and reused by every later call in the same process (starting one costs seconds, a
  tuning loop calls hundreds of times); `atexit` closes it when the process ends, and
  `close_clients()` does so earlier.
- `scheduler="tcp://HOST:PORT"` or the path of a scheduler file (`dask scheduler
  --scheduler-file FILE`): an existing cluster; its client is also kept for reuse.
- `client=`: a `distributed.Client` the caller owns (and closes).

Items are bundled into chunks whose estimated cost (the caller's weight per item, e.g.
RK4 steps, times the seconds per weight measured on the tasks finished so far, or the
caller's first guess) is about TASK_SECONDS; the first tasks in flight share the whole
equally, later ones shrink towards the end so the workers finish together, and a caller
may ask for chunks of whole granules (the batch kernel's: 8 runs). At most
IN_FLIGHT_PER_THREAD tasks per worker thread are submitted at once. A worker that dies
is Dask's business: the scheduler reruns its tasks on another worker (up to
`distributed.scheduler.allowed-failures` times), and each chunk's result is taken once.

User laws (`sims.laws`) loaded in this process go to every worker, the existing ones and
those that join later, as a `LawsPlugin` carrying the laws' sources (a remote worker
need not have the files): a worker loads them before it runs a task.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import logging
import os
import signal
import statistics
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import dask
import distributed

TASK_SECONDS = 1.0  # target duration of one task: long against Dask's ~ms per task
IN_FLIGHT_PER_THREAD = 2  # one running, one queued: workers never wait for the client
INITIAL_SECONDS_PER_WEIGHT = 2e-6  # first guess (2 us per RK4 step) before any task ends
RATE_WINDOW = 8  # tasks whose measured speed sets the next chunk size
CONNECT_TIMEOUT_S = 10.0

_clients: dict[str, distributed.Client] = {}
_clusters: dict[str, distributed.LocalCluster] = {}
_plugged: set[tuple[int, str]] = set()  # (id of a client, plugin name) registered
_lock = threading.Lock()


class EngineError(RuntimeError):
    """The cluster cannot be reached, or it has no workers."""


def get_client(
    client: distributed.Client | None = None, scheduler: str | None = None
) -> distributed.Client:
    """The client to run on: `client` itself, one connected to `scheduler` (an address or
    a scheduler file), or the shared local cluster's. Clients made here are reused."""
    if client is not None:
        return client
    if scheduler is None:
        return local_client()
    with _lock:
        cached = _clients.get(scheduler)
        if cached is not None and cached.status == "running":
            return cached
        try:
            if os.path.isfile(scheduler):
                made = distributed.Client(
                    scheduler_file=scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
                )
            else:
                made = distributed.Client(
                    scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
                )
        except (OSError, TimeoutError, ValueError) as error:
            raise EngineError(f"cannot connect to the scheduler {scheduler}: {error}") from None
        _clients[scheduler] = made
        return made


def local_client(n_workers: int | None = None) -> distributed.Client:
    """The client of the shared local cluster with `n_workers` processes (default: one
    per core), started on first use and kept until exit."""
    n_workers = n_workers or available_cores()
    key = f"local:{n_workers}"
    with _lock:
        cached = _clients.get(key)
        if cached is not None and cached.status == "running":
            return cached
        cluster = _local_cluster(n_workers)
        _clusters[key] = cluster
        _clients[key] = distributed.Client(cluster, set_as_default=False)
        return _clients[key]


def close_clients() -> None:
    """Close every client and local cluster this module made (also run at exit)."""
    with _lock:
        for made in _clients.values():
            with contextlib.suppress(Exception):
                made.close()
        for cluster in _clusters.values():
            with contextlib.suppress(Exception):
                cluster.close()
        _clients.clear()
        _clusters.clear()


atexit.register(close_clients)


@contextlib.contextmanager
def private_local_cluster(n_workers: int) -> Iterator[distributed.Client]:
    """A local cluster of its own for the duration of a `with` block (benchmarks that
    compare worker counts); closed on exit."""
    with (
        _local_cluster(n_workers) as cluster,
        distributed.Client(cluster, set_as_default=False) as made,
    ):
        yield made


def _local_cluster(n_workers: int) -> distributed.LocalCluster:
    """Worker processes on 127.0.0.1 with no dashboard. `dashboard_address=None` only
    drops the dashboard: the scheduler still serves HTTP (by default on port 8787, to
    which two clusters would race), so it gets a free loopback port and the health
    route alone; the workers' HTTP is reduced the same way. Its logs are silenced below
    CRITICAL."""
    with dask.config.set({
        "distributed.scheduler.http.routes": ["distributed.http.health"],
        "distributed.worker.http.routes": ["distributed.http.health"],
    }):  # fmt: skip
        return distributed.LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            # Not even the workers' errors: a task's error reaches the caller through
            # its future, while a heartbeat racing the scheduler's shutdown after Ctrl-C
            # logged a traceback to the terminal (seen in CI's Ctrl-C sweep test).
            silence_logs=logging.CRITICAL,
            preload=[__name__],
        )


class LawsPlugin(distributed.WorkerPlugin):
    """Loads user laws on a worker from their sources: (path for messages, source)."""

    def __init__(self, sources: tuple[tuple[str, str], ...]):
        self.sources = sources
        digest = hashlib.sha256(repr(sources).encode()).hexdigest()[:16]
        self.name = f"sims-laws-{digest}"

    def setup(self, worker: distributed.Worker) -> None:
        from sims.laws import load_law_source

        for path, source in self.sources:
            load_law_source(source, path)


def _send_laws(client: distributed.Client) -> None:
    """Register the laws loaded here on the cluster, once per client and set of laws."""
    laws = sys.modules.get("sims.laws")  # None: never imported, no law loaded
    sources = laws.sources() if laws is not None else ()
    if not sources:
        return
    plugin = LawsPlugin(sources)
    key = (id(client), plugin.name)
    with _lock:
        if key in _plugged:
            return
    client.register_plugin(plugin)
    with _lock:
        _plugged.add(key)


def dask_setup(worker: distributed.Worker) -> None:
    """Preload of the local workers: ignore SIGINT. Ctrl-C at a terminal reaches the
    whole process group; the client stops the sweep and closes its workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def worker_threads(client: distributed.Client) -> int:
    """Total worker threads of the cluster; waits briefly for a first worker."""
    workers = client.scheduler_info(n_workers=-1)["workers"]
    if not workers:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            raise EngineError(f"the cluster at {client.scheduler.address} has no workers") from None
        workers = client.scheduler_info(n_workers=-1)["workers"]
    return max(1, sum(worker["nthreads"] for worker in workers.values()))


def _timed(function: Callable[[list], list], chunk: list) -> tuple[float, list]:
    """Runs on a worker: the chunk's results and the seconds they took."""
    started = time.perf_counter()
    results = function(chunk)
    return time.perf_counter() - started, results


def run_chunks(
    function: Callable[[list], list],
    items: Sequence[Any],
    weights: Sequence[float],
    on_results: Callable[[list], None],
    *,
    client: distributed.Client | None = None,
    scheduler: str | None = None,
    task_seconds: float = TASK_SECONDS,
    granule: int = 1,
    initial_seconds_per_weight: float = INITIAL_SECONDS_PER_WEIGHT,
) -> None:
    """Run `function` over `items` in chunks on the cluster.

    Args:
        function: importable by the workers; takes a list of items and returns a list of
            results (any picklable values).
        items: what to run, in order; chunks are consecutive slices.
        weights: the relative cost of each item (e.g. its RK4 steps).
        on_results: called in this thread with each finished chunk's results, as chunks
            finish (not in order).
        client, scheduler: where to run (see the module docstring).
        task_seconds: the target duration of a task.
        granule: chunks (but the last) hold a whole multiple of this many items: the
            batch kernel's vector width, its loops stepping 8 runs a turn.
        initial_seconds_per_weight: the guess that sizes the first chunks, before any ends.

    Raises:
        EngineError: the cluster cannot be reached or has no workers.
        Whatever `function` raised on a worker; pending tasks are cancelled. So are they
        when the caller is interrupted (KeyboardInterrupt).
    """
    if len(items) != len(weights):
        raise ValueError("items and weights differ in length")
    if not items:
        return
    client = get_client(client, scheduler)
    threads = worker_threads(client)
    _send_laws(client)
    total = remaining = float(sum(weights))
    wave = IN_FLIGHT_PER_THREAD * threads  # the tasks in flight at once
    submitted = 0
    rates: list[float] = []  # seconds per weight of recent tasks
    start, tag = 0, uuid.uuid4().hex[:12]
    pending: dict[str, float] = {}  # key of each submitted, unfinished task -> its weight
    futures: dict[str, distributed.Future] = {}
    completed = distributed.as_completed(loop=client.loop)

    def submit_next() -> None:
        nonlocal start, remaining, submitted
        if start >= len(items):
            return
        rate = statistics.median(rates[-RATE_WINDOW:]) if rates else initial_seconds_per_weight
        # The first wave shares the whole equally (each worker starts on as much), later
        # chunks shrink towards the end, so that no worker is left with a long last task.
        share = (total if submitted < wave else remaining) / wave
        budget = min(task_seconds / rate, share)
        stop, spent = start, 0.0
        while stop < len(items):  # a granule at a time, at least one
            end = min(stop + granule, len(items))
            cost = sum(weights[stop:end])
            if stop > start and spent + cost > budget:
                break
            stop, spent = end, spent + cost
        future = client.submit(
            _timed, function, list(items[start:stop]), key=f"sims-{tag}-{start}", pure=False
        )
        pending[future.key], futures[future.key] = spent, future
        completed.add(future)
        start, remaining, submitted = stop, remaining - spent, submitted + 1

    try:
        for _ in range(wave):
            submit_next()
        for future in completed:
            seconds, results = future.result()
            weight = pending.pop(future.key)
            del futures[future.key]
            if weight > 0:
                rates.append(seconds / weight)
            future.release()
            submit_next()
            on_results(results)
    finally:
        if futures:
            client.cancel(list(futures.values()))
