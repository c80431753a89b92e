"""Where the runs of a sweep execute: local worker processes, or tasks on a Ray cluster.

Both executors take the same :class:`Task` list and call ``on_done(task, result, error)`` once per
task as it finishes (``result`` from :func:`plan.sweep.worker.run_trial`, or the exception that
ended it). A failure never stops the others.

- :class:`LocalExecutor` (``--executor local``): ``workers`` spawned processes on this machine, no
  Ray. A worker that dies (SIGKILL, out of memory) breaks Python's process pool; the pool is made
  anew and the runs it held are resubmitted up to ``max_retries`` times. Every submission passes
  ``--resume``, so a resubmitted run continues from its run directory.
- :class:`RayExecutor` (``--executor ray``): ``ray.init(address=...)`` (a local Ray when no address
  is given, an existing cluster with ``auto`` or ``ray://HOST:10001``); each task requests
  ``resources.cpus`` CPUs and ``resources.gpus`` GPUs and is retried by Ray up to ``max_retries``
  times when its worker dies, resuming from its run directory. Run directories must be on a file
  system every node sees (the multi-node recipe in the README).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

from flatplay.errors import FlatplayError

OnDone = Callable[["Task", Optional[dict], Optional[BaseException]], None]


@dataclass(frozen=True)
class Task:
    index: int
    argv: tuple[str, ...]
    dir: Path
    threads: int = 1


class WorkerDied(FlatplayError):
    """A run's worker process died (killed or crashed) more often than max_retries allows."""


def threads_for(cpus: float) -> int:
    return max(1, math.ceil(cpus))


class LocalExecutor:
    """``workers`` worker processes on this machine (spawned, so no state leaks between runs
    except what each process imports once)."""

    name = "local"

    def __init__(self, workers: int, max_retries: int = 3):
        self.workers = max(1, int(workers))
        self.max_retries = max(0, int(max_retries))

    def describe(self) -> str:
        return f"local, {self.workers} worker process{'es' if self.workers != 1 else ''}"

    def run(self, tasks: list[Task], on_done: OnDone) -> None:
        import multiprocessing
        from collections import deque
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        from plan.sweep.worker import run_trial

        context = multiprocessing.get_context("spawn")
        queue = deque(tasks)
        deaths: dict[int, int] = {}
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
        inflight: dict[Any, Task] = {}
        try:
            while queue or inflight:
                while queue and len(inflight) < self.workers:
                    task = queue.popleft()
                    inflight[pool.submit(run_trial, list(task.argv), str(task.dir), task.threads)] = task
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                    # a worker died: every run the pool held fails with it; collect them all
                    done, _ = wait(list(inflight))
                    pool.shutdown(wait=True, cancel_futures=True)
                    pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
                retry = []
                for future in done:
                    task = inflight.pop(future)
                    error = future.exception()
                    if isinstance(error, BrokenProcessPool):
                        deaths[task.index] = deaths.get(task.index, 0) + 1
                        if deaths[task.index] <= self.max_retries:
                            retry.append(task)
                            continue
                        error = WorkerDied(f"its worker process died {deaths[task.index]} time(s) "
                                           f"(max_retries={self.max_retries})")
                    on_done(task, None if error is not None else future.result(), error)
                queue.extendleft(sorted(retry, key=lambda t: -t.index))
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def ray_module():
    """``ray``, or one line saying how to install it (an extra: the demo's setup leaves it out)."""
    try:
        import ray
    except ImportError:
        raise FlatplayError("--executor ray needs Ray, which is not installed here: pip install -e '.[ray]' "
                            "(or bash scripts/setup.sh dev)") from None
    return ray


class RayExecutor:
    """Ray tasks with per-task CPUs / GPU fraction and retries on worker death."""

    name = "ray"

    def __init__(self, address: str | None, cpus: float, gpus: float, max_retries: int = 3,
                 workers: int | None = None):
        self.address = address
        self.cpus, self.gpus = float(cpus), float(gpus)
        self.max_retries = max(0, int(max_retries))
        self.workers = workers

    def describe(self) -> str:
        where = self.address or "local Ray"
        return f"ray ({where}), {self.cpus:g} CPU{'s' if self.cpus != 1 else ''}" + \
            (f" + {self.gpus:g} GPU" if self.gpus else "") + " per run"

    def _init(self) -> bool:
        """Connect to (or start) Ray; True when this call started it (and should shut it down)."""
        ray = ray_module()

        if ray.is_initialized():
            return False
        if self.address:
            ray.init(address=self.address)
        else:
            num_cpus = None if self.workers is None else self.workers * self.cpus
            ray.init(num_cpus=num_cpus, include_dashboard=False)
        return True

    def _check_feasible(self, cluster: dict) -> None:
        """Refuse resources no node can give (Ray would keep such tasks pending for ever)."""
        for name, want in (("CPU", self.cpus), ("GPU", self.gpus)):
            have = float(cluster.get(name, 0.0))
            if want > have:
                raise FlatplayError(f"resources.{name.lower()}s={want:g} per run, but the Ray cluster has "
                                    f"{have:g} {name}s in all")

    def run(self, tasks: list[Task], on_done: OnDone) -> None:
        ray = ray_module()
        from ray.exceptions import RayError, RayTaskError

        from plan.sweep.worker import run_trial

        started = self._init()
        try:
            self._check_feasible(ray.cluster_resources())
            remote = ray.remote(run_trial).options(num_cpus=self.cpus, num_gpus=self.gpus,
                                                   max_retries=self.max_retries)
            pending = {remote.remote(list(t.argv), str(t.dir), t.threads): t for t in tasks}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except RayTaskError as e:  # the run raised: report its own exception
                        cause = e.cause if isinstance(e.cause, BaseException) else e
                        on_done(task, None, cause)
                    except RayError as e:  # worker died max_retries + 1 times, node lost, ...
                        on_done(task, None, e)
                    else:
                        on_done(task, result, None)
        finally:
            if started:
                ray.shutdown()


def make_executor(kind: str, *, workers: int | None, address: str | None, cpus: float, gpus: float,
                  max_retries: int):
    """The executor for ``--executor``; local workers default to the CPUs of this machine divided
    by ``resources.cpus``."""
    import importlib.util
    import os

    if kind == "ray":
        if importlib.util.find_spec("ray") is None:
            raise FlatplayError("--executor ray needs Ray: pip install 'flatplay[ray]' (or 'ray[default]')")
        return RayExecutor(address, cpus, gpus, max_retries, workers)
    if address:
        raise FlatplayError("--address is for --executor ray; drop it or pass --executor ray")
    if workers is None:
        workers = max(1, int((os.cpu_count() or 1) // max(cpus, 1e-9)))
    return LocalExecutor(workers, max_retries)
