"""Tracking free play, comparisons and sweeps in Weights & Biases (wandb), never required.

The logger setting of a plan config is ``run.wandb`` (:class:`WandbConfig`)::

    run:
      wandb: {mode: offline, project: flatplay, entity: null, group: null, tags: [demo]}

``mode`` is ``disabled`` (the default: wandb is not even imported), ``offline`` (runs are written
under ``WANDB_DIR`` or ``./wandb``, no account and no network needed; ``wandb sync DIR`` uploads them
later) or ``online``. A wandb failure (a bad project name, no login for ``online``, wandb not
installed) raises :class:`~flatplay.errors.FlatplayError` with one line from :func:`start_run`,
which the commands call before the first env step.

What a free-play run logs (:class:`PlanTracker`): the resolved config; per env step (wandb step =
env step) the total reward (2.29), every reward term and its weight, entropy, top class and
probability, RaIR, evaluations, unique evaluations and evaluations per second; the render of the
state at :func:`milestone_steps`; at the end the final image, the animation, the rewards plot and
``summary.json`` (as the wandb summary). The wandb run id is stored in the run directory
(``wandb.json``) so that ``--resume`` continues the same wandb run.

:func:`log_compare` logs what ``flatplay compare`` wrote (metrics.csv as a ``wandb.Table``, its
plots); :func:`sweep_run_settings` gives the ``run.wandb`` section of one (setting, seed) of a sweep
(grouped by sweep, the setting's keys as config).

wandb is imported only when a mode other than ``disabled`` is asked for (it takes about a second).
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any, Literal, Optional

import numpy as np

from flatplay import atomic, runs
from flatplay.errors import ConfigError, FlatplayError

MODES = ("online", "offline", "disabled")
ID_FILE = "wandb.json"
DEFAULT_PROJECT = "flatplay"


@dataclass
class WandbConfig:
    """``run.wandb`` of a plan config (``wandb`` of compare and sweep configs).

    ``name``: the wandb run name (default: the run directory's name); ``config``: extra config keys
    (a sweep puts the setting's keys here); ``milestones``: how many milestone images a plan logs;
    ``dir``: the folder wandb writes its ``wandb/`` folder into (default: ``$WANDB_DIR``, else the
    current folder; read at every run, not once per process as wandb itself does).
    """

    mode: Literal["online", "offline", "disabled"] = "disabled"
    project: Optional[str] = None
    entity: Optional[str] = None
    group: Optional[str] = None
    tags: list[str] = field(default_factory=list)
    name: Optional[str] = None
    job_type: Optional[str] = None
    config: dict[str, Any] = field(default_factory=dict)
    milestones: int = 6
    dir: Optional[str] = None

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f"run.wandb.mode must be one of {list(MODES)}, got {self.mode!r}")
        if self.milestones < 0:
            raise ConfigError(f"run.wandb.milestones must be >= 0, got {self.milestones}")

    @property
    def enabled(self) -> bool:
        return self.mode != "disabled"


def as_config(value: Any) -> WandbConfig:
    """A :class:`WandbConfig` from a dataclass, a plain dict, a mode string or None."""
    if value is None:
        return WandbConfig()
    if isinstance(value, WandbConfig):
        return value
    if isinstance(value, str):
        return WandbConfig(mode=value)
    if is_dataclass(value):
        value = asdict(value)
    if hasattr(value, "as_dict"):  # a jsonargparse Namespace
        value = value.as_dict()
    if not isinstance(value, dict):
        raise ConfigError(f"run.wandb must be a mapping, got {type(value).__name__}")
    known = {f for f in WandbConfig.__dataclass_fields__}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ConfigError(f"run.wandb.{unknown[0]} is not a known parameter (known: {sorted(known)})")
    return WandbConfig(**value)


def _import_wandb(mode: str):
    try:
        import wandb
    except ImportError:
        raise FlatplayError(f"run.wandb.mode is {mode!r} but wandb is not installed (pip install wandb, "
                            f"or leave the mode disabled)") from None
    return wandb


def _one_line(e: BaseException) -> str:
    text = " ".join(line.strip() for line in str(e).splitlines() if line.strip())
    return text or type(e).__name__


def start_run(wcfg: WandbConfig, *, config: dict[str, Any], name: str, job_type: str,
              id_file: Path | None = None, resume: bool = False, group: str | None = None):
    """``wandb.init`` for one run, or None when disabled; wandb's refusals become one line.

    With ``id_file`` the run's id is stored there (and read back when ``resume``), so a resumed run
    continues the same wandb run.
    """
    if not wcfg.enabled:
        return None
    wandb = _import_wandb(wcfg.mode)
    run_id = None
    if resume and id_file is not None and id_file.is_file():
        try:
            run_id = json.loads(id_file.read_text(encoding="utf-8")).get("id")
        except (OSError, json.JSONDecodeError, AttributeError):
            run_id = None
    settings = wandb.Settings(silent=True, console="off", init_timeout=60)
    wandb_dir = wcfg.dir or os.environ.get("WANDB_DIR") or None
    if wandb_dir:
        Path(wandb_dir).mkdir(parents=True, exist_ok=True)
    try:
        run = wandb.init(project=wcfg.project or DEFAULT_PROJECT, entity=wcfg.entity,
                         group=wcfg.group or group, tags=list(wcfg.tags) or None, name=wcfg.name or name,
                         job_type=wcfg.job_type or job_type, config=_jsonable({**config, **wcfg.config}),
                         mode=wcfg.mode, id=run_id, resume="allow" if run_id else None,
                         reinit="create_new", dir=wandb_dir,
                         settings=settings)
    except (wandb.errors.Error, OSError, ValueError, TimeoutError) as e:
        raise FlatplayError(f"wandb ({wcfg.mode}) could not start a run: {_one_line(e)}"
                            + (" (log in with `wandb login`, or use --wandb offline)"
                               if wcfg.mode == "online" else "")) from None
    if id_file is not None:
        atomic.write_json(id_file, {"id": run.id, "project": run.project, "mode": wcfg.mode})
    return run


def _jsonable(obj: Any) -> Any:
    """Plain JSON types (numpy scalars to numbers, tuples to lists, non-finite floats to None)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def milestone_steps(max_steps: int, n: int) -> set[int]:
    """``n`` evenly spaced env steps from 1 to ``max_steps`` (the last one always among them)."""
    if n <= 0 or max_steps <= 0:
        return set()
    k = min(n, max_steps)
    return {int(round(x)) for x in np.linspace(max_steps / k, max_steps, k)}


def step_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """What a plan logs of one step record (steps.jsonl line): the numbers, terms as ``terms/NAME``."""
    out: dict[str, Any] = {"reward": record.get("reward")}
    for name, value in (record.get("terms") or {}).items():
        out[f"terms/{name}"] = value
    for name, value in (record.get("weights") or {}).items():
        out[f"weights/{name}"] = value
    for key in ("entropy", "top_class", "top_prob", "rair", "closeness_reached", "valid", "evaluations",
                "unique_evaluations", "seconds"):
        if record.get(key) is not None:
            out[key] = record[key]
    evals, secs = record.get("evaluations"), record.get("seconds")
    if isinstance(evals, (int, float)) and isinstance(secs, (int, float)) and secs > 0:
        out["evals_per_s"] = evals / secs
    return _jsonable({k: v for k, v in out.items() if v is not None})


class PlanTracker:
    """The wandb run of one free-play episode: ``on_step(record, state)`` after every env step,
    ``on_end(run_dir)`` once the run directory is complete, ``close()`` always (also on errors)."""

    def __init__(self, run, core: Any = None, max_steps: int = 0, milestones: int = 6):
        self.run = run
        self.core = core
        self.milestones = milestone_steps(max_steps, milestones)
        self.last_step = 0

    def on_step(self, record: dict[str, Any], state: np.ndarray | None = None) -> None:
        """Log one step record (``FreePlay``'s ``on_step(record, state)`` hook)."""
        import wandb

        step = int(record.get("step", self.last_step + 1))
        data = step_metrics(record)
        if state is not None and self.core is not None and step in self.milestones:
            image = np.asarray(self.core.render(np.asarray(state, dtype=np.float64)[None]))[0]
            caption = f"t={step}"
            if record.get("top_class") is not None:
                caption += f" {record['top_class']} ({record['top_prob']:.2f})"
            data["milestone"] = wandb.Image(image, caption=caption)
        self.run.log(data, step=step)
        self.last_step = max(self.last_step, step)

    def on_end(self, run_dir: str | Path, summary: dict[str, Any] | None = None) -> None:
        """Log the finished run directory's outputs (``FreePlay``'s ``on_end(run_dir)`` hook)."""
        import wandb

        run_dir = Path(run_dir)
        if summary is None:
            summary = runs.read_summary(run_dir)
        media: dict[str, Any] = {}
        if (run_dir / runs.FINAL).is_file():
            media["final"] = wandb.Image(str(run_dir / runs.FINAL), caption=_caption(summary))
        if (run_dir / runs.ANIMATION).is_file():
            media["animation"] = wandb.Video(str(run_dir / runs.ANIMATION), format="gif")
        if (run_dir / runs.REWARDS).is_file():
            media["rewards_plot"] = wandb.Image(str(run_dir / runs.REWARDS))
        if media:
            step = int((summary or {}).get("steps", self.last_step))
            self.run.log(media, step=max(step, self.last_step))
        if summary:
            self.run.summary.update(_jsonable({k: v for k, v in summary.items() if k != "final_state"}))

    def close(self, failed: bool = False) -> None:
        self.run.finish(exit_code=1 if failed else 0)


def _caption(summary: dict[str, Any] | None) -> str | None:
    if not summary or summary.get("top_class") is None:
        return None
    return f"{summary['top_class']} ({summary.get('top_prob') or 0:.3f})"


def start_plan(wcfg: Any, cfg_dict: dict[str, Any], run_dir: str | Path, *, resume: bool = False,
               core: Any = None, group: str | None = None) -> PlanTracker | None:
    """The tracker of one free-play run (None when ``run.wandb`` is disabled), started before its
    first step. ``cfg_dict``: the resolved config (what config.yaml holds). The seeds of one
    ``--seeds`` folder (``DIR/seed_<k>``) are grouped by ``DIR``'s name unless a group is set."""
    wcfg = as_config(wcfg)
    if not wcfg.enabled:
        return None
    run_dir = Path(run_dir)
    if group is None and re.fullmatch(r"seed_\d+", run_dir.name):
        group = run_dir.parent.resolve().name
    config = {k: v for k, v in cfg_dict.items()}
    if isinstance(config.get("run"), dict):
        config["run"] = {k: v for k, v in config["run"].items() if k != "wandb"}
    run = start_run(wcfg, config=config, name=run_dir.name, job_type="plan", id_file=run_dir / ID_FILE,
                    resume=resume, group=group)
    max_steps = int((cfg_dict.get("run") or {}).get("max_steps") or 0)
    return PlanTracker(run, core=core, max_steps=max_steps, milestones=wcfg.milestones)


class PlanHooks:
    """What :func:`plan_tracking` yields: hook lists for :class:`plan.freeplay.FreePlay` (empty when
    tracking is disabled) and the tracker itself (or None)."""

    def __init__(self, tracker: PlanTracker | None):
        self.tracker = tracker
        self.on_step = [tracker.on_step] if tracker else []
        self.on_end = [tracker.on_end] if tracker else []


@contextmanager
def plan_tracking(cfg: Any, run_dir: str | Path, *, resume: bool = False, core: Any = None):
    """``with plan_tracking(setup.cfg, out, resume=..., core=setup.core) as t:`` around one episode:
    starts the wandb run of ``cfg.run.wandb`` (one-line FlatplayError before the first step when
    wandb refuses), yields :class:`PlanHooks` (``t.on_step``, ``t.on_end``) and finishes the wandb
    run (marked failed when the episode raised). ``cfg``: a :class:`plan.config.PlanConfig`."""
    tracker = start_plan(getattr(cfg.run, "wandb", None), asdict(cfg), run_dir, resume=resume, core=core)
    hooks = PlanHooks(tracker)
    if tracker is None:
        yield hooks
        return
    try:
        yield hooks
    except BaseException:
        tracker.close(failed=True)
        raise
    tracker.close()


# --- compare ----------------------------------------------------------------------------------------
class CompareTracker:
    """The wandb run of one ``flatplay compare``: started before the measurements (so a wandb refusal
    comes first), ``log_outputs(out_dir)`` once the report is written, ``close()``."""

    def __init__(self, run):
        self.run = run

    def log_outputs(self, out_dir: str | Path) -> None:
        """metrics.csv as the ``metrics`` ``wandb.Table`` (one row per model), every plot (``*.png``)
        as ``plots/<name>``, and each model's numbers in the summary as ``<model>/<metric>``."""
        import wandb

        out_dir = Path(out_dir)
        rows = _read_csv(out_dir / "metrics.csv")
        data: dict[str, Any] = {}
        if rows:
            columns = list(rows[0])
            data["metrics"] = wandb.Table(columns=columns, data=_typed_rows(rows, columns))
        for png in sorted(out_dir.glob("*.png")):
            data[f"plots/{png.stem}"] = wandb.Image(str(png))
        if data:
            self.run.log(data)
        for r in rows:
            label = r.get("model")
            self.run.summary.update({f"{label}/{k}": v for k, v in r.items()
                                     if k != "model" and isinstance(v, (int, float)) and not isinstance(v, bool)})

    def close(self, failed: bool = False) -> None:
        self.run.finish(exit_code=1 if failed else 0)


def start_compare(wcfg: Any, out_dir: str | Path, config: dict[str, Any] | None = None) -> CompareTracker | None:
    """The wandb run of a comparison into ``out_dir`` (None when disabled); ``config``: the compare
    config as run (models, samples, seed, ...)."""
    wcfg = as_config(wcfg)
    if not wcfg.enabled:
        return None
    return CompareTracker(start_run(wcfg, config=config or {}, name=Path(out_dir).name, job_type="compare"))


def log_compare(wcfg: Any, out_dir: str | Path, config: dict[str, Any] | None = None) -> str | None:
    """Log a finished compare output in one go (:func:`start_compare` + ``log_outputs``); returns
    the wandb run's id, or None when disabled."""
    tracker = start_compare(wcfg, out_dir, config)
    if tracker is None:
        return None
    try:
        tracker.log_outputs(out_dir)
    except BaseException:
        tracker.close(failed=True)
        raise
    tracker.close()
    return tracker.run.id


def _typed_rows(rows: list[dict[str, Any]], columns: list[str]) -> list[list[Any]]:
    """Table rows with one type per column (wandb.Table refuses a column of numbers and text): a column
    with any text is text throughout (a preferred class "7" beside "house")."""
    text = {c for c in columns if any(isinstance(r.get(c), str) for r in rows)}
    return [[(None if r.get(c) is None else str(r[c])) if c in text else r.get(c) for c in columns] for r in rows]


def _read_csv(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _number(text: str | None) -> Any:
    if text is None or text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


# --- sweeps -----------------------------------------------------------------------------------------
def sweep_run_settings(wandb: Any, *, sweep: str, setting_id: str, setting: dict[str, Any],
                       seed: int) -> dict[str, Any]:
    """The ``run.wandb`` section for one (setting, seed) of a sweep: the sweep's own wandb setting
    (``wandb``: a :class:`WandbConfig`, a dict, a mode or None) with the group set to the sweep's
    name, the run named ``<setting id>/seed_<seed>`` and the setting's keys (dotted, as the sweep
    names them) plus ``sweep``, ``setting`` and ``seed`` as top-level config, so that wandb's
    grouping and parallel-coordinates views work over the sweep.

    Pass it to the plan as the override ``--run.wandb JSON`` (:func:`sweep_run_overrides`) or put it
    into the plan config's ``run.wandb``.
    """
    base = as_config(wandb)
    section = asdict(base)
    section["group"] = base.group or sweep
    section["name"] = f"{setting_id}/seed_{seed}"
    section["job_type"] = base.job_type or "sweep"
    section["tags"] = list(dict.fromkeys([*base.tags, "sweep"]))
    section["config"] = _jsonable({**base.config, "sweep": sweep, "setting": setting_id, "seed": int(seed),
                                   **{str(k): v for k, v in setting.items()}})
    return section


def sweep_run_overrides(wandb: Any, *, sweep: str, setting_id: str, setting: dict[str, Any],
                        seed: int) -> list[str]:
    """:func:`sweep_run_settings` as ``plan.cli.main`` arguments (``[]`` when disabled)."""
    section = sweep_run_settings(wandb, sweep=sweep, setting_id=setting_id, setting=setting, seed=seed)
    if section["mode"] == "disabled":
        return []
    return ["--run.wandb", json.dumps(section)]
