"""Small free-play runs and run-directory snapshots for the fault, lock and fuzz tests."""

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from plan.config import from_dict
from plan.freeplay import build, run
from flatplay.runs import read_steps

# ShapeGridWorld 10 x 10 with 6 pixels, RaIR only, the score cache on: a step takes milliseconds
CONFIG = {
    "env": {"name": "shapegrid", "params": {"width": 10, "height": 10, "n_pixels": 6, "size": 4}},
    "reward": {"regularity": {"weight": 1.0, "params": {"precision": 1}}},
    "planner": {"horizon": 4, "n_trajectories": 24, "elites_size": 5, "n_inner_iterations": 2},
    "run": {"max_steps": 4, "seed": 3, "cache": True, "animation_frames": 8, "judge": False},
}
CMD = [sys.executable, "-m", "flatplay.cli", "plan"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def config_data(**run):
    data = copy.deepcopy(CONFIG)
    data["run"].update(run)
    return data


def write_config(folder, **run):
    path = Path(folder) / "cfg.yaml"
    path.write_text(yaml.safe_dump(config_data(**run)))
    return path


class Interrupt(Exception):
    pass


def interrupted_run(out, at=3, **run_settings):
    """A run directory left by an interruption right after step ``at`` was saved."""
    def stop(record, state):
        if record["step"] == at:
            raise Interrupt
    try:
        run(build(from_dict(config_data(**run_settings))), out, on_step=[stop])
    except Interrupt:
        pass
    return Path(out)


def finished_run(out, **run_settings):
    run(build(from_dict(config_data(**run_settings))), out)
    return Path(out)


def snapshot(folder):
    """``{relative path: bytes}`` of every file under ``folder`` (None when it does not exist)."""
    folder = Path(folder)
    if not folder.exists():
        return None
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def results(run_dir):
    """What must be identical between an interrupted-and-resumed run and an uninterrupted one:
    the trajectory, every step record and the summary (wall-clock seconds aside), the images."""
    run_dir = Path(run_dir)
    with np.load(run_dir / "trajectory.npz") as d:
        traj = {k: d[k] for k in d.files}
    steps = [{k: v for k, v in r.items() if k != "seconds"} for r in read_steps(run_dir / "steps.jsonl")]
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in ("seconds", "planning_seconds"):
        summary.pop(key)
    images = {name: (run_dir / name).read_bytes() for name in ("final.png", "animation.gif")}
    return traj, steps, summary, images


def assert_same_results(a, b):
    ta, sa, ma, ia = results(a)
    tb, sb, mb, ib = results(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        np.testing.assert_array_equal(ta[key], tb[key])
    assert sa == sb
    assert ma == mb
    assert ia == ib


def plan_subprocess(args, kill_at=None, **kw):
    env = dict(ENV)
    if kill_at:
        env["FLATPLAY_KILL_AT"] = kill_at
    return subprocess.run(CMD + [str(a) for a in args], capture_output=True, text=True, env=env, **kw)
