"""Resume: an interrupted run continued with --resume ends in the same state as an uninterrupted one."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from plan.config import from_dict
from plan.freeplay import build, run
from flatplay.runs import CACHE_DIR, read_steps
from plan.rundir import RunDir

CONFIG = {
    "env": {"name": "shapegrid", "params": {"width": 10, "height": 10, "n_pixels": 6, "size": 4}},
    "reward": {"regularity": {"weight": 1.0, "params": {"precision": 1}}},
    "planner": {"horizon": 4, "n_trajectories": 24, "elites_size": 5, "n_inner_iterations": 2},
    "run": {"max_steps": 8, "seed": 3, "judge": False},
}


def config(**run):
    data = json.loads(json.dumps(CONFIG))
    data["run"].update(run)
    return from_dict(data)


class Interrupt(Exception):
    pass


def interrupt_after(n):
    def on_step(record, state):
        if record["step"] == n:
            raise Interrupt
    return on_step


def trajectory(path):
    with np.load(Path(path) / "trajectory.npz") as d:
        return d["states"], d["actions"], d["valid"]


@pytest.mark.parametrize("cache", [False, True])
def test_injected_interruption_then_resume_gives_the_same_run(tmp_path, cache):
    full = run(build(config(cache=cache)), tmp_path / "full")
    with pytest.raises(Interrupt):
        run(build(config(cache=cache)), tmp_path / "cut", on_step=[interrupt_after(3)])
    assert len(read_steps(tmp_path / "cut" / "steps.jsonl")) == 3
    assert not (tmp_path / "cut" / "summary.json").exists()
    resumed = run(build(config(cache=cache)), tmp_path / "cut", resume=True)
    assert resumed["steps"] == full["steps"] == 8
    for a, b in zip(trajectory(tmp_path / "full"), trajectory(tmp_path / "cut")):
        np.testing.assert_array_equal(a, b)
    assert resumed["final_state"] == full["final_state"]
    steps_full = read_steps(tmp_path / "full" / "steps.jsonl")
    steps_cut = read_steps(tmp_path / "cut" / "steps.jsonl")
    assert [s["step"] for s in steps_cut] == list(range(1, 9))
    assert [s["terms"] for s in steps_cut] == [s["terms"] for s in steps_full]
    assert [s["unique_evaluations"] for s in steps_cut] == [s["unique_evaluations"] for s in steps_full]


@pytest.mark.parametrize("tail", ["complete", "partial"])
def test_resume_drops_a_step_line_written_after_the_last_resume_state(tmp_path, tail):
    with pytest.raises(Interrupt):
        run(build(config()), tmp_path / "cut", on_step=[interrupt_after(2)])
    steps = tmp_path / "cut" / "steps.jsonl"
    lines = steps.read_text().splitlines()
    # a crash between the steps.jsonl line and the resume state: step 3's line, whole or cut short
    extra = lines[-1].replace('"step": 2', '"step": 3')
    steps.write_text("\n".join(lines) + "\n" + (extra + "\n" if tail == "complete" else extra[:20]))
    run(build(config()), tmp_path / "cut", resume=True)
    run(build(config()), tmp_path / "full")
    for a, b in zip(trajectory(tmp_path / "full"), trajectory(tmp_path / "cut")):
        np.testing.assert_array_equal(a, b)
    assert [s["step"] for s in read_steps(steps)] == list(range(1, 9))


def test_killed_subprocess_resumes_to_the_same_final_state(tmp_path):
    cfg = json.loads(json.dumps(CONFIG))
    cfg["planner"].update(n_trajectories=256, horizon=8, n_inner_iterations=3)  # slower steps to kill into
    cfg["run"]["max_steps"] = 30
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    cmd = [sys.executable, "-m", "flatplay.cli", "plan", "--config", str(path)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "cut")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    steps = tmp_path / "cut" / "steps.jsonl"
    deadline = time.monotonic() + 120
    while (not steps.exists() or len(steps.read_text().splitlines()) < 3) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before_kill = len(read_steps(steps))
    assert 3 <= done_before_kill < 30, "the run finished before it could be killed"
    out = subprocess.run(cmd + ["--out", str(tmp_path / "cut"), "--resume"], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    full = subprocess.run(cmd + ["--out", str(tmp_path / "full")], capture_output=True, text=True, env=env)
    assert full.returncode == 0, full.stderr
    for a, b in zip(trajectory(tmp_path / "full"), trajectory(tmp_path / "cut")):
        np.testing.assert_array_equal(a, b)


def test_resume_with_a_different_config_is_refused_in_one_line(tmp_path):
    with pytest.raises(Interrupt):
        run(build(config()), tmp_path / "cut", on_step=[interrupt_after(1)])
    path = tmp_path / "cfg.yaml"
    changed = json.loads(json.dumps(CONFIG))
    changed["planner"]["horizon"] = 5
    path.write_text(yaml.safe_dump(changed))
    out = subprocess.run([sys.executable, "-m", "flatplay.cli", "plan", "--config", str(path), "--out",
                          str(tmp_path / "cut"), "--resume"], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1].endswith("(planner.horizon differs)")
    assert "Traceback" not in out.stderr


def test_score_cache_is_saved_step_by_step_and_later_chunks_are_ignored(tmp_path):
    with pytest.raises(Interrupt):
        run(build(config(cache=True)), tmp_path / "cut", on_step=[interrupt_after(3)])
    chunks = sorted(p.name for p in (tmp_path / "cut" / CACHE_DIR).glob("*.npz"))
    assert chunks[-1] == "000003.npz" and len(chunks) >= 2  # one file per step that scored new states
    saved2, saved3 = RunDir(tmp_path / "cut").saved_cache(2), RunDir(tmp_path / "cut").saved_cache(3)
    n2, n3 = len(saved2["cache_keys"]), len(saved3["cache_keys"])
    assert 0 < n2 < n3 and len(set(saved3["cache_keys"].tolist())) == n3  # chunks hold only new entries
    # a crash after writing step 4's chunk but before resume.npz: resuming at step 3 ignores it
    shutil.copy(tmp_path / "cut" / CACHE_DIR / "000003.npz", tmp_path / "cut" / CACHE_DIR / "000004.npz")
    assert len(RunDir(tmp_path / "cut").saved_cache(3)["cache_keys"]) == n3
