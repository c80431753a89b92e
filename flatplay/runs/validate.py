"""The one validator of a run directory (:func:`validate`): ``--resume`` calls it before the first
step. It refuses an inconsistent history with one :class:`~flatplay.errors.FlatplayError` that names
the file and the problem, and never writes.

What a run's config promises comes in as a :class:`RunSpec` (plain data), so the format does not
depend on the planner's config classes: :func:`plan.rundir.spec` makes one from a ``PlanConfig``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flatplay import atomic
from flatplay.errors import FlatplayError
from flatplay.npz import load_npz, refuse
from flatplay.runs.names import (CACHE_DIR, CACHE_KEYS, CHUNK, CONFIG, RESUME, STATE_KEYS, STEPS, SUMMARY, TRAJECTORY,
                                 TRAJECTORY_KEYS)
from flatplay.runs.read import _array, check_trajectory, need, read_text


@dataclass(frozen=True)
class RunSpec:
    """What a config promises about its run directory.

    ``config``: the resolved config as plain data (what config.yaml holds); ``defaults``: the config
    of all defaults (settings a saved file lacks count as these); ``ignore``: dotted settings not
    compared (logging); ``max_steps``, ``horizon`` (of the planner's memory), ``cache`` (resume_cache/
    is read), ``terms`` (reward terms in column order)."""

    config: dict[str, Any]
    defaults: dict[str, Any]
    ignore: tuple[str, ...]
    max_steps: int
    horizon: int
    cache: bool
    terms: tuple[str, ...]


@dataclass
class Saved:
    """A validated run directory that ``--resume`` continues (or finds finished).

    ``arrays``: resume.npz (None: the run wrote its config and nothing else yet); ``records``: the
    step records 1..step; ``cache``: ``{"cache_keys", "cache_values"}`` of the chunks up to step
    (with ``run.cache``); ``summary``: summary.json of a run that already finished (then nothing is
    written again). ``later_chunks`` / ``extra_steps``: what an interrupted step left beyond the
    saved step (dropped before the run goes on)."""

    step: int = 0
    arrays: dict[str, np.ndarray] | None = None
    records: list[dict[str, Any]] = field(default_factory=list)
    cache: dict[str, np.ndarray] | None = None
    summary: dict[str, Any] | None = None
    later_chunks: list[Path] = field(default_factory=list)
    extra_steps: bool = False


def first_difference(a: Any, b: Any, where: str = "", ignore: tuple[str, ...] = ()) -> str | None:
    """The dotted name of the first entry in which two nested configs differ (None if equal),
    skipping the dotted names in ``ignore``."""
    if where in ignore:
        return None
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            diff = first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else str(key), ignore)
            if diff is not None:
                return diff
        return None
    return None if a == b else where


def _with_defaults(saved: Any, defaults: Any) -> Any:
    """``saved`` with the entries it lacks taken from ``defaults`` (settings added after the run
    was saved, e.g. a reward term registered later, compare equal while they keep their default)."""
    if not (isinstance(saved, dict) and isinstance(defaults, dict)):
        return saved
    out = {k: _with_defaults(v, defaults.get(k)) for k, v in saved.items()}
    out.update({k: v for k, v in defaults.items() if k not in saved})
    return out


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


_NOT_JSON = object()


def _load_json(line: str) -> Any:
    try:
        return json.loads(line)
    except (json.JSONDecodeError, RecursionError):
        return _NOT_JSON


def check_config(path: Path, spec: RunSpec) -> None:
    """config.yaml must be readable and equal to ``spec.config`` (``spec.ignore`` aside; settings the
    file lacks count as their defaults)."""
    file = path / CONFIG
    try:
        saved = yaml.safe_load(read_text(file))
    except yaml.YAMLError:
        raise refuse(file, "is not readable YAML") from None
    need(isinstance(saved, dict), file, "does not hold a config mapping")
    diff = first_difference(spec.config, _with_defaults(saved, spec.defaults), ignore=spec.ignore)
    if diff is not None:
        raise FlatplayError(f"--resume: {path} was run with a different config ({diff} differs)")


def validate(path: str | Path, spec: RunSpec, core: Any) -> Saved | None:
    """Check everything ``--resume`` of run directory ``path`` would trust, before the first step, and
    return it (:class:`Saved`); None when there is no run to continue (no config.yaml and no run
    files: a new run starts). Writes nothing.

    Refused, naming the file: a config that is unreadable or differs; run files without a
    config.yaml; a resume.npz that is not a flatplay archive (truncated, random bytes, object
    arrays, a missing entry), whose step is impossible (negative, past max_steps or past the
    steps logged), whose arrays have the wrong shape or NaN, whose planner RNG state is garbage or
    whose states do not follow from their actions; a steps.jsonl that is missing, cut short,
    garbled, out of order, disagrees with resume.npz or holds more than one interrupted step's line
    after it; stray or damaged files in resume_cache/ (the temp files of interrupted writes are
    not stray: the next start removes them); a finished run whose summary.json or trajectory.npz
    is damaged or disagrees.
    """
    path = Path(path)
    if not (path / CONFIG).exists():
        present = [n for n in (RESUME, STEPS, SUMMARY, TRAJECTORY, CACHE_DIR) if (path / n).exists()]
        need(not present, path / CONFIG, f"is missing but the folder holds {present[0] if present else ''} "
                                         f"(not a run directory flatplay can resume)")
        return None
    check_config(path, spec)
    names = list(spec.terms)
    if not (path / RESUME).exists():
        present = [n for n in (SUMMARY, TRAJECTORY) if (path / n).exists()]
        need(not present, path / RESUME, f"is missing but the run has {present[0] if present else ''}")
        _check_no_steps(path / STEPS)
        return Saved()
    arrays = load_npz(path / RESUME, STATE_KEYS)
    step = _check_resume(path / RESUME, arrays, spec, core)
    saved = Saved(step=step, arrays=arrays)
    saved.records, saved.extra_steps = _check_steps(path / STEPS, step, arrays, names)
    if spec.cache:
        saved.cache, saved.later_chunks = check_cache(path / CACHE_DIR, step, len(names), core)
    if (path / SUMMARY).exists():
        saved.summary = _check_finished(path, saved, core)
    return saved


def _check_no_steps(file: Path) -> None:
    if file.exists():
        lines = file.read_text(encoding="utf-8", errors="replace").split("\n")[:-1]  # complete lines
        need(not lines, file, f"holds {len(lines)} step lines but {RESUME} is missing (deleted?)")


def _check_resume(file: Path, data: dict[str, np.ndarray], spec: RunSpec, core: Any) -> int:
    """The saved step, after checking every entry of resume.npz against the spec and the core."""
    raw = _array(file, data, "step", "iu", ())
    step = int(raw)
    need(0 <= step <= spec.max_steps, file, f"its step {step} is impossible (run.max_steps is {spec.max_steps})")
    d, a, h = core.state_dim, core.action_dim, spec.horizon
    states = _array(file, data, "states", "f", (step + 1, d), finite=True)
    actions = _array(file, data, "actions", "f", (step, a), finite=True)
    valid = _array(file, data, "valid", "b", (step,))
    _array(file, data, "icem_mean", "f", (h, a), finite=True)
    _array(file, data, "icem_elites", "f", (None, h, a), finite=True)
    _check_rng(file, _array(file, data, "icem_rng", "U", ()))
    if step:
        replayed, replayed_valid = core.step(states[:-1], actions)
        bad = np.flatnonzero(~np.isclose(replayed, states[1:], rtol=1e-9, atol=1e-9).all(axis=-1)
                             | (np.asarray(replayed_valid, dtype=bool) != valid))
        need(not len(bad), file, f"state {bad[0] + 1 if len(bad) else 0} does not follow from the state and action "
                                 f"before it (the history is inconsistent)")
    return step


def _check_rng(file: Path, text: np.ndarray) -> None:
    """The planner's RNG state: JSON of a bit generator state numpy accepts."""
    state = _load_json(str(text))
    generator = np.random.default_rng().bit_generator
    ok = isinstance(state, dict) and state.get("bit_generator") == type(generator).__name__
    if ok:
        try:
            generator.state = state
        except (ValueError, TypeError, KeyError, OverflowError):
            ok = False
    need(ok, file, "entry 'icem_rng' is not a planner random-generator state")


def _check_steps(file: Path, step: int, arrays: dict[str, np.ndarray],
                 names: list[str]) -> tuple[list[dict[str, Any]], bool]:
    """The records of steps 1..step (and whether an interrupted step left a line after them)."""
    if not file.exists():
        need(step == 0, file, f"is missing but {RESUME} is at step {step} (deleted?)")
        return [], False
    *lines, tail = read_text(file).split("\n")
    need(len(lines) >= step, file, f"holds {len(lines)} complete step lines but {RESUME} is at step {step} "
                                   f"(truncated?)")
    records = [_check_record(file, i + 1, lines[i], arrays, names) for i in range(step)]
    extra = lines[step:]
    need(len(extra) + bool(tail) <= 1, file, f"holds {len(extra) + bool(tail)} lines after step {step}, more than an "
                                             f"interrupted step leaves (written by two processes at once?)")
    if extra:
        rec = _load_json(extra[0])
        need(isinstance(rec, dict) and rec.get("step") == step + 1, file,
             f"line {step + 1} is not the record of step {step + 1} (garbled)")
    return records, bool(extra or tail)


def _check_record(file: Path, n: int, line: str, arrays: dict[str, np.ndarray], names: list[str]) -> dict[str, Any]:
    rec = _load_json(line)
    where = f"line {n}"
    need(isinstance(rec, dict), file, f"{where} is not a JSON record (garbled)")
    need(rec.get("step") == n, file, f"{where} is the record of step {rec.get('step')!r}, expected {n}")
    for key in ("terms", "weights"):
        values = rec.get(key)
        need(isinstance(values, dict) and list(values) == names and all(_number(v) for v in values.values()),
             file, f"{where}: {key!r} must hold a number for each of {names}")
    for key in ("reward", "seconds", "evaluations", "unique_evaluations"):
        need(_number(rec.get(key)), file, f"{where}: {key!r} must be a number")
    need(rec.get("top_class") is None or _number(rec.get("top_prob")), file, f"{where}: 'top_prob' must be a number")
    need(rec.get("valid") is bool(arrays["valid"][n - 1]), file, f"{where}: 'valid' disagrees with {RESUME}")
    action = rec.get("action")
    same = (isinstance(action, list) and all(_number(v) for v in action)
            and np.array_equal(np.asarray(action, dtype=np.float64), arrays["actions"][n - 1]))
    need(same, file, f"{where}: 'action' disagrees with {RESUME} (the history is inconsistent)")
    return rec


def check_cache(folder: Path, step: int, n_terms: int, core: Any) -> tuple[dict[str, np.ndarray] | None, list[Path]]:
    """The score-cache entries of the chunks up to ``step`` and the chunks of later (unfinished)
    steps; temp files of interrupted writes are skipped (the next start removes them)."""
    if not folder.exists():
        return None, []
    need(folder.is_dir(), folder, "is not a folder")
    chunks: dict[int, Path] = {}
    for p in sorted(folder.iterdir()):
        if atomic.is_temp(p, ("[0-9]*.npz",)):
            continue
        need(p.is_file() and CHUNK.fullmatch(p.name) is not None, p,
             f"is a stray file in {CACHE_DIR}/ (only <step>.npz score-cache chunks belong there)")
        chunks[int(p.stem)] = p
    width = len(core.key(np.zeros((1, core.state_dim)))[0].tobytes())
    parts = []
    for k in sorted(s for s in chunks if s <= step):
        file = chunks[k]
        part = load_npz(file, CACHE_KEYS)
        keys = _array(file, part, "cache_keys", "S", (None,))
        _array(file, part, "cache_values", "f", (len(keys), n_terms))
        need(not np.isnan(part["cache_values"]).any(), file, "entry 'cache_values' holds NaN")
        need(keys.dtype.itemsize <= width, file, f"entry 'cache_keys' holds keys longer than this env's ({width} bytes)")
        parts.append(part)
    later = [chunks[k] for k in sorted(chunks) if k > step]
    if not parts:
        return None, later
    size = max(part["cache_keys"].dtype.itemsize for part in parts)
    keys = np.concatenate([part["cache_keys"].astype(f"S{size}") for part in parts])
    need(len(np.unique(keys)) == len(keys), folder, "holds the same state in two chunks (the history is inconsistent)")
    return {"cache_keys": keys, "cache_values": np.concatenate([part["cache_values"] for part in parts])}, later


def _check_finished(path: Path, saved: Saved, core: Any) -> dict[str, Any]:
    """summary.json of a finished run, checked against resume.npz and trajectory.npz."""
    file = path / SUMMARY
    try:
        summary = json.loads(read_text(file))
    except (json.JSONDecodeError, RecursionError):
        raise refuse(file, "is not readable JSON") from None
    need(isinstance(summary, dict) and summary.get("steps") == saved.step, file,
         f"does not describe the {saved.step} steps in {RESUME}")
    need(all(_number(summary.get(k)) for k in ("reward", "seconds")), file, "lacks the final reward or the seconds")
    trajectory = check_trajectory(path, core)
    for key in TRAJECTORY_KEYS:
        need(np.array_equal(trajectory[key], saved.arrays[key]), path / TRAJECTORY,
             f"entry {key!r} disagrees with {RESUME}")
    return summary
