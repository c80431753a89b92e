"""``flatplay plan``: free play from a config into run directories.

``flatplay plan --config FILE [--section.key VALUE ...] [--seeds 0-9] [--out DIR] [--resume]
[--print_config]`` reads the plan config (:mod:`plan.config`) with jsonargparse, refuses a bad
config or a scorer that does not fit the environment before the first step, and plays one episode
per seed with a progress bar (current reward, top class, evaluations per second). With several
seeds each goes to ``DIR/seed_K`` and ``DIR`` gets ``aggregate.png`` / ``aggregate.json``.

Before any work: ``--out`` must be a writable folder (not a file, not under /proc or /dev), at
most :data:`MAX_SEEDS` seeds, every run directory free (another process holding one is refused)
and, with ``--resume``, valid (:func:`plan.rundir.validate`). ``--resume`` of a folder with no run
starts one and says so; finished runs are left untouched. Ctrl-C or SIGTERM (under ``flatplay``)
stops with one line saying how to resume (exit 130 / 143).

From code: ``main(argv) -> int`` with the same arguments; ``on_start(run_dir)``,
``on_step(record, state)`` and ``on_end(run_dir)`` hooks (lists of callables, e.g. experiment tracking)
are passed to every episode (:class:`plan.freeplay.FreePlay`). ``flatplay demo`` lives in
:mod:`plan.demo`.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import shlex
from pathlib import Path
from typing import Any, Callable, Iterable

from jsonargparse import ActionConfigFile, ArgumentParser, Namespace
from tqdm import tqdm

from flatplay import atomic, short
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError, check_config_files
from flatplay.runs import STEPS, read_steps
from plan import config, estimate
from plan.config import EnvConfig, PlanConfig, PlannerConfig, RunConfig, from_dict, validate
from plan.freeplay import FreePlay, build
from plan.plots import plot_aggregate
from plan.rundir import LOCK_HINT, RunDir
from plan.tracking import plan_tracking

SECTIONS = ("env", "reward", "planner", "run")


MAX_SEEDS = 10_000  # one command plays at most this many seeds (each is a full run)
# the progress bar's steps may be fractional (it moves per iCEM iteration): one decimal
BAR_FORMAT = "{l_bar}{bar}| {n:.1f}/{total_fmt} [{elapsed}<{remaining}, {rate_fmt}{postfix}]"


def parse_seeds(text: str | None) -> list[int] | None:
    """``"0-9"`` -> 0..9, ``"1,4,7"`` -> [1, 4, 7], ``"3"`` -> [3]; at most :data:`MAX_SEEDS`
    distinct non-negative seeds (ranges are sized before any list is built)."""
    if text is None:
        return None
    parts: list[tuple[int, int]] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part[1:]:
                lo, hi = part[0] + part[1:].split("-", 1)[0], part[1:].split("-", 1)[1]
                parts.append((int(lo), int(hi)))
            else:
                parts.append((int(part), int(part)))
    except ValueError:
        raise ConfigError(f"--seeds must look like 0-9 or 1,4,7, got {text!r}") from None
    if any(lo < 0 or hi < lo for lo, hi in parts):
        raise ConfigError(f"--seeds must name non-negative seeds in increasing ranges (lo-hi), got {text!r}")
    total = sum(hi - lo + 1 for lo, hi in parts)
    if total > MAX_SEEDS:
        raise ConfigError(f"--seeds names {total} seeds, more than the {MAX_SEEDS} one command may play; "
                          f"split them over several commands")
    seeds = [seed for lo, hi in parts for seed in range(lo, hi + 1)]
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds must name distinct seeds, got {text!r}")
    return seeds


def make_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="flatplay plan", exit_on_error=False, allow_abbrev=False,  # --run.r is no option
                            description="Free play with iCEM and a semantic reward (Sections 2.4, 3.5).")
    parser.add_argument("--config", action=ActionConfigFile, help="plan YAML (configs/plan/*.yaml)")
    parser.add_argument("--env", type=EnvConfig, default=EnvConfig())
    parser.add_argument("--reward", type=config.RewardConfig, default=config.RewardConfig())  # after register_term
    parser.add_argument("--planner", type=PlannerConfig, default=PlannerConfig())
    parser.add_argument("--run", type=RunConfig, default=RunConfig())
    parser.add_argument("--seeds", type=str, default=None, help="several seeds: 0-9 or 1,4,7 (overrides run.seed)")
    parser.add_argument("--out", type=str, default=None, help="run directory (default runs/<config name>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last step")
    parser.add_argument("--wandb", choices=["online", "offline", "disabled"], default=None,
                        help="shorthand for --run.wandb.mode (plan.tracking; default disabled)")
    return parser


class _Exit(Exception):
    """--help / --print_config asked the parser to exit with this code."""

    def __init__(self, code: int):
        self.code = code


def parse(argv: list[str]) -> tuple[PlanConfig, Namespace]:
    """Parse ``flatplay plan`` arguments into (PlanConfig, namespace); one-line errors."""
    check_config_files(argv, holds="env, reward, planner, run")
    parser = make_parser()
    try:
        ns = parser.parse_args(argv)
    except SystemExit as e:  # --help / --print_config exit here
        raise _Exit(int(e.code or 0)) from None
    except argparse.ArgumentError as e:  # what jsonargparse raises for a bad value, key or file
        raise ConfigError(_first_line(e)) from None
    short.apply("plan", ns)  # FLATPLAY_SHORT=1: the documented-commands test (flatplay.short)
    try:
        sections = {k: _plain(ns[k]) for k in SECTIONS}
        if ns.wandb is not None:
            sections["run"] = {**sections["run"], "wandb": {**(sections["run"].get("wandb") or {}), "mode": ns.wandb}}
        cfg = from_dict(sections)
    except FlatplayError:
        raise
    except (TypeError, ValueError) as e:  # a value of the wrong kind reaching a dataclass check
        raise ConfigError(_first_line(e)) from None
    validate(cfg)
    return cfg, ns


def _first_line(e: Exception) -> str:
    """The error as one line (jsonargparse spreads its messages over several)."""
    text = " ".join(line.strip() for line in str(e).strip().splitlines() if line.strip())
    return text or type(e).__name__


def _plain(obj: Any) -> Any:
    """jsonargparse Namespaces and dataclasses -> plain dicts."""
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    if isinstance(obj, Namespace):
        return obj.as_dict()
    return obj


def main(argv: list[str] | None = None, *, on_start: Iterable[Callable[[Path], None]] = (),
         on_step: Iterable[Callable[[dict[str, Any], Any], None]] = (),
         on_end: Iterable[Callable[[Path], None]] = ()) -> int:
    argv = list(argv or [])
    try:
        cfg, ns = parse(argv)
    except _Exit as e:
        return e.code
    config_name = Path(config_path(argv) or "plan").stem
    out = atomic.check_output_folder(ns.out if ns.out is not None else Path("runs") / config_name)
    seeds = parse_seeds(ns.seeds)
    try:
        return play_all(cfg, out, seeds, resume=ns.resume, title=config_name,
                        hooks={"on_start": list(on_start), "on_step": list(on_step), "on_end": list(on_end)})
    except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM under flatplay.errors.sigterm_as_interrupt
        again = shlex.join(["flatplay", "plan", *argv, *([] if ns.resume else ["--resume"])])
        raise type(e)(f"{out} is resumable: {again}") from None


def config_path(argv: list[str]) -> str | None:
    """The value of ``--config`` in ``argv`` (``--config F`` or ``--config=F``), or None."""
    for i, a in enumerate(argv):
        if a == "--config" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--config="):
            return a.split("=", 1)[1]
    return None


def with_seed(cfg: PlanConfig, seed: int) -> PlanConfig:
    """The same config with ``run.seed = seed``."""
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=seed))


def play_all(cfg: PlanConfig, out: Path, seeds: list[int] | None, resume: bool = False, title: str = "",
             progress: bool = True, hooks: dict[str, list] | None = None, *, overwrite: bool = False) -> int:
    """Run one episode per seed (refusing misfits and damaged run directories before the first),
    then the aggregate.

    ``seeds=None``: one run of ``cfg`` into ``out``; else one run per seed into ``out/seed_K`` (and
    ``out`` is locked for the whole command). With ``resume`` a run directory that holds no run
    starts a new one and a finished one is left untouched (each said in one line). ``overwrite``:
    start afresh over an earlier run. ``hooks``: ``{"on_start": [...], "on_step": [...],
    "on_end": [...]}`` for every episode."""
    out = atomic.check_output_folder(out)
    runs = [(out, cfg)] if seeds is None else [(out / f"seed_{s}", with_seed(cfg, s)) for s in seeds]
    if seeds is not None:
        atomic.check_unlocked(out, LOCK_HINT)
    core = make_core(cfg.env.name, **cfg.env.params) if resume else None  # the seeds share the env
    # every run directory is checked (and, to resume, validated) before the first step of the first
    found = [RunDir(run_dir).check(run_cfg, resume, overwrite, core=core) for run_dir, run_cfg in runs]
    models: dict[tuple, Any] = {}  # each scorer is loaded once for all seeds
    first = build(runs[0][1], models)  # refuses a misfit scorer before anything is written
    if progress:  # say what will happen: one line when the runs would take long (plan.estimate)
        left = sum(run_cfg.run.max_steps - (saved.step if saved is not None and saved.arrays is not None else 0)
                   for (_, run_cfg), saved in zip(runs, found) if saved is None or saved.summary is None)
        line = estimate.warning(estimate.estimate(first, left), cfg, runs=len(runs)) if left > 0 else None
        if line:
            print(line, flush=True)
    with RunDir(out).lock() if seeds is not None else contextlib.nullcontext():
        summaries = []
        for i, ((run_dir, run_cfg), seed, saved) in enumerate(zip(runs, seeds or [None], found)):
            if saved is not None and saved.summary is not None:
                print(f"flatplay plan: {run_dir} finished before; left untouched")
                summaries.append(saved.summary)
                continue
            if resume and (saved is None or saved.arrays is None):
                print(f"flatplay plan: {run_dir} holds no run to resume; starting a new one")
            setup = first if i == 0 else build(run_cfg, models)
            label = title if seed is None else f"seed {seed}"
            summaries.append(play_one(setup, run_dir, resume, progress, label=label, hooks=hooks, overwrite=overwrite))
            print(f"flatplay plan: {run_dir}: {describe(summaries[-1])}")
        if seeds is not None:
            write_aggregate(out, seeds, summaries, title)
            print(f"flatplay plan: aggregate of {len(seeds)} seeds in {out}")
    return 0


def play_one(setup, out: Path, resume: bool, progress: bool, label: str = "",
             hooks: dict[str, list] | None = None, overwrite: bool = False) -> dict[str, Any]:
    """One episode into ``out`` with a progress bar (reward, top class, evaluations per second) that
    moves within a step too: a fraction of a step per iCEM iteration (postfix ``iCEM i/n``)."""
    hooks = hooks or {}
    with plan_tracking(setup.cfg, out, resume=resume, core=setup.core) as tracked:  # run.wandb, before step 1
        bar = tqdm(total=setup.cfg.run.max_steps, desc=label or "plan", unit="step", leave=False,
                   bar_format=BAR_FORMAT) if progress else None
        post: dict[str, str] = {}

        def show(record: dict[str, Any], state: Any) -> None:
            bar.n = record["step"]
            post.clear()
            post["reward"] = f"{record['reward']:.3f}"
            if record.get("top_class") is not None:
                post["top"] = f"{record['top_class']} {record['top_prob']:.2f}"
            post["evals/s"] = f"{record['evaluations'] / max(record['seconds'], 1e-9):.0f}"
            bar.set_postfix(post, refresh=False)
            bar.refresh()

        def inner(done: float, n_iterations: int) -> None:  # within a step, before its record
            bar.n = play.t + done / n_iterations
            bar.set_postfix({**post, "iCEM": f"{done:.2g}/{n_iterations}"}, refresh=False)
            bar.refresh()

        on_step = ([show] if bar is not None else []) + list(hooks.get("on_step", ())) + tracked.on_step
        play = FreePlay(setup, on_start=hooks.get("on_start", ()), on_step=on_step,
                        on_end=list(hooks.get("on_end", ())) + tracked.on_end,
                        on_iteration=[inner] if bar is not None else [])
        try:
            return play.run(out, resume=resume, overwrite=overwrite)
        finally:
            if bar is not None:
                bar.close()


def describe(summary: dict[str, Any]) -> str:
    text = f"{summary['steps']} steps, reward {summary['reward']:.4f}"
    if summary.get("top_class") is not None:
        text += f", top class {summary['top_class']} ({summary['top_prob']:.3f})"
    if summary.get("closeness_reached") is not None:
        text += f", target {'reached' if summary['closeness_reached'] else 'not reached'}"
    return text + f", {summary['seconds']:.1f} s"


def write_aggregate(out: Path, seeds: list[int], summaries: list[dict[str, Any]], title: str = "") -> None:
    """aggregate.json and aggregate.png (mean cost trajectories, final top classes) over seeds."""
    runs = [read_steps(out / f"seed_{seed}" / STEPS) for seed in seeds]
    tops = [s.get("top_class") for s in summaries]
    agg = {"seeds": seeds,
           "steps": [s["steps"] for s in summaries],
           "final_reward": [s["reward"] for s in summaries],
           "top_class": tops,
           "top_prob": [s.get("top_prob") for s in summaries],
           "closeness_reached": [s.get("closeness_reached") for s in summaries],
           "first_reached_step": [s.get("first_reached_step") for s in summaries]}
    atomic.write_json(out / "aggregate.json", agg)
    if all(runs):
        plot_aggregate(out / "aggregate.png", runs, tops, title)
