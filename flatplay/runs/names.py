"""The names of a run directory's files and of the entries of its archives."""

from __future__ import annotations

import re
from pathlib import Path

CONFIG, STEPS, RESUME, SUMMARY = "config.yaml", "steps.jsonl", "resume.npz", "summary.json"
FINAL, ANIMATION, REWARDS, TRAJECTORY = "final.png", "animation.gif", "rewards.png", "trajectory.npz"
OUTPUTS = (CONFIG, STEPS, RESUME, SUMMARY, FINAL, ANIMATION, REWARDS, TRAJECTORY)
CACHE_DIR = "resume_cache"
CHUNK = re.compile(r"\d{6,}\.npz")  # resume_cache/<step>.npz
STATE_KEYS = ("step", "states", "actions", "valid", "icem_mean", "icem_elites", "icem_rng")
CACHE_KEYS = ("cache_keys", "cache_values")
TRAJECTORY_KEYS = ("states", "actions", "valid")


def is_run_dir(path: str | Path) -> bool:
    """A run directory: ``config.yaml`` and ``summary.json`` (finished) or ``steps.jsonl`` (running)."""
    d = Path(path)
    return (d / CONFIG).is_file() and ((d / SUMMARY).is_file() or (d / STEPS).is_file())
