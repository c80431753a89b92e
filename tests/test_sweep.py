"""``flatplay sweep`` (plan/sweep/): a tiny grid through the local executor and through a local Ray,
a worker SIGKILLed mid-run then --resume, a failing setting, bad configs, ids and summaries.

The grid is 2 horizons x 2 aggregations x 2 seeds of dense closeness on Tangram with a tiny planner
(16 trajectories, 1 inner iteration, 16 steps), the cheapest free play there is.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from flatplay.cli import main as flatplay_main
from plan.sweep import results as R
from plan.sweep.cli import main as sweep_main
from plan.sweep.config import Axis, Search, SweepConfig, validate
from plan.sweep.settings import expand, setting_id

ROOT = Path(__file__).resolve().parents[1]
BASE = str(ROOT / "configs/plan/tangram_closeness_house.yaml")
STEPS = 16
TINY = {"base": BASE,
        "overrides": {"planner.n_trajectories": 16, "planner.elites_size": 4, "planner.n_inner_iterations": 1,
                      "run.max_steps": STEPS, "run.animation_frames": 2},
        "axes": [{"key": "planner.horizon", "values": [2, 4]},
                 {"key": "planner.cost_along_trajectory", "values": ["sum", "best"]}],
        "seeds": "0-1",
        "metrics": ["reached", "first_reached_step", "reward", "steps", "evaluations"]}
IDS = ["horizon=2,cost_along_trajectory=sum", "horizon=2,cost_along_trajectory=best",
       "horizon=4,cost_along_trajectory=sum", "horizon=4,cost_along_trajectory=best"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def write_config(path: Path, **changes) -> Path:
    path.write_text(yaml.safe_dump({**TINY, **changes}, sort_keys=False))
    return path


def metric_rows(out: Path) -> list[tuple]:
    """sweep.csv without the timing column."""
    return [tuple(v for k, v in r.items() if k != "seconds") for r in R.read_sweep_csv(out / "sweep.csv")]


def run_record(d: Path) -> dict:
    """Everything a run leaves that does not depend on timing."""
    with np.load(d / "trajectory.npz") as t:
        traj = {k: t[k].copy() for k in t.files}
    steps = [json.loads(line) for line in (d / "steps.jsonl").read_text().splitlines()]
    for s in steps:
        s.pop("seconds", None)
    summary = json.loads((d / "summary.json").read_text())
    for k in ("seconds", "planning_seconds"):
        summary.pop(k)
    return {"traj": traj, "steps": steps, "summary": summary}


def assert_same_runs(a: Path, b: Path) -> None:
    for sid in IDS:
        for seed in (0, 1):
            ra, rb = run_record(a / sid / f"seed_{seed}"), run_record(b / sid / f"seed_{seed}")
            assert ra["steps"] == rb["steps"], (sid, seed)
            assert ra["summary"] == rb["summary"], (sid, seed)
            for k in ra["traj"]:
                np.testing.assert_array_equal(ra["traj"][k], rb["traj"][k])


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("sweep_local")
    cfg = write_config(tmp / "tiny.yaml")
    assert sweep_main(["--config", str(cfg), "--out", str(tmp / "out"), "--workers", "2", "--progress", "false"]) == 0
    return tmp / "out"


def test_local_sweep_writes_runs_and_results(local_sweep):
    out = local_sweep
    rows = R.read_sweep_csv(out / "sweep.csv")
    assert [(r["setting"], r["seed"]) for r in rows] == [(s, str(k)) for s in IDS for k in (0, 1)]
    for r in rows:
        d = out / r["setting"] / f"seed_{r['seed']}"
        summary = json.loads((d / "summary.json").read_text())
        # each row is that run's summary.json (the run is an ordinary flatplay plan run directory)
        assert r["error"] == ""
        assert r["reward"] == repr(summary["reward"])
        assert r["steps"] == str(summary["steps"]) == str(STEPS)
        assert r["reached"] == ("1" if summary["closeness_reached"] else "0")
        assert r["horizon"] in ("2", "4") and r["cost_along_trajectory"] in ("sum", "best")
        saved = yaml.safe_load((d / "config.yaml").read_text())
        assert saved["planner"]["horizon"] == int(r["horizon"])
        assert saved["planner"]["cost_along_trajectory"] == r["cost_along_trajectory"]
        assert saved["run"]["seed"] == int(r["seed"]) and saved["planner"]["n_trajectories"] == 16
    summary = R.read_sweep_csv(out / "summary.csv")
    assert [s["setting"] for s in summary] == IDS
    for s in summary:
        rewards = [float(r["reward"]) for r in rows if r["setting"] == s["setting"]]
        assert float(s["reward_mean"]) == pytest.approx(np.mean(rewards))
        assert min(rewards) - 1e-12 <= float(s["reward_lo"]) <= float(s["reward_hi"]) <= max(rewards) + 1e-12
        assert s["runs"] == "2" and s["failed"] == "0" and s["reached_n"] == "2"
    md = (out / "summary.md").read_text()
    assert md.count("\n| ") == 1 + len(IDS) and "0/2" in md
    assert {p.name for p in (out / "plots").iterdir()} >= {"reward.png", "reached.png", "steps.png"}
    # best.yaml is a ready plan config: the plan parser reads it and it is one of the settings
    from plan.cli import parse

    cfg, _ = parse(["--config", str(out / "best.yaml")])
    assert (cfg.planner.horizon, cfg.planner.cost_along_trajectory, cfg.run.seed) in \
        {(2, "sum", 0), (2, "best", 0), (4, "sum", 0), (4, "best", 0)}


def test_resume_of_finished_sweep_runs_nothing_and_fresh_start_is_refused(local_sweep, tmp_path, capsys):
    cfg = write_config(tmp_path / "tiny.yaml")
    before = {p: p.stat().st_mtime_ns for p in local_sweep.glob("*/seed_*/summary.json")}
    assert sweep_main(["--config", str(cfg), "--out", str(local_sweep), "--resume", "--progress", "false"]) == 0
    assert "(8 finished, 0 to run)" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in local_sweep.glob("*/seed_*/summary.json")} == before
    assert flatplay_main(["sweep", "--config", str(cfg), "--out", str(local_sweep)]) == 2
    err = capsys.readouterr().err.strip()
    assert "already holds a sweep" in err and "\n" not in err


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _lines(path: Path) -> int:
    try:
        return len(path.read_text().splitlines())
    except OSError:
        return 0


def kill_mid_run(out: Path, busy_pids, stop: threading.Event | None = None, timeout: float = 120) -> Path | None:
    """SIGKILL the one busy worker while its run directory holds a run between its first and last
    step; returns that run directory. The worker is frozen (SIGSTOP) before the check so that the
    run cannot finish between the check and the kill."""
    deadline = time.time() + timeout
    while time.time() < deadline and not (stop is not None and stop.is_set()):
        for d in sorted(out.glob("*/seed_*")):
            if (d / "summary.json").exists() or not 2 <= _lines(d / "steps.jsonl") < STEPS:
                continue
            pids = busy_pids()
            if len(pids) != 1:
                continue
            os.kill(pids[0], signal.SIGSTOP)
            if 2 <= _lines(d / "steps.jsonl") < STEPS and not (d / "summary.json").exists():
                os.kill(pids[0], signal.SIGKILL)
                return d
            os.kill(pids[0], signal.SIGCONT)
        time.sleep(0.003)
    return None


def test_worker_killed_mid_run_then_resume_ends_identical(local_sweep, tmp_path):
    cfg = write_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flatplay.cli", "sweep", "--config", str(cfg), "--out", str(out),
           "--workers", "1", "--max_retries", "0", "--progress", "false"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    killed = kill_mid_run(out, lambda: [p for p in _children(proc.pid) if "spawn_main" in _cmdline(p)])
    log, _ = proc.communicate(timeout=300)
    assert killed is not None, log
    assert proc.returncode == 1, log  # the killed run failed (no retries), the others finished
    rows = R.read_sweep_csv(out / "sweep.csv")
    failed = [r for r in rows if r["error"]]
    assert [(r["setting"], r["seed"]) for r in failed] == [(killed.parent.name, killed.name[5:])]
    assert "worker process died" in failed[0]["error"]
    assert not (killed / "summary.json").exists() and (killed / "error.txt").exists()
    assert sum(1 for r in rows if not r["error"]) == 7
    # --resume continues the interrupted run from its directory: every run ends as in the uninterrupted sweep
    assert sweep_main(["--config", str(cfg), "--out", str(out), "--resume", "--progress", "false"]) == 0
    assert not (killed / "error.txt").exists()
    assert metric_rows(out) == metric_rows(local_sweep)
    assert_same_runs(out, local_sweep)


def test_ray_executor_same_metrics_and_retry_after_worker_death(local_sweep, tmp_path):
    ray = pytest.importorskip("ray")
    # 2 CPUs per run on a 2-CPU Ray: one run at a time, so the busy worker is the one to kill
    cfg = write_config(tmp_path / "tiny.yaml", resources={"cpus": 2, "gpus": 0})
    out = tmp_path / "out"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        stop = threading.Event()
        killed: list = []
        busy = lambda: [int(p.name) for p in Path("/proc").iterdir()  # noqa: E731
                        if p.name.isdigit() and _cmdline(int(p.name)).startswith("ray::run_trial")]
        killer = threading.Thread(target=lambda: killed.append(kill_mid_run(out, busy, stop)))
        killer.start()
        try:
            rc = sweep_main(["--config", str(cfg), "--out", str(out), "--executor", "ray",
                             "--max_retries", "2", "--progress", "false"])
        finally:
            stop.set()
            killer.join()
    finally:
        ray.shutdown()
    assert rc == 0
    assert killed and killed[0] is not None  # one run's worker died mid-run; Ray retried it from its directory
    assert metric_rows(out) == metric_rows(local_sweep)
    assert_same_runs(out, local_sweep)


def test_failing_setting_is_recorded_and_the_rest_finish(tmp_path, capsys):
    cfg = write_config(tmp_path / "fail.yaml", seeds="0", overrides={**TINY["overrides"], "run.max_steps": 2}, axes=[{
        "name": "reward", "values": [
            {"label": "closeness"},
            {"label": "missing-scorer", "reward.semantics.weight": 1.0,
             "reward.semantics.scorer": str(tmp_path / "missing.safetensors")}]}])
    out = tmp_path / "out"
    assert flatplay_main(["sweep", "--config", str(cfg), "--out", str(out), "--progress", "false"]) == 1
    rows = {r["setting"]: r for r in R.read_sweep_csv(out / "sweep.csv")}
    assert set(rows) == {"reward=closeness", "reward=missing-scorer"}
    assert rows["reward=closeness"]["error"] == "" and rows["reward=closeness"]["steps"] == "2"
    err = rows["reward=missing-scorer"]["error"]
    assert "missing.safetensors" in err and "\n" not in err
    assert "FAILED" in capsys.readouterr().out
    assert (out / "reward=missing-scorer/seed_0/error.txt").exists()
    summary = {s["setting"]: s for s in R.read_sweep_csv(out / "summary.csv")}
    assert summary["reward=missing-scorer"]["failed"] == "1"
    assert yaml.safe_load((out / "best.yaml").read_text())["reward"]["semantics"]["weight"] == 0.0


@pytest.mark.parametrize("change, words", [
    ({"axes": [{"key": "planner.no_such_key", "values": [1, 2]}]}, "no_such_key"),
    ({"axess": []}, "axess"),
    ({"axes": [{"key": "planner.horizon", "values": []}]}, "values is empty"),
    ({"metrics": ["reached", "happiness"]}, "'happiness' is not a metric"),
    ({"resources": {"cpus": 0}}, "resources.cpus must be > 0"),
    ({"resources": {"cpus": 1, "gpus": 1.5}}, "resources.gpus"),
    ({"resources": {"cpus": 1, "memory": 3}}, "memory"),
    ({"axes": [{"key": "env.params.x_step", "values": [4, -1]}]}, "x_step"),
    ({"axes": [{"key": "planner.horizon", "values": [2, "many"]}]}, "planner.horizon"),
    ({"base": "no/such/plan.yaml"}, "no/such/plan.yaml"),
])
def test_bad_sweep_config_one_line_exit_2(tmp_path, capsys, change, words):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump({**TINY, **change}))
    assert flatplay_main(["sweep", "--config", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flatplay sweep: error:") and "\n" not in err, err
    assert words in err, err
    assert not (tmp_path / "out").exists()


def test_setting_ids_grid_order_and_samples():
    cfg = SweepConfig(base=BASE, axes=[Axis(key="planner.horizon", values=[4, 8]),
                                       Axis(name="agg", values=[{"label": "sum-gamma", "planner.cost_along_trajectory": "sum-gamma",
                                                                 "planner.discount_factor": 0.9},
                                                                {"planner.cost_along_trajectory": "best"}])])
    validate(cfg)
    settings = expand(cfg)
    assert [s.id for s in settings] == ["horizon=4,agg=sum-gamma", "horizon=4,agg=cost_along_trajectory=best",
                                        "horizon=8,agg=sum-gamma", "horizon=8,agg=cost_along_trajectory=best"]
    assert settings[0].overrides == {"planner.horizon": 4, "planner.cost_along_trajectory": "sum-gamma",
                                     "planner.discount_factor": 0.9}
    long = setting_id({"x" * 100: "1", "y" * 100: "2"})
    assert len(long) == 120 and long == setting_id({"x" * 100: "1", "y" * 100: "2"})
    assert setting_id({"scorer": "runs/a b/c.ckpt"}) == "scorer=runs_a_b_c.ckpt"
    for kind in ("random", "quasi"):
        cfg = SweepConfig(base=BASE, search=Search(kind=kind, count=12, seed=3),
                          axes=[Axis(key="planner.init_std", low=0.2, high=1.0, log=True),
                                Axis(key="planner.n_trajectories", low=16, high=256, integer=True)])
        validate(cfg)
        a, b = expand(cfg), expand(cfg)
        assert [s.id for s in a] == [s.id for s in b] and len(a) == 12  # stable
        for s in a:
            assert 0.2 <= s.values["init_std"] <= 1.0 and float(f"{s.values['init_std']:.4g}") == s.values["init_std"]
            assert isinstance(s.values["n_trajectories"], int) and 16 <= s.values["n_trajectories"] <= 256
            assert s.id == f"init_std={s.values['init_std']:.6g},n_trajectories={s.values['n_trajectories']}"
    assert expand(SweepConfig(base=BASE))[0].id == "base"


def test_summary_counts_and_means_by_hand():
    cfg = SweepConfig(base=BASE, metrics=["reached", "first_reached_step", "top_class"])
    settings = expand(cfg)
    runs = [R.Run(settings[0], k, Path(f"/x/seed_{k}")) for k in range(4)]
    rows = [R.Row(runs[0], {"reached": True, "first_reached_step": 10, "top_class": "house"}, 1.0),
            R.Row(runs[1], {"reached": False, "first_reached_step": None, "top_class": "tree"}, 3.0),
            R.Row(runs[2], {"reached": True, "first_reached_step": 20, "top_class": "house"}, 2.0),
            R.Row(runs[3], {}, None, "FlatplayError: broken")]
    e = R.summarize_setting(cfg, settings[0], rows)
    assert (e["runs"], e["failed"], e["seconds"]) == (4, 1, 2.0)
    assert e["metrics"]["reached"]["count"] == 2 and e["metrics"]["reached"]["n"] == 3
    assert e["metrics"]["reached"]["mean"] == pytest.approx(2 / 3)
    assert e["metrics"]["first_reached_step"]["mean"] == 15 and e["metrics"]["first_reached_step"]["n"] == 2
    assert 10 <= e["metrics"]["first_reached_step"]["lo"] <= 15 <= e["metrics"]["first_reached_step"]["hi"] <= 20
    assert (e["metrics"]["top_class"]["mode"], e["metrics"]["top_class"]["mode_count"]) == ("house", 2)
    assert R.fmt_stats(e["metrics"]["reached"]) == "2/3"
    assert R.metric_value({"judge": {"verdict": "house"}, "closeness_reached": True}, "judge.verdict") == "house"
    assert R.metric_value({"closeness_reached": True}, "reached") is True
    assert R.metric_value({"closeness_reached": True}, "judge.verdict") is None
