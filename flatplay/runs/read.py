"""Readers of a run directory for post hoc use (judge, compare, view): each file either read or
refused with one :class:`~flatplay.errors.FlatplayError` naming it (:func:`flatplay.npz.refuse`).

The config is read as plain data (the planner's :func:`plan.rundir.read_config` turns it into a
``PlanConfig``); its ``env`` section rebuilds the env core (:func:`core_of`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.npz import load_npz, refuse
from flatplay.runs.names import CONFIG, RESUME, SUMMARY, TRAJECTORY, TRAJECTORY_KEYS


def need(condition: bool, file: Path, problem: str) -> None:
    """Refuse ``file`` with ``problem`` unless ``condition`` holds."""
    if not condition:
        raise refuse(file, problem)


def read_text(file: Path) -> str:
    """A text file of the run, refused when it is not UTF-8 or not a readable file."""
    try:
        return file.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise refuse(file, "is not UTF-8 text (garbled)") from None
    except IsADirectoryError:
        raise refuse(file, "is a folder, not a file") from None
    except OSError as e:
        raise refuse(file, f"cannot be read ({e.strerror or e})") from None


def read_steps(path: Path, strict: bool = False) -> list[dict[str, Any]]:
    """The records of steps.jsonl. Leniently (plots, the planner's own reads) a missing file is no
    records, and the first line that is not a JSON record ends the list (a crash mid-write leaves a
    partial last line). ``strict`` (post hoc readers that must say what they could not read) refuses
    a missing file, text that is not UTF-8 and any garbled line but an unterminated last one.
    :func:`flatplay.runs.validate` is the strict reader ``--resume`` trusts."""
    path = Path(path)
    if not path.is_file():
        need(not strict, path, "is missing" if not path.exists() else "is not a file")
        return []
    text = read_text(path) if strict else path.read_text(encoding="utf-8", errors="replace")
    lines = text.split("\n")
    records = []
    for n, line in enumerate(lines, 1):
        if not line and n == len(lines):
            break
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            record = None
        if not isinstance(record, dict):
            need(not strict or n == len(lines), path, f"line {n} is not a JSON record (garbled)")
            break
        records.append(record)
    return records


def read_summary(path: str | Path) -> dict[str, Any] | None:
    """summary.json of a run directory (None when the run has none: it did not finish); a file that
    is not a JSON object is refused."""
    file = Path(path) / SUMMARY
    if not file.exists():
        return None
    try:
        summary = json.loads(read_text(file))
    except (json.JSONDecodeError, RecursionError):
        raise refuse(file, "is not readable JSON") from None
    need(isinstance(summary, dict), file, "does not hold a JSON object")
    return summary


def read_config_data(path: str | Path) -> dict[str, Any]:
    """config.yaml of a run directory as plain data (a mapping)."""
    file = Path(path) / CONFIG
    check(file.is_file(), f"{str(path)!r} is not a run directory (it has no {CONFIG})", FlatplayError)
    try:
        data = yaml.safe_load(read_text(file))
    except yaml.YAMLError:
        raise refuse(file, "is not readable YAML") from None
    need(isinstance(data, dict), file, "does not hold a config mapping")
    return data


def core_of(config: Mapping[str, Any], file: Path) -> Any:
    """The env core of a run's config data (its ``env: {name, params}``), refusing (naming ``file``)
    an env section that is missing or an env this install cannot build."""
    env = config.get("env") if isinstance(config, Mapping) else None
    name = env.get("name") if isinstance(env, Mapping) else None
    need(isinstance(name, str) and bool(name), file, "has no env.name")
    params = env.get("params") or {}
    need(isinstance(params, Mapping), file, "env.params is not a mapping")
    try:
        return make_core(name, **params)
    except (ConfigError, TypeError) as e:
        raise refuse(file, f"its env cannot be built here ({e})") from None


def run_core(path: str | Path) -> Any:
    """The env core a run directory was played in (from its config.yaml)."""
    return core_of(read_config_data(path), Path(path) / CONFIG)


def _array(file: Path, data: dict[str, np.ndarray], key: str, kinds: str, shape: tuple[int | None, ...],
           finite: bool = False) -> np.ndarray:
    """``data[key]`` if its dtype kind is one of ``kinds`` and its shape matches (None: any)."""
    value = data[key]
    need(value.dtype.kind in kinds, file, f"entry {key!r} has dtype {value.dtype}, not the one flatplay writes")
    ok = value.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, value.shape))
    want = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"
    need(ok, file, f"entry {key!r} has shape {list(value.shape)}, expected {want}")
    if finite:
        need(bool(np.isfinite(value).all()), file, f"entry {key!r} holds NaN or infinite values")
    return value


def check_trajectory(path: Path, core: Any) -> dict[str, np.ndarray]:
    """trajectory.npz: ``states [T+1, D]`` (at least one, all finite), ``actions [T, A]``,
    ``valid [T]`` of ``core``'s sizes."""
    file = Path(path) / TRAJECTORY
    data = load_npz(file, TRAJECTORY_KEYS)
    states = data["states"]
    need(states.ndim == 2 and states.shape[0] >= 1, file, f"holds no states (shape {list(states.shape)})")
    states = _array(file, data, "states", "f", (None, core.state_dim), finite=True)
    t = len(states) - 1
    return {"states": states, "actions": _array(file, data, "actions", "f", (t, core.action_dim), finite=True),
            "valid": _array(file, data, "valid", "b", (t,))}


def read_trajectory(path: str | Path, core: Any = None) -> dict[str, np.ndarray]:
    """``{"states": [T+1, D], "actions": [T, A], "valid": [T]}`` of a finished run directory, checked
    against ``core`` (default: its config's env; :func:`check_trajectory`)."""
    path = Path(path)
    check((path / TRAJECTORY).is_file(), f"run {str(path)!r} has no {TRAJECTORY} (it did not finish)", FlatplayError)
    return check_trajectory(path, run_core(path) if core is None else core)


def read_states(path: str | Path, core: Any) -> np.ndarray | None:
    """``states [T+1, D]`` of a run: trajectory.npz (finished), else resume.npz's history (running);
    None when it has neither. A damaged file, NaN or states of another size are refused."""
    path = Path(path)
    if (path / TRAJECTORY).exists():
        return check_trajectory(path, core)["states"]
    file = path / RESUME
    if not file.exists():
        return None
    data = load_npz(file, ("states",))
    states = data["states"]
    need(states.ndim == 2 and states.shape[0] >= 1, file, f"holds no states (shape {list(states.shape)})")
    return _array(file, data, "states", "f", (None, core.state_dim), finite=True)
