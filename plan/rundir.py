"""Writing run directories (ARCHITECTURE "Run directories"): :class:`RunDir` starts a run fresh
or prepares it for ``--resume``, appends steps and resume states and writes the outputs, under the
lock that keeps one process per run directory (:func:`flatplay.atomic.folder_lock`).

The format itself (file names, readers, the validator) is :mod:`flatplay.runs`, below everything
that reads it; this module ties it to the planner's config: :func:`spec` is what a ``PlanConfig``
promises about its run directory, :func:`validate` checks a run directory against a config and
:func:`read_config` reads a run's config back as a ``PlanConfig``. The episode loop that decides
what to write is :meth:`plan.freeplay.FreePlay.run`.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any, ContextManager

import numpy as np
import yaml

from flatplay import atomic, runs
from flatplay.errors import ConfigError, FlatplayError
from flatplay.npz import refuse
from flatplay.runs import (ANIMATION, CACHE_DIR, CONFIG, FINAL, OUTPUTS, RESUME, REWARDS, STEPS, SUMMARY, TRAJECTORY,
                           Saved, read_steps)
from plan.config import LOGGING_KEYS, TERMS, PlanConfig, from_dict, to_dict
from plan.plots import plot_rewards, write_animation, write_png

__all__ = ["ANIMATION", "CACHE_DIR", "CONFIG", "FINAL", "LOCK_HINT", "OUTPUTS", "RESUME", "REWARDS", "STEPS",
           "SUMMARY", "TRAJECTORY", "RunDir", "Saved", "dump_config", "read_config", "read_steps", "spec",
           "term_names", "validate"]

LOCK_HINT = "; wait for it to end or choose another --out"


def dump_config(cfg: PlanConfig) -> str:
    return yaml.safe_dump(json.loads(json.dumps(to_dict(cfg))), sort_keys=False)


def term_names(cfg: PlanConfig) -> list[str]:
    """The reward terms a run of ``cfg`` records, in column order (enabled rows of TERMS)."""
    return [name for name in TERMS if getattr(cfg.reward, name).enabled]


def spec(cfg: PlanConfig) -> runs.RunSpec:
    """What a run directory of ``cfg`` must hold (:class:`flatplay.runs.RunSpec`)."""
    return runs.RunSpec(config=yaml.safe_load(dump_config(cfg)), defaults=yaml.safe_load(dump_config(PlanConfig())),
                        ignore=tuple(LOGGING_KEYS), max_steps=int(cfg.run.max_steps),
                        horizon=int(cfg.planner.horizon), cache=bool(cfg.run.cache), terms=tuple(term_names(cfg)))


def core_of(cfg: PlanConfig, file: Path) -> Any:
    """The env core of a config, refusing (naming ``file``) an env this install lacks."""
    return runs.core_of(to_dict(cfg), file)


def validate(path: str | Path, cfg: PlanConfig, core: Any = None) -> Saved | None:
    """:func:`flatplay.runs.validate` of run directory ``path`` against ``cfg`` (``core`` defaults to
    the config's env): what ``--resume`` continues, None when there is no run there."""
    path = Path(path)
    if (path / CONFIG).exists() and core is None:
        core = core_of(cfg, path / CONFIG)
    return runs.validate(path, spec(cfg), core)


def read_config(path: str | Path) -> PlanConfig:
    """The config a run directory was run with (its config.yaml), as a :class:`PlanConfig`."""
    data = runs.read_config_data(path)
    try:
        return from_dict(data)
    except (ConfigError, TypeError, ValueError) as e:
        raise refuse(Path(path) / CONFIG, f"does not hold a plan config ({e})") from None


# --- one run directory -------------------------------------------------------------------------------
class RunDir:
    """One run directory: start it fresh or read it back to resume, append steps and resume states,
    write the outputs."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.n_cached = 0  # score-cache entries already in resume_cache/

    def file(self, name: str) -> Path:
        return self.path / name

    def lock(self) -> ContextManager[Path]:
        """Hold the run directory for one process (:func:`flatplay.atomic.folder_lock`)."""
        return atomic.folder_lock(self.path, LOCK_HINT)

    # start / resume ----------------------------------------------------------------------------------
    def check(self, cfg: PlanConfig, resume: bool, overwrite: bool = False, core: Any = None) -> Saved | None:
        """Refuse (one line, writing nothing) a run directory another process holds, a fresh run
        over a directory that already holds one (unless ``overwrite``), and with ``resume`` a run
        directory :func:`validate` refuses. Returns what a resume would continue (None: a new run)."""
        atomic.check_unlocked(self.path, LOCK_HINT)
        return self._inspect(cfg, resume, overwrite, core)

    def _inspect(self, cfg: PlanConfig, resume: bool, overwrite: bool, core: Any) -> Saved | None:
        if overwrite:
            return None
        if not resume:
            if self.file(CONFIG).exists():
                raise FlatplayError(f"--out {self.path} already holds a run; pass --resume to continue it "
                                    f"or choose another --out")
            return None
        return validate(self.path, cfg, core)

    def prepare(self, cfg: PlanConfig, resume: bool, overwrite: bool = False, core: Any = None) -> Saved | None:
        """Call while holding :meth:`lock`. Removes what interrupted writes left (temp files; the
        lines and cache chunks of a step after the saved one), then returns the validated saved
        run, or writes the config of a fresh run (``overwrite``: after removing every output of an
        earlier run) and returns None."""
        saved = self._inspect(cfg, resume, overwrite, core)
        self.remove_temps()
        if saved is not None and saved.arrays is not None:
            if saved.summary is None:  # it goes on: drop what the interrupted step left
                for chunk in saved.later_chunks:
                    chunk.unlink()
                if saved.extra_steps:
                    self.write_steps(saved.records)
                self.n_cached = 0 if saved.cache is None else len(saved.cache["cache_keys"])
            return saved
        self.path.mkdir(parents=True, exist_ok=True)
        for name in OUTPUTS if overwrite else (STEPS, RESUME, SUMMARY):
            if self.file(name).exists():
                self.file(name).unlink()
        self._clear_cache()
        atomic.write_text(self.file(CONFIG), dump_config(cfg))
        return None

    def remove_temps(self) -> list[Path]:
        """Remove the temp files of interrupted atomic writes (the run directory and resume_cache/)."""
        return (atomic.remove_temps(self.path, OUTPUTS)
                + atomic.remove_temps(self.path / CACHE_DIR, ("[0-9]*.npz",)))

    def clear(self) -> None:
        """Remove every output of an earlier run."""
        for name in OUTPUTS:
            if self.file(name).exists():
                self.file(name).unlink()
        self._clear_cache()

    def _clear_cache(self) -> None:
        shutil.rmtree(self.path / CACHE_DIR, ignore_errors=True)

    def write_steps(self, records: list[dict[str, Any]]) -> None:
        """steps.jsonl holding exactly ``records``."""
        atomic.write_text(self.file(STEPS), "".join(json.dumps(r) + "\n" for r in records))

    def steps_upto(self, n: int) -> list[dict[str, Any]]:
        """The first ``n`` step records, rewriting steps.jsonl without any later (unsaved) lines."""
        records = read_steps(self.file(STEPS))[:n]
        self.write_steps(records)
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

    def saved_cache(self, step: int, n_terms: int | None = None, core: Any = None) -> dict[str, np.ndarray] | None:
        """The cache entries saved up to ``step`` (chunks of later, unfinished steps are ignored),
        checked as :func:`validate` does (``n_terms``/``core`` default to the run's config)."""
        if n_terms is None or core is None:
            cfg = read_config(self.path)
            n_terms = len(term_names(cfg)) if n_terms is None else n_terms
            core = core_of(cfg, self.file(CONFIG)) if core is None else core
        cache, _ = runs.check_cache(self.path / CACHE_DIR, step, n_terms, core)
        if cache is not None:
            self.n_cached = len(cache["cache_keys"])
        return cache

    # outputs -----------------------------------------------------------------------------------------
    def write_outputs(self, core: Any, states: np.ndarray, actions: np.ndarray, valid: np.ndarray,
                      records: list[dict[str, Any]], summary: dict[str, Any], animation_frames: int = 200,
                      animation_fps: int = 10) -> None:
        """The outputs of a finished run: trajectory.npz, final.png, animation.gif, rewards.png
        (``records`` from the initial state's on) and summary.json (last: it marks the run finished)."""
        atomic.write_npz(self.file(TRAJECTORY), states=states, actions=actions, valid=valid)
        write_png(self.file(FINAL), core.render(states[-1:])[0])
        write_animation(self.file(ANIMATION), core, states, animation_frames, animation_fps)
        plot_rewards(self.file(REWARDS), records, core, states)
        atomic.write_json(self.file(SUMMARY), summary)
