"""``flatplay sweep``: a grid (or random / quasi-random samples) of free-play runs, locally or on Ray.

    flatplay sweep --config configs/sweep/NAME.yaml [--dotted.key VALUE ...] [--executor local|ray]
                   [--address ADDR] [--workers N] [--max_retries K] [--out DIR] [--resume]

Each (setting, seed) is an ordinary run directory ``DIR/<setting id>/seed_<k>/`` played by
``flatplay plan`` itself (:mod:`plan.sweep.worker`); the sweep config is :mod:`plan.sweep.config`.
``DIR`` gets ``sweep.yaml`` (the sweep as run), ``sweep.csv`` (one row per run), ``summary.csv`` and
``summary.md`` (per setting, means with bootstrap intervals over seeds, success counts),
``plots/<metric>.png`` and ``best.yaml`` (the best setting as a ready plan config).
``--resume`` skips finished runs and continues interrupted ones. A failed run is recorded with its
one-line error (the traceback in its ``error.txt``) and the others go on; the exit status is 1 when
any run failed, 2 for a config the sweep refuses before starting.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import traceback
from pathlib import Path
from typing import Any, Optional, Union

import yaml

from flatplay import atomic, short
from flatplay.errors import ConfigError, FlatplayError, check_config_files
from flatplay.runs import read_config_data
from plan.cli import config_path
from plan.sweep import results as R
from plan.sweep.config import Axis, Bootstrap, RankKey, Resources, Search, SweepConfig, to_dict, validate
from plan.sweep.executors import Task, make_executor, threads_for
from plan.sweep.settings import Run, expand, plan_argv, resolve_settings, runs as make_runs
from plan.sweep.worker import SUMMARY, read_summary

SWEEP_YAML, ERROR_TXT = "sweep.yaml", "error.txt"


def make_parser():
    from jsonargparse import ActionConfigFile, ArgumentParser

    p = ArgumentParser(prog="flatplay sweep", exit_on_error=False,
                       description="A grid or random sweep of free-play runs (Section 3.3), locally or on Ray.")
    p.add_argument("--config", action=ActionConfigFile, help="sweep YAML (configs/sweep/*.yaml)")
    p.add_argument("--base", type=str, required=True, help="the plan config every run starts from")
    p.add_argument("--axes", type=list[Axis], default=[], help="what varies: key + values, key + low/high, or linked")
    p.add_argument("--overrides", type=dict[str, Any], default={}, help="dotted plan keys set in every run")
    p.add_argument("--search", type=Search, default=Search())
    p.add_argument("--seeds", type=Union[int, list[int], str], default="0", help="0-9, 1,4,7 or a list")
    p.add_argument("--metrics", type=list[str], default=["reached", "first_reached_step", "reward"])
    p.add_argument("--best", type=list[RankKey], default=[], help="ranking keys that pick best.yaml")
    p.add_argument("--resources", type=Resources, default=Resources())
    p.add_argument("--bootstrap", type=Bootstrap, default=Bootstrap())
    p.add_argument("--title", type=str, default="")
    p.add_argument("--wandb", type=Optional[Any], default=None,
                   help="track every run with wandb (plan.tracking): a mode (offline) or a mapping")
    p.add_argument("--anchors", type=Optional[dict], default=None, help="free-form YAML anchors (ignored)")
    p.add_argument("--executor", type=str, default="local", help="local (worker processes) or ray")
    p.add_argument("--address", type=Optional[str], default=None,
                   help="Ray cluster: auto, ray://HOST:10001 or HOST:6379 (default: start a local Ray)")
    p.add_argument("--workers", type=Optional[int], default=None,
                   help="local worker processes (default CPUs / resources.cpus); with Ray, the local Ray's CPUs")
    p.add_argument("--max_retries", type=int, default=3, help="retries of a run whose worker dies")
    p.add_argument("--out", type=Optional[str], default=None, help="sweep directory (default runs/sweep/<config name>)")
    p.add_argument("--resume", action="store_true", help="skip finished runs, continue interrupted ones")
    p.add_argument("--progress", type=bool, default=True, help="draw the progress bar")
    p.add_argument("--plots", type=bool, default=True, help="write plots/<metric>.png")
    return p


def _first_line(e: BaseException) -> str:
    text = " ".join(line.strip() for line in str(e).strip().splitlines() if line.strip())
    return text or type(e).__name__


def _plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if hasattr(obj, "as_dict"):
        return obj.as_dict()
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj


def _build(cls, data: Any, where: str):
    data = _plain(data)
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {data!r}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]} is not a known key (known: {', '.join(sorted(known))})")
    try:
        return cls(**data)
    except TypeError as e:
        raise ConfigError(f"{where}: {e}") from None


REQUIRED_VALUES = ("base", "axes", "overrides", "search", "seeds", "metrics", "best", "resources", "bootstrap")


def parse(argv: list[str]) -> tuple[SweepConfig, Any]:
    """Parse ``flatplay sweep`` arguments into (SweepConfig, namespace); one-line errors."""
    check_config_files(argv, holds="base, axes, seeds, metrics, ...")
    parser = make_parser()
    try:
        ns = parser.parse_args(argv)
    except SystemExit as e:  # --help / --print_config
        raise _Exit(int(e.code or 0)) from None
    except (argparse.ArgumentError, ValueError, TypeError, KeyError) as e:  # jsonargparse's errors
        raise ConfigError(_first_line(e)) from None
    short.apply("sweep", ns)  # FLATPLAY_SHORT=1: the documented-commands test (flatplay.short)
    for key in REQUIRED_VALUES:  # jsonargparse lets a YAML null through for these
        if ns[key] is None:
            raise ConfigError(f"{key} is null; give it a value or leave the key out for its default")
    cfg = SweepConfig(
        base=ns.base,
        axes=[_build(Axis, a, f"axes[{i}]") for i, a in enumerate(ns.axes or [])],
        overrides=dict(ns.overrides or {}),
        search=_build(Search, ns.search, "search"),
        seeds=ns.seeds,
        metrics=list(ns.metrics),
        best=[_build(RankKey, b, f"best[{i}]") for i, b in enumerate(ns.best or [])],
        resources=_build(Resources, ns.resources, "resources"),
        bootstrap=_build(Bootstrap, ns.bootstrap, "bootstrap"),
        title=ns.title or "",
        wandb=_plain(ns.wandb))
    validate(cfg)
    if ns.executor not in ("local", "ray"):
        raise ConfigError(f"--executor must be local or ray, got {ns.executor!r}")
    if ns.workers is not None and ns.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {ns.workers}")
    if ns.max_retries < 0:
        raise ConfigError(f"--max_retries must be >= 0, got {ns.max_retries}")
    return cfg, ns


class _Exit(Exception):
    def __init__(self, code: int):
        self.code = code


def _first_difference(a: Any, b: Any, where: str = "") -> str | None:
    """The first dotted key in which the resolved config ``a`` and a saved one ``b`` differ. A key
    that ``b`` lacks is no difference: a parameter added to flatplay after the run was made (its
    default is what the run used)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in [k for k in a if k in b] + [k for k in b if k not in a]:
            d = _first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else str(key))
            if d is not None:
                return d
        return None
    return None if a == b else where


def main(argv: list[str] | None = None) -> int:
    argv = list(argv or [])
    try:
        cfg, ns = parse(argv)
    except _Exit as e:
        return e.code
    out = Path(ns.out) if ns.out else Path("runs") / "sweep" / Path(config_path(argv) or "sweep").stem
    return run_sweep(cfg, out, executor=ns.executor, address=ns.address, workers=ns.workers,
                     max_retries=ns.max_retries, resume=ns.resume, progress=ns.progress, plots=ns.plots)


def run_sweep(cfg: SweepConfig, out: Path, *, executor: str = "local", address: str | None = None,
              workers: int | None = None, max_retries: int = 3, resume: bool = False,
              progress: bool = True, plots: bool = True) -> int:
    """Run every (setting, seed) not finished yet, then write the results. 0: every run finished,
    1: some failed (recorded in sweep.csv). Refuses a bad sweep before the first run."""
    atomic.check_output_folder(out, "--out")  # a place a sweep directory can be, before any work
    settings = expand(cfg)
    seeds = cfg.seed_list()
    plan_configs = resolve_settings(cfg, settings, out.name)
    if (out / SWEEP_YAML).exists() and not resume:
        raise FlatplayError(f"--out {out} already holds a sweep; pass --resume to continue it or choose another --out")
    runs = make_runs(cfg, out, settings)
    finished = _finished(runs, plan_configs, resume)
    ex = make_executor(executor, workers=workers, address=address, cpus=cfg.resources.cpus,
                       gpus=cfg.resources.gpus, max_retries=max_retries)
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / SWEEP_YAML, yaml.safe_dump(
        {**to_dict(cfg), "executor": executor, "address": address, "workers": workers,
         "max_retries": max_retries}, sort_keys=False))

    rows: dict[int, R.Row] = {}
    for i, run in enumerate(runs):
        if i in finished:
            rows[i] = R.row_from_summary(run, read_summary(run.dir), cfg.metrics)
    todo = [Task(i, tuple(plan_argv(cfg, run.setting, run.seed, run.dir, out.name)), run.dir,
                 threads_for(cfg.resources.cpus))
            for i, run in enumerate(runs) if i not in finished]
    axes = R.axis_names(settings)
    print(f"flatplay sweep: {len(settings)} setting{'s' if len(settings) != 1 else ''} x {len(seeds)} "
          f"seed{'s' if len(seeds) != 1 else ''} = {len(runs)} runs ({len(finished)} finished, "
          f"{len(todo)} to run) on {ex.describe()} into {out}", flush=True)
    if cfg.resources.gpus and executor == "local":
        print("flatplay sweep: resources.gpus is reserved by Ray only; local runs use the plan's device settings")

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(runs), initial=len(finished), desc="sweep", unit="run", dynamic_ncols=True)
    failures = [0]
    t_start = time.perf_counter()

    def on_done(task: Task, result: dict | None, error: BaseException | None) -> None:
        run = runs[task.index]
        if error is None and result is not None:
            row = R.row_from_summary(run, result["summary"], cfg.metrics)
            (run.dir / ERROR_TXT).unlink(missing_ok=True)
            line = f"{run.name}: " + ", ".join(f"{m} {R.short(row.metrics[m])}" for m in cfg.metrics) \
                + f", {row.seconds:.1f} s"
        else:
            row = R.Row(run, {}, None, _one_line(error))
            failures[0] += 1
            atomic.write_text(run.dir / ERROR_TXT, "".join(traceback.format_exception(error)))
            line = f"{run.name}: FAILED: {row.error}"
        rows[task.index] = row
        R.write_sweep_csv(out, [rows[i] for i in sorted(rows)], cfg.metrics, axes)
        if bar is not None:
            bar.set_postfix({"failed": failures[0]}, refresh=False)
            bar.update(1)
            bar.write(line)
        else:
            print(line, flush=True)

    try:
        ex.run(todo, on_done)
    finally:
        if bar is not None:
            bar.close()
    ordered = [rows[i] for i in sorted(rows)]
    R.write_sweep_csv(out, ordered, cfg.metrics, axes)
    entries = R.summarize(cfg, settings, ordered)
    R.write_summary_csv(out, entries, cfg.metrics, axes)
    ranked = [e for e in R.rank(entries, cfg.ranking()) if e["runs"] > e["failed"]]
    best = ranked[0] if ranked else None
    if best is not None:
        R.write_best(out, cfg, best, _untracked(_with_seed(plan_configs[best["setting"]], seeds[0])))
    R.write_summary_md(out, cfg, entries, axes, len(seeds), best)
    if plots:
        from plan.sweep.plots import plot_sweep

        plot_sweep(out / "plots", cfg, ordered)
    failed = sum(1 for r in ordered if r.error)
    print(f"flatplay sweep: {len(ordered) - failed}/{len(ordered)} runs finished, {failed} failed, "
          f"{time.perf_counter() - t_start:.1f} s; results in {out / R.SUMMARY_MD}"
          + (f"; best {best['setting']} -> {out / R.BEST_YAML}" if best else ""), flush=True)
    return 1 if failed else 0


def _one_line(error: BaseException | None) -> str:
    if error is None:
        return "no result"
    text = _first_line(error)
    return text if isinstance(error, FlatplayError) else f"{type(error).__name__}: {text}"


def _with_seed(plan_config: dict[str, Any], seed: int) -> dict[str, Any]:
    return {**plan_config, "run": {**plan_config.get("run", {}), "seed": seed}}


def _untracked(plan_config: dict[str, Any]) -> dict[str, Any]:
    """A plan config without its wandb section (named per run; not part of what a run computes)."""
    return {**plan_config, "run": {k: v for k, v in plan_config.get("run", {}).items() if k != "wandb"}}


def _finished(runs: list[Run], plan_configs: dict[str, dict[str, Any]], resume: bool) -> set[int]:
    """Indices of runs whose directory holds a finished run of the same config (``--resume``)."""
    done = set()
    if not resume:
        return done
    for i, run in enumerate(runs):
        if not (run.dir / SUMMARY).exists():
            continue
        saved = read_config_data(run.dir)
        diff = _first_difference(_untracked(_with_seed(plan_configs[run.setting.id], run.seed)), _untracked(saved))
        if diff is not None:
            raise FlatplayError(f"--resume: {run.dir} was run with a different config ({diff} differs); "
                                f"choose another --out")
        done.add(i)
    return done
