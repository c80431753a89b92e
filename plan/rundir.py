"""Run directories (ARCHITECTURE "Run directories"): the files a free-play run leaves behind.

This module only persists and reads; the episode loop that decides what to write is
:meth:`plan.freeplay.FreePlay.run`. ``runs/<name>/`` holds ``config.yaml`` (the resolved config),
``steps.jsonl`` (one line per env step), ``resume.npz`` (rewritten atomically after every step:
history, planner memory with its RNG state) with ``resume_cache/<step>.npz`` (the score-cache
entries each step added, with ``run.cache``), and at the end ``final.png``, ``animation.gif``,
``rewards.png``, ``summary.json`` and ``trajectory.npz`` (``states [T+1, D]``, ``actions [T, A]``,
``valid [T]``). Every file goes through :mod:`flatplay.atomic`; :func:`read_config`,
:func:`read_steps` and :func:`read_trajectory` read a run directory back (post hoc analyses).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flatplay import atomic
from flatplay.errors import FlatplayError, check
from plan.config import PlanConfig, from_dict, to_dict
from plan.plots import plot_rewards, write_animation, write_png

CONFIG, STEPS, RESUME, SUMMARY = "config.yaml", "steps.jsonl", "resume.npz", "summary.json"
FINAL, ANIMATION, REWARDS, TRAJECTORY = "final.png", "animation.gif", "rewards.png", "trajectory.npz"
OUTPUTS = (CONFIG, STEPS, RESUME, SUMMARY, FINAL, ANIMATION, REWARDS, TRAJECTORY)
CACHE_DIR = "resume_cache"


def dump_config(cfg: PlanConfig) -> str:
    return yaml.safe_dump(json.loads(json.dumps(to_dict(cfg))), sort_keys=False)


def first_difference(a: Any, b: Any, where: str = "") -> str | None:
    """The dotted name of the first entry in which two nested configs differ (None if equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            diff = first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else str(key))
            if diff is not None:
                return diff
        return None
    return None if a == b else where


def read_steps(path: Path) -> list[dict[str, Any]]:
    """The records of steps.jsonl; a partial last line (a crash mid-write) is skipped."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return records


class RunDir:
    """One run directory: start it fresh or read it back to resume, append steps and resume states,
    write the outputs."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.n_cached = 0  # score-cache entries already in resume_cache/

    def file(self, name: str) -> Path:
        return self.path / name

    # start / resume ----------------------------------------------------------------------------------
    def check(self, cfg: PlanConfig, resume: bool) -> None:
        """Refuse (one line) to resume a run directory whose config differs, and to start a fresh
        run over a directory that already holds one. Writes nothing."""
        if not self.file(CONFIG).exists():
            return
        if not resume:
            raise FlatplayError(f"--out {self.path} already holds a run; pass --resume to continue it "
                                f"or choose another --out")
        try:
            saved = yaml.safe_load(self.file(CONFIG).read_text(encoding="utf-8"))
        except yaml.YAMLError:
            raise FlatplayError(f"--resume: {self.file(CONFIG)} is not readable YAML") from None
        diff = first_difference(yaml.safe_load(dump_config(cfg)), saved)
        if diff is not None:
            raise FlatplayError(f"--resume: {self.path} was run with a different config ({diff} differs)")

    def prepare(self, cfg: PlanConfig, resume: bool) -> dict[str, Any] | None:
        """Write the config of a fresh run, or (``resume``) check it and return the saved state."""
        self.check(cfg, resume)
        text = dump_config(cfg)
        if resume and self.file(CONFIG).exists():
            if not self.file(RESUME).exists():
                return None
            with np.load(self.file(RESUME), allow_pickle=False) as data:
                return {k: data[k] for k in data.files}
        self.path.mkdir(parents=True, exist_ok=True)
        for name in (STEPS, RESUME, SUMMARY):
            if self.file(name).exists():
                self.file(name).unlink()
        self._clear_cache()
        atomic.write_text(self.file(CONFIG), text)
        return None

    def clear(self) -> None:
        """Remove every output of an earlier run (what `flatplay demo` does before it starts)."""
        for name in OUTPUTS:
            if self.file(name).exists():
                self.file(name).unlink()
        self._clear_cache()

    def _clear_cache(self) -> None:
        shutil.rmtree(self.path / CACHE_DIR, ignore_errors=True)

    def steps_upto(self, n: int) -> list[dict[str, Any]]:
        """The first ``n`` step records, rewriting steps.jsonl without any later (unsaved) lines."""
        records = read_steps(self.file(STEPS))[:n]
        atomic.write_text(self.file(STEPS), "".join(json.dumps(r) + "\n" for r in records))
        return records

    # per step ----------------------------------------------------------------------------------------
    def append_step(self, record: dict[str, Any]) -> None:
        """Append one step's line to steps.jsonl."""
        atomic.append_line(self.file(STEPS), json.dumps(record))

    def save(self, step: int, state: dict[str, np.ndarray], cache_chunk: dict[str, np.ndarray] | None = None) -> None:
        """The resume state of ``step``. The score cache only grows, so each step passes just its new
        entries (``cache_keys``, ``cache_values``; :attr:`n_cached` are already here), written to
        ``resume_cache/<step>.npz`` before ``resume.npz``, which names the step: rewriting the whole
        cache every step would cost time quadratic in the run length."""
        if cache_chunk is not None and len(cache_chunk["cache_keys"]):
            atomic.write_npz(self.path / CACHE_DIR / f"{step:06d}.npz", **cache_chunk)
            self.n_cached += len(cache_chunk["cache_keys"])
        atomic.write_npz(self.file(RESUME), **state)

    def saved_cache(self, step: int) -> dict[str, np.ndarray] | None:
        """The cache entries saved up to ``step`` (chunks of later, unfinished steps are ignored)."""
        chunks = sorted(p for p in (self.path / CACHE_DIR).glob("*.npz") if int(p.stem) <= step)
        if not chunks:
            return None
        parts = [dict(np.load(p, allow_pickle=False)) for p in chunks]
        width = max(part["cache_keys"].dtype.itemsize for part in parts)
        keys = np.concatenate([part["cache_keys"].astype(f"S{width}") for part in parts])
        self.n_cached = len(keys)
        return {"cache_keys": keys, "cache_values": np.concatenate([part["cache_values"] for part in parts])}

    # outputs -----------------------------------------------------------------------------------------
    def write_outputs(self, core: Any, states: np.ndarray, actions: np.ndarray, valid: np.ndarray,
                      records: list[dict[str, Any]], summary: dict[str, Any], animation_frames: int = 200,
                      animation_fps: int = 10) -> None:
        """The outputs of a finished run: trajectory.npz, final.png, animation.gif, rewards.png
        (``records`` from the initial state's on) and summary.json."""
        atomic.write_npz(self.file(TRAJECTORY), states=states, actions=actions, valid=valid)
        write_png(self.file(FINAL), core.render(states[-1:])[0])
        write_animation(self.file(ANIMATION), core, states, animation_frames, animation_fps)
        plot_rewards(self.file(REWARDS), records, core, states)
        atomic.write_json(self.file(SUMMARY), summary)


def read_config(path: str | Path) -> PlanConfig:
    """The config a run directory was run with (its config.yaml), as a :class:`PlanConfig`."""
    file = Path(path) / CONFIG
    check(file.is_file(), f"{str(path)!r} is not a run directory (it has no {CONFIG})", FlatplayError)
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except yaml.YAMLError:
        raise FlatplayError(f"{file} is not readable YAML") from None
    return from_dict(data)


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """``{"states": [T+1, D], "actions": [T, A], "valid": [T]}`` of a finished run directory."""
    file = Path(path) / TRAJECTORY
    check(file.is_file(), f"run {str(path)!r} has no {TRAJECTORY} (it did not finish)", FlatplayError)
    with np.load(file, allow_pickle=False) as data:
        return {k: data[k] for k in ("states", "actions", "valid")}
