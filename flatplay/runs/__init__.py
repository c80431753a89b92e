"""The run directory's format (ARCHITECTURE "Run directories"): its file names, its readers and its
validator: what ``flatplay judge``, ``compare``, ``view`` and ``plan --resume`` all read. The planner
writes run directories (:class:`plan.rundir.RunDir`); nothing here writes.

``runs/<name>/`` holds ``config.yaml`` (the resolved config), ``steps.jsonl`` (one line per env
step), ``resume.npz`` (history and planner memory, rewritten after every step) with
``resume_cache/<step>.npz`` (the score-cache entries each step added), and at the end
``final.png``, ``animation.gif``, ``rewards.png``, ``summary.json`` and ``trajectory.npz``
(``states [T+1, D]``, ``actions [T, A]``, ``valid [T]``).

- :mod:`flatplay.runs.read`: lenient and strict readers for post hoc use (judge, compare, view);
- :mod:`flatplay.runs.validate`: :func:`validate`, the one validator ``--resume`` trusts, against a
  :class:`RunSpec` (what the config promises: steps, horizon, terms, cache).
"""

from flatplay.runs.names import (ANIMATION, CACHE_DIR, CACHE_KEYS, CHUNK, CONFIG, FINAL, OUTPUTS, RESUME, REWARDS,
                                 STATE_KEYS, STEPS, SUMMARY, TRAJECTORY, TRAJECTORY_KEYS, is_run_dir)
from flatplay.runs.read import (check_trajectory, core_of, read_config_data, read_states, read_steps, read_summary,
                                read_trajectory, run_core)
from flatplay.runs.validate import RunSpec, Saved, check_cache, first_difference, validate

__all__ = ["ANIMATION", "CACHE_DIR", "CACHE_KEYS", "CHUNK", "CONFIG", "FINAL", "OUTPUTS", "RESUME", "REWARDS",
           "STATE_KEYS", "STEPS", "SUMMARY", "TRAJECTORY", "TRAJECTORY_KEYS", "RunSpec", "Saved", "check_cache",
           "check_trajectory", "core_of", "first_difference", "is_run_dir", "read_config_data", "read_states",
           "read_steps", "read_summary", "read_trajectory", "run_core", "validate"]
