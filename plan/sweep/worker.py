"""One run of a sweep, as a worker (a local process or a Ray task) executes it.

The run is an ordinary ``flatplay plan`` run: :func:`run_trial` calls ``plan.cli.main(argv)`` with
the run's ``--config``, dotted overrides, ``--out`` and ``--resume``, so that a run directory that
holds an interrupted run (a killed worker, a retried Ray task, ``flatplay sweep --resume``)
continues from its last saved step and ends identical to an uninterrupted run. The plan's own
progress output is discarded (the sweep draws one bar); an exception propagates to the executor,
which records it as the run's error.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits

from flatplay.errors import FlatplayError
from flatplay.runs import SUMMARY
from plan.cli import main as plan_main


def run_trial(argv: list[str], out: str, threads: int = 1) -> dict[str, Any]:
    """Play one run into ``out`` and return ``{"summary": summary.json, "seconds": wall time}``.

    ``threads`` caps the BLAS/OpenMP thread pools of the run (the CPUs it was given).
    """
    t0 = time.perf_counter()
    with open(os.devnull, "w", encoding="utf-8") as sink, contextlib.redirect_stdout(sink), \
            contextlib.redirect_stderr(sink), threadpool_limits(limits=max(1, int(threads))):
        code = plan_main(list(argv))
    if code:
        raise FlatplayError(f"flatplay plan exited with status {code}")
    return {"summary": read_summary(Path(out)), "seconds": time.perf_counter() - t0}


def read_summary(run_dir: Path) -> dict[str, Any]:
    """A finished run's summary.json without its (long) final state."""
    summary = json.loads((run_dir / SUMMARY).read_text(encoding="utf-8"))
    summary.pop("final_state", None)
    return summary
