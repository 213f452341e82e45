"""Independent tasks on workers: processes on this machine, or an existing Dask cluster.

`executor(workers, scheduler)` gives one object with `map(function, tasks, shared)` (results in
the tasks' order; each call is `function(task, shared)`, `shared` sent to each worker once, not
with every task) for all three ways of running:
- `workers=1`: in this process, one task after the other (nothing is pickled);
- `workers=N`: a pool of N processes on this machine (`default_workers()`: every core this
  process may use). A worker that dies (killed, out of memory) takes its task with it: the tasks
  that did not finish are run again in a fresh pool, up to `RETRIES` times, then the run stops
  with `WorkerLost` naming how many tasks were lost;
- `scheduler="tcp://host:port"`: the same tasks on a Dask cluster (`dask.distributed`, the
  optional extra `pip install "origami-anim[cluster]"`); Dask itself reruns a task whose worker
  died (`allowed-failures`), and a task is submitted with `RETRIES` retries of its own.

Functions and tasks must be picklable (module-level functions; patterns pickle their defining
fields only, see `CreasePattern.__getstate__`). The callers (pipeline, bench, batch) cut their
work into tasks whose results do not depend on where or in which order they run, so every way
of running gives the same results.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Sequence

from origami_anim.errors import BadInput, EnvironmentProblem, one_line_warnings

RETRIES = 2
"""How many times a task lost with its worker is run again before the run stops."""
CLUSTER_EXTRA = 'pip install "distributed"  (or the extra: pip install -e ".[cluster]")'


class WorkerLost(EnvironmentProblem):
    """Workers died under tasks more often than RETRIES allows (exit 4)."""


class WorkersError(BadInput):
    """--workers or --scheduler cannot be used as given (exit 2)."""


def default_workers() -> int:
    """Every core this process may run on (its affinity mask, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_workers(workers: int | None) -> int:
    """The worker count to use: `workers` when it is 1 or more, every core when None."""
    if workers is None:
        return default_workers()
    if int(workers) != workers or workers < 1:
        raise WorkersError(f"--workers: must be a whole number of processes, 1 or more, got {workers}")
    return int(workers)


class Serial:
    """Tasks in this process, in order."""

    workers = 1
    where = "1 process"

    def map(self, function: Callable, tasks: Sequence, shared: Any = None) -> list:
        return [function(t, shared) for t in tasks]

    def close(self) -> None:
        pass


class Processes:
    """Tasks on a pool of processes on this machine; tasks lost with a dead worker run again."""

    def __init__(self, workers: int):
        self.workers = workers
        self.where = f"{workers} processes"
        self.reruns = 0  # tasks run again after their worker died (for reports and tests)

    def map(self, function: Callable, tasks: Sequence, shared: Any = None) -> list:
        if len(tasks) <= 1:  # nothing to share: no pool
            return Serial().map(function, tasks, shared)
        results: dict[int, Any] = {}
        todo = list(range(len(tasks)))
        for _ in range(RETRIES + 1):
            lost = self._run(function, tasks, shared, todo, results)
            if not lost:
                return [results[i] for i in range(len(tasks))]
            self.reruns += len(lost)
            todo = lost
        raise WorkerLost(f"{len(todo)} of {len(tasks)} tasks were lost with their worker process "
                         f"{RETRIES + 1} times (killed, or out of memory); nothing was written")

    def _run(self, function, tasks, shared, todo, results) -> list[int]:
        """Run tasks `todo`, filling `results`; the indices lost with a dead worker."""
        with ProcessPoolExecutor(max_workers=min(self.workers, len(todo)), mp_context=process_context(),
                                 initializer=_keep_shared, initargs=(shared,)) as pool:
            futures = {i: pool.submit(_with_shared, function, tasks[i]) for i in todo}
            lost = []
            for i, future in futures.items():
                try:
                    results[i] = future.result()
                except BrokenProcessPool:
                    lost.append(i)
        return lost

    def close(self) -> None:
        pass


_SHARED: Any = None


def _keep_shared(shared) -> None:
    global _SHARED
    _SHARED = shared
    one_line_warnings()  # a worker's warnings read as the CLI's


def _with_shared(function, task):
    return function(task, _SHARED)


def process_context(preload: Sequence[str] = ()):
    """The start method of worker processes. Fork while this process has never drawn: the workers
    share its loaded modules (numba's compiled kernels included) and its data at no cost. Once it
    holds a GL context, a forked copy of it can deadlock inside Mesa when it draws (seen with
    `batch --render` and frame-parallel renders), so the workers then come from a fork server, a
    fresh interpreter that has imported `preload` once (spawn where there is no fork server)."""
    import multiprocessing
    import sys

    methods = multiprocessing.get_all_start_methods()
    gl = sys.modules.get("origami_anim.render.gl")
    has_drawn = gl is not None and os.getpid() in gl._CONTEXTS
    if "fork" in methods and not has_drawn:
        return multiprocessing.get_context("fork")
    if "forkserver" not in methods:
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(preload))
    return context


class Cluster:
    """Tasks on an existing Dask cluster at `address`."""

    def __init__(self, address: str):
        distributed = import_distributed()
        try:
            self.client = distributed.Client(address, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise WorkersError(f"--scheduler: cannot reach a Dask scheduler at {address} ({e})") from None
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self.where = f"the Dask cluster at {address} ({self.workers} workers)"

    def map(self, function: Callable, tasks: Sequence, shared: Any = None) -> list:
        on_workers = self.client.scatter(shared, broadcast=True, hash=False) if shared is not None else None
        futures = self.client.map(function, list(tasks), shared=on_workers, pure=False, retries=RETRIES)
        try:
            return self.client.gather(futures)
        finally:
            self.client.cancel([*futures, *([on_workers] if on_workers is not None else [])])

    def close(self) -> None:
        self.client.close()


def import_distributed():
    """dask.distributed, or WorkersError saying what to install."""
    try:
        import distributed
    except ImportError:
        raise WorkersError(f"--scheduler: running on a Dask cluster needs dask.distributed, which is not installed: "
                           f"{CLUSTER_EXTRA}") from None
    return distributed


def executor(workers: int | None = 1, scheduler: str | None = None):
    """Serial, Processes or Cluster for the CLI's --workers and --scheduler (close it when done)."""
    if scheduler is not None:
        return Cluster(scheduler)
    workers = check_workers(workers)
    return Serial() if workers == 1 else Processes(workers)
