"""One process per run directory (issue 11): the folder lock, and two processes on one --out."""

import signal
import subprocess
import sys
import time

import pytest
import yaml

from flatplay import atomic
from flatplay.cli import main as flatplay_main
from flatplay.errors import FlatplayError
from helpers_rundir import CMD, ENV, assert_same_results, config_data, plan_subprocess, snapshot, write_config

HOLD = ("import sys\nfrom flatplay.atomic import folder_lock\n"
        "with folder_lock(sys.argv[1]):\n    print('held', flush=True)\n    sys.stdin.read()\n")


@pytest.fixture
def holder():
    """A second process that holds the lock of a folder until the test ends."""
    procs = []

    def hold(folder):
        proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, env=ENV)
        assert proc.stdout.readline().strip() == "held"
        procs.append(proc)
        return proc
    yield hold
    for proc in procs:
        proc.stdin.close()
        proc.wait(timeout=30)


def test_folder_lock_admits_one_holder_at_a_time(tmp_path):
    folder = tmp_path / "out"
    with atomic.folder_lock(folder) as lock:
        assert lock == folder / atomic.LOCK_NAME and lock.read_text().strip().isdigit()
        with pytest.raises(FlatplayError, match=rf"{folder} is in use by another process \(pid \d+\); try later"):
            with atomic.folder_lock(folder, hint="; try later"):
                pass
        with pytest.raises(FlatplayError, match="in use"):
            atomic.check_unlocked(folder)
    atomic.check_unlocked(folder)  # released with the block
    with atomic.folder_lock(folder):
        pass
    atomic.check_unlocked(tmp_path / "never_made")  # a folder without a lock file is free, and stays absent
    assert not (tmp_path / "never_made").exists()


def test_a_second_process_on_a_locked_run_directory_is_refused_in_one_line(tmp_path, holder, capsys):
    cfg = write_config(tmp_path)
    out = tmp_path / "run"
    proc = holder(out)
    before = snapshot(out)
    for extra in ([], ["--resume"]):
        capsys.readouterr()
        assert flatplay_main(["plan", "--config", str(cfg), "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert err.strip().splitlines() == [f"flatplay plan: error: {out} is in use by another process "
                                            f"(pid {proc.pid}); wait for it to end or choose another --out"]
    seeds = tmp_path / "seeds"
    holder(seeds)  # a multi-seed command holds its --out too
    assert flatplay_main(["plan", "--config", str(cfg), "--out", str(seeds), "--seeds", "0,1"]) == 2
    assert "in use by another process" in capsys.readouterr().err
    assert snapshot(out) == before and sorted(p.name for p in seeds.iterdir()) == [atomic.LOCK_NAME]


def test_two_plan_processes_on_one_run_directory_do_not_mix(tmp_path):
    data = config_data(max_steps=12, cache=False)
    data["planner"].update(horizon=8, n_trajectories=256, n_inner_iterations=3)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    first = subprocess.Popen(CMD + ["--config", str(cfg), "--out", str(out)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, env=ENV)
    steps = out / "steps.jsonl"
    deadline = time.monotonic() + 120
    while (not steps.exists() or len(steps.read_text().splitlines()) < 2) and first.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    second = plan_subprocess(["--config", cfg, "--out", out, "--resume"])
    still_running = first.poll() is None
    first.send_signal(signal.SIGKILL)
    first.wait()
    assert still_running, "the first run finished before the second could try"
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert second.stderr.strip().splitlines() == [f"flatplay plan: error: {out} is in use by another process "
                                                  f"(pid {first.pid}); wait for it to end or choose another --out"]
    resumed = plan_subprocess(["--config", cfg, "--out", out, "--resume"])  # the kernel dropped the lock
    assert resumed.returncode == 0, resumed.stderr
    assert plan_subprocess(["--config", cfg, "--out", tmp_path / "full"]).returncode == 0
    assert_same_results(out, tmp_path / "full")
