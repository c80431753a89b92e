"""Run directories (ARCHITECTURE "Run directories"): the files a free-play run leaves behind, their
validator, and the lock that keeps one process per run directory.

This module only persists, checks and reads; the episode loop that decides what to write is
:meth:`plan.freeplay.FreePlay.run`. ``runs/<name>/`` holds ``config.yaml`` (the resolved config),
``steps.jsonl`` (one line per env step), ``resume.npz`` (rewritten atomically after every step:
history, planner memory with its RNG state) with ``resume_cache/<step>.npz`` (the score-cache
entries each step added, with ``run.cache``), and at the end ``final.png``, ``animation.gif``,
``rewards.png``, ``summary.json`` and ``trajectory.npz`` (``states [T+1, D]``, ``actions [T, A]``,
``valid [T]``). Every file goes through :mod:`flatplay.atomic`; ``.flatplay.lock`` is the lock
file (:func:`flatplay.atomic.folder_lock`).

:func:`validate` is the one validator of a run directory: ``--resume`` calls it before the first
step and post hoc readers (:func:`read_config`, :func:`read_trajectory`) use its checks. It refuses
an inconsistent history with one :class:`~flatplay.errors.FlatplayError` that names the file and
the problem, and never writes.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ContextManager

import numpy as np
import yaml

from flatplay import atomic
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.npz import load_npz, refuse
from plan.config import LOGGING_KEYS, TERMS, PlanConfig, from_dict, to_dict
from plan.plots import plot_rewards, write_animation, write_png

CONFIG, STEPS, RESUME, SUMMARY = "config.yaml", "steps.jsonl", "resume.npz", "summary.json"
FINAL, ANIMATION, REWARDS, TRAJECTORY = "final.png", "animation.gif", "rewards.png", "trajectory.npz"
OUTPUTS = (CONFIG, STEPS, RESUME, SUMMARY, FINAL, ANIMATION, REWARDS, TRAJECTORY)
CACHE_DIR = "resume_cache"
CHUNK = re.compile(r"\d{6,}\.npz")  # resume_cache/<step>.npz
STATE_KEYS = ("step", "states", "actions", "valid", "icem_mean", "icem_elites", "icem_rng")
CACHE_KEYS = ("cache_keys", "cache_values")
TRAJECTORY_KEYS = ("states", "actions", "valid")
LOCK_HINT = "; wait for it to end or choose another --out"


def dump_config(cfg: PlanConfig) -> str:
    return yaml.safe_dump(json.loads(json.dumps(to_dict(cfg))), sort_keys=False)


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


def read_steps(path: Path) -> list[dict[str, Any]]:
    """The records of steps.jsonl, leniently (for plots and viewers); a partial last line (a crash
    mid-write) is skipped. :func:`validate` is the strict reader."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return records


# --- the validator ---------------------------------------------------------------------------------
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


def _need(condition: bool, file: Path, problem: str) -> None:
    if not condition:
        raise refuse(file, problem)


def _array(file: Path, data: dict[str, np.ndarray], key: str, kinds: str, shape: tuple[int | None, ...],
           finite: bool = False) -> np.ndarray:
    """``data[key]`` if its dtype kind is one of ``kinds`` and its shape matches (None: any)."""
    value = data[key]
    _need(value.dtype.kind in kinds, file, f"entry {key!r} has dtype {value.dtype}, not the one flatplay writes")
    ok = value.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, value.shape))
    want = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"
    _need(ok, file, f"entry {key!r} has shape {list(value.shape)}, expected {want}")
    if finite:
        _need(bool(np.isfinite(value).all()), file, f"entry {key!r} holds NaN or infinite values")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def _load_json(file: Path, line: str) -> Any:
    try:
        return json.loads(line)
    except (json.JSONDecodeError, RecursionError):
        return _NOT_JSON


_NOT_JSON = object()


def term_names(cfg: PlanConfig) -> list[str]:
    """The reward terms a run of ``cfg`` records, in column order (enabled rows of TERMS)."""
    return [name for name in TERMS if getattr(cfg.reward, name).enabled]


def core_of(cfg: PlanConfig, file: Path) -> Any:
    """The env core of a saved config, refusing (naming ``file``) an env this install lacks."""
    try:
        return make_core(cfg.env.name, **(cfg.env.params or {}))
    except (ConfigError, TypeError) as e:
        raise refuse(file, f"its env cannot be built here ({e})") from None


def check_config(path: Path, cfg: PlanConfig) -> None:
    """config.yaml must be readable and equal to ``cfg`` (settings of :data:`LOGGING_KEYS` aside;
    settings the file lacks count as their defaults)."""
    file = path / CONFIG
    try:
        saved = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise refuse(file, "is not readable YAML") from None
    _need(isinstance(saved, dict), file, "does not hold a config mapping")
    current = yaml.safe_load(dump_config(cfg))
    defaults = yaml.safe_load(dump_config(PlanConfig()))
    diff = first_difference(current, _with_defaults(saved, defaults), ignore=LOGGING_KEYS)
    if diff is not None:
        raise FlatplayError(f"--resume: {path} was run with a different config ({diff} differs)")


def validate(path: str | Path, cfg: PlanConfig, core: Any = None) -> Saved | None:
    """Check everything ``--resume`` of run directory ``path`` with ``cfg`` would trust, before the
    first step, and return it (:class:`Saved`); None when there is no run to continue (no
    config.yaml and no run files: a new run starts). Writes nothing.

    Refused, naming the file: a config that is unreadable or differs; run files without a
    config.yaml; a resume.npz that is not a flatplay archive (truncated, random bytes, object
    arrays, a missing entry), whose step is impossible (negative, past run.max_steps or past the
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
        _need(not present, path / CONFIG, f"is missing but the folder holds {present[0] if present else ''} "
                                          f"(not a run directory flatplay can resume)")
        return None
    check_config(path, cfg)
    core = core if core is not None else core_of(cfg, path / CONFIG)
    names = term_names(cfg)
    if not (path / RESUME).exists():
        present = [n for n in (SUMMARY, TRAJECTORY) if (path / n).exists()]
        _need(not present, path / RESUME, f"is missing but the run has {present[0] if present else ''}")
        _check_no_steps(path / STEPS)
        return Saved()
    arrays = load_npz(path / RESUME, STATE_KEYS)
    step = _check_resume(path / RESUME, arrays, cfg, core)
    saved = Saved(step=step, arrays=arrays)
    saved.records, saved.extra_steps = _check_steps(path / STEPS, step, arrays, names)
    if cfg.run.cache:
        saved.cache, saved.later_chunks = _check_cache(path / CACHE_DIR, step, len(names), core)
    if (path / SUMMARY).exists():
        saved.summary = _check_finished(path, saved, core)
    return saved


def _check_no_steps(file: Path) -> None:
    if file.exists():
        lines = file.read_text(encoding="utf-8", errors="replace").split("\n")[:-1]  # complete lines
        _need(not lines, file, f"holds {len(lines)} step lines but {RESUME} is missing (deleted?)")


def _check_resume(file: Path, data: dict[str, np.ndarray], cfg: PlanConfig, core: Any) -> int:
    """The saved step, after checking every entry of resume.npz against the config and the core."""
    raw = _array(file, data, "step", "iu", ())
    step = int(raw)
    _need(0 <= step <= cfg.run.max_steps, file, f"its step {step} is impossible (run.max_steps is {cfg.run.max_steps})")
    d, a, h = core.state_dim, core.action_dim, cfg.planner.horizon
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
        _need(not len(bad), file, f"state {bad[0] + 1 if len(bad) else 0} does not follow from the state and action "
                                  f"before it (the history is inconsistent)")
    return step


def _check_rng(file: Path, text: np.ndarray) -> None:
    """The planner's RNG state: JSON of a bit generator state numpy accepts."""
    state = _load_json(file, str(text))
    generator = np.random.default_rng().bit_generator
    ok = isinstance(state, dict) and state.get("bit_generator") == type(generator).__name__
    if ok:
        try:
            generator.state = state
        except (ValueError, TypeError, KeyError, OverflowError):
            ok = False
    _need(ok, file, "entry 'icem_rng' is not a planner random-generator state")


def _check_steps(file: Path, step: int, arrays: dict[str, np.ndarray],
                 names: list[str]) -> tuple[list[dict[str, Any]], bool]:
    """The records of steps 1..step (and whether an interrupted step left a line after them)."""
    if not file.exists():
        _need(step == 0, file, f"is missing but {RESUME} is at step {step} (deleted?)")
        return [], False
    try:
        text = file.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise refuse(file, "is not UTF-8 text (garbled)") from None
    *lines, tail = text.split("\n")
    _need(len(lines) >= step, file, f"holds {len(lines)} complete step lines but {RESUME} is at step {step} "
                                    f"(truncated?)")
    records = [_check_record(file, i + 1, lines[i], arrays, names) for i in range(step)]
    extra = lines[step:]
    _need(len(extra) + bool(tail) <= 1, file, f"holds {len(extra) + bool(tail)} lines after step {step}, more than an "
                                              f"interrupted step leaves (written by two processes at once?)")
    if extra:
        rec = _load_json(file, extra[0])
        _need(isinstance(rec, dict) and rec.get("step") == step + 1, file,
              f"line {step + 1} is not the record of step {step + 1} (garbled)")
    return records, bool(extra or tail)


def _check_record(file: Path, n: int, line: str, arrays: dict[str, np.ndarray], names: list[str]) -> dict[str, Any]:
    rec = _load_json(file, line)
    where = f"line {n}"
    _need(isinstance(rec, dict), file, f"{where} is not a JSON record (garbled)")
    _need(rec.get("step") == n, file, f"{where} is the record of step {rec.get('step')!r}, expected {n}")
    for key in ("terms", "weights"):
        values = rec.get(key)
        _need(isinstance(values, dict) and list(values) == names and all(_number(v) for v in values.values()),
              file, f"{where}: {key!r} must hold a number for each of {names}")
    for key in ("reward", "seconds", "evaluations", "unique_evaluations"):
        _need(_number(rec.get(key)), file, f"{where}: {key!r} must be a number")
    _need(rec.get("top_class") is None or _number(rec.get("top_prob")), file, f"{where}: 'top_prob' must be a number")
    _need(rec.get("valid") is bool(arrays["valid"][n - 1]), file, f"{where}: 'valid' disagrees with {RESUME}")
    action = rec.get("action")
    same = (isinstance(action, list) and all(_number(v) for v in action)
            and np.array_equal(np.asarray(action, dtype=np.float64), arrays["actions"][n - 1]))
    _need(same, file, f"{where}: 'action' disagrees with {RESUME} (the history is inconsistent)")
    return rec


def _check_cache(folder: Path, step: int, n_terms: int, core: Any) -> tuple[dict[str, np.ndarray] | None, list[Path]]:
    """The score-cache entries of the chunks up to ``step`` and the chunks of later (unfinished)
    steps; temp files of interrupted writes are skipped (the next start removes them)."""
    if not folder.exists():
        return None, []
    _need(folder.is_dir(), folder, "is not a folder")
    chunks: dict[int, Path] = {}
    for p in sorted(folder.iterdir()):
        if atomic.is_temp(p, ("[0-9]*.npz",)):
            continue
        _need(p.is_file() and CHUNK.fullmatch(p.name) is not None, p,
              f"is a stray file in {CACHE_DIR}/ (only <step>.npz score-cache chunks belong there)")
        chunks[int(p.stem)] = p
    width = len(core.key(np.zeros((1, core.state_dim)))[0].tobytes())
    parts = []
    for k in sorted(s for s in chunks if s <= step):
        file = chunks[k]
        part = load_npz(file, CACHE_KEYS)
        keys = _array(file, part, "cache_keys", "S", (None,))
        _array(file, part, "cache_values", "f", (len(keys), n_terms))
        _need(not np.isnan(part["cache_values"]).any(), file, "entry 'cache_values' holds NaN")
        _need(keys.dtype.itemsize <= width, file, f"entry 'cache_keys' holds keys longer than this env's ({width} bytes)")
        parts.append(part)
    later = [chunks[k] for k in sorted(chunks) if k > step]
    if not parts:
        return None, later
    size = max(part["cache_keys"].dtype.itemsize for part in parts)
    keys = np.concatenate([part["cache_keys"].astype(f"S{size}") for part in parts])
    _need(len(np.unique(keys)) == len(keys), folder, "holds the same state in two chunks (the history is inconsistent)")
    return {"cache_keys": keys, "cache_values": np.concatenate([part["cache_values"] for part in parts])}, later


def _check_finished(path: Path, saved: Saved, core: Any) -> dict[str, Any]:
    """summary.json of a finished run, checked against resume.npz and trajectory.npz."""
    file = path / SUMMARY
    try:
        summary = json.loads(file.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, RecursionError, UnicodeDecodeError):
        raise refuse(file, "is not readable JSON") from None
    _need(isinstance(summary, dict) and summary.get("steps") == saved.step, file,
          f"does not describe the {saved.step} steps in {RESUME}")
    _need(all(_number(summary.get(k)) for k in ("reward", "seconds")), file, "lacks the final reward or the seconds")
    trajectory = check_trajectory(path, core)
    for key in TRAJECTORY_KEYS:
        _need(np.array_equal(trajectory[key], saved.arrays[key]), path / TRAJECTORY,
              f"entry {key!r} disagrees with {RESUME}")
    return summary


def check_trajectory(path: Path, core: Any) -> dict[str, np.ndarray]:
    """trajectory.npz: ``states [T+1, D]`` (at least one, all finite), ``actions [T, A]``,
    ``valid [T]`` of ``core``'s sizes."""
    file = Path(path) / TRAJECTORY
    data = load_npz(file, TRAJECTORY_KEYS)
    states = data["states"]
    _need(states.ndim == 2 and states.shape[0] >= 1, file, f"holds no states (shape {list(states.shape)})")
    states = _array(file, data, "states", "f", (None, core.state_dim), finite=True)
    t = len(states) - 1
    return {"states": states, "actions": _array(file, data, "actions", "f", (t, core.action_dim), finite=True),
            "valid": _array(file, data, "valid", "b", (t,))}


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
        cache, _ = _check_cache(self.path / CACHE_DIR, step, n_terms, core)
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


# --- post hoc readers ------------------------------------------------------------------------------
def read_config(path: str | Path) -> PlanConfig:
    """The config a run directory was run with (its config.yaml), as a :class:`PlanConfig`."""
    file = Path(path) / CONFIG
    check(file.is_file(), f"{str(path)!r} is not a run directory (it has no {CONFIG})", FlatplayError)
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise refuse(file, "is not readable YAML") from None
    try:
        return from_dict(data)
    except (ConfigError, TypeError, ValueError) as e:
        raise refuse(file, f"does not hold a plan config ({e})") from None


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """``{"states": [T+1, D], "actions": [T, A], "valid": [T]}`` of a finished run directory, checked
    against its config's env (:func:`check_trajectory`)."""
    path = Path(path)
    check((path / TRAJECTORY).is_file(), f"run {str(path)!r} has no {TRAJECTORY} (it did not finish)", FlatplayError)
    cfg = read_config(path)
    return check_trajectory(path, core_of(cfg, path / CONFIG))
