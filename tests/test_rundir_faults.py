"""Run directories under faults (issue 11).

- A SIGKILL at every kind of write (config, steps line, resume state, each score-cache chunk,
  trajectory, images, summary), one after another in one run directory, then ``--resume``: the
  same run as an uninterrupted one, and no temp file left (fault hook ``FLATPLAY_KILL_AT``).
- A damaged or foreign run directory is refused on ``--resume`` before the first step, in one line
  naming the file and the problem, and is left unchanged; post hoc readers refuse it too.
- SIGTERM and Ctrl-C stop with one line saying how to resume (exit 143 / 130); ``--resume`` of a
  missing or empty folder starts a run and says so; finished seeds are left untouched.
- A full disk, bad output paths and values accepted without notice get one line, exit 2.
"""

import errno
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from flatplay import atomic
from flatplay.cli import main as flatplay_main
from flatplay.errors import FlatplayError
from helpers_rundir import (CMD, ENV, assert_same_results, config_data, finished_run, interrupted_run,
                            plan_subprocess, snapshot, write_config)
from flatplay import runs
from plan.cli import parse_seeds
from plan.compare import posthoc


@pytest.fixture
def plan_cli(capsys):
    """``flatplay plan ARGS`` through the real dispatcher, in this process: (status, stdout, stderr)."""
    def call(*args):
        capsys.readouterr()
        code = flatplay_main(["plan", *[str(a) for a in args]])
        out = capsys.readouterr()
        return code, out.out, out.err
    return call


def visible_lines(err):
    """The lines a terminal shows of stderr: a progress bar redraws itself after each carriage
    return and clears itself at the end."""
    return [shown for line in err.split("\n") if (shown := line.rsplit("\r", 1)[-1].strip())]


def assert_one_line_refusal(code, err, *parts):
    assert code == 2, err
    assert "Traceback" not in err
    lines = visible_lines(err)
    assert len(lines) == 1 and lines[0].startswith("flatplay plan: error: "), err
    for part in parts:
        assert part in lines[0], (part, lines[0])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run, an interrupted one (after step 3 of 5) and a finished one."""
    base = tmp_path_factory.mktemp("ref")
    return {"full": finished_run(base / "full"), "cut": interrupted_run(base / "cut", at=3, max_steps=5),
            "cfg": write_config(base), "cut_cfg": _config_file(base / "cut.yaml", max_steps=5)}


def _config_file(path, **run):
    path.write_text(yaml.safe_dump(config_data(**run)))
    return path


# --- SIGKILL at every kind of write ----------------------------------------------------------------
def test_sigkill_at_every_kind_of_write_then_resume_gives_the_same_run(tmp_path, reference):
    chunks = sorted(p.name for p in (reference["full"] / runs.CACHE_DIR).glob("*.npz"))
    assert len(chunks) == 4  # every step scored new states: one chunk each
    kills = (["config.yaml", "resume.npz:1", "steps.jsonl:1", f"resume_cache/{chunks[0]}", "resume.npz:2"]
             + [f"resume_cache/{c}" for c in chunks[1:]]
             + ["trajectory.npz", "final.png", "animation.gif", "rewards.png", "summary.json"])
    out = tmp_path / "run"
    args = ["--config", reference["cfg"], "--out", out, "--resume"]
    for kill_at in kills:
        proc = plan_subprocess(args, kill_at=kill_at)
        assert proc.returncode == -signal.SIGKILL, (kill_at, proc.stderr)
        if kill_at != "steps.jsonl:1":  # an atomic write leaves its half-written temp file behind
            assert [p for p in out.rglob(".*") if atomic.is_temp(p)], kill_at
    proc = plan_subprocess(args)
    assert proc.returncode == 0, proc.stderr
    assert not [p for p in out.rglob(".*") if atomic.is_temp(p)]  # cleaned on the next start
    assert_same_results(out, reference["full"])
    with np.load(out / "resume.npz") as a, np.load(reference["full"] / "resume.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in b.files) and a.files == b.files
    for chunk in chunks:
        with np.load(out / runs.CACHE_DIR / chunk) as a, np.load(reference["full"] / runs.CACHE_DIR / chunk) as b:
            assert all(np.array_equal(a[k], b[k]) for k in b.files)


def test_temp_files_of_interrupted_writes_are_removed_on_the_next_start(tmp_path, reference, plan_cli):
    out = tmp_path / "cut"
    shutil.copytree(reference["cut"], out)
    # what SIGKILL mid-write leaves, with today's names and with those before the .tmp- mark
    temps = [out / ".resume.npz.tmp-k2j3h4g5.npz", out / ".steps.jsonl.a8s7d6f5.jsonl",
             out / runs.CACHE_DIR / ".000004.npz.q1w2e3r4.npz", out / runs.CACHE_DIR / ".000004.npz.tmp-zz.npz"]
    for t in temps:
        t.write_bytes(b"PK\x03\x04 half an archive")
    keep = out / ".gitignore"  # hidden files that are no temp stay
    keep.write_text("*\n")
    code, _, err = plan_cli("--config", reference["cut_cfg"], "--out", out, "--resume")
    assert code == 0, err
    assert not any(t.exists() for t in temps) and keep.exists()
    full = finished_run(tmp_path / "full", max_steps=5)
    assert_same_results(out, full)


# --- damaged run directories ------------------------------------------------------------------------
def _npz(path, **changes):
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value(arrays[key]) if callable(value) else value
    atomic.write_npz(path, **arrays)


def _lines(path, edit):
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(edit(lines)))


def _set(array, index, value):
    array = array.copy()
    array[index] = value
    return array


def _pickled_npz(path):
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["states"] = np.array([{"a": 1}, None], dtype=object)
    np.savez(path, **arrays)


R, S, C = runs.RESUME, runs.STEPS, runs.CACHE_DIR
D = 14  # the state of 6 pixels: x, y of each, the pixel in focus and for how long
DAMAGES = {
    # resume.npz
    "resume truncated": (lambda d: (d / R).write_bytes((d / R).read_bytes()[:300]), R, "not a readable .npz"),
    "resume random bytes": (lambda d: (d / R).write_bytes(np.random.default_rng(0).bytes(2000)), R,
                            "not a readable .npz"),
    "resume object array": (lambda d: _pickled_npz(d / R), R, "object array"),
    "resume single array": (lambda d: np.save(open(d / R, "wb"), np.zeros(3)), R, "not an .npz archive"),
    "resume without icem_rng": (lambda d: _npz(d / R, icem_rng=None), R, "lacks the entry 'icem_rng'"),
    "resume without states": (lambda d: _npz(d / R, states=None), R, "lacks the entry 'states'"),
    "negative step": (lambda d: _npz(d / R, step=np.array(-1)), R, "step -1 is impossible"),
    "step past max_steps": (lambda d: _npz(d / R, step=np.array(99)), R, "step 99 is impossible"),
    "step of the wrong kind": (lambda d: _npz(d / R, step=np.array(3.0)), R, "entry 'step' has dtype float64"),
    "step past the states": (lambda d: _npz(d / R, step=np.array(4)), R, "entry 'states' has shape"),
    "rng garbage": (lambda d: _npz(d / R, icem_rng=np.array("{not json")), R, "'icem_rng' is not a planner"),
    "rng of another generator": (lambda d: _npz(d / R, icem_rng=np.array(json.dumps(
        {"bit_generator": "MT19937", "state": {"key": [1], "pos": 0}}))), R, "'icem_rng' is not a planner"),
    "rng state garbage": (lambda d: _npz(d / R, icem_rng=np.array(json.dumps(
        {"bit_generator": "PCG64", "state": {"state": "x", "inc": 1}, "has_uint32": 0, "uinteger": 0}))),
        R, "'icem_rng' is not a planner"),
    "NaN state": (lambda d: _npz(d / R, states=lambda s: _set(s, (2, 0), np.nan)), R, "NaN"),
    "state that does not follow": (lambda d: _npz(d / R, states=lambda s: _set(s, (3, 0), s[3, 0] + 1)), R,
                                   "state 3 does not follow"),
    "planner mean of another horizon": (lambda d: _npz(d / R, icem_mean=np.zeros((5, 2))), R, "'icem_mean' has shape"),
    # steps.jsonl
    "steps deleted": (lambda d: (d / S).unlink(), S, "is missing but resume.npz is at step 3"),
    "steps truncated": (lambda d: (d / S).write_bytes((d / S).read_bytes()[:-40]), S, "holds 2 complete step lines"),
    "steps emptied": (lambda d: (d / S).write_text(""), S, "holds 0 complete step lines"),
    "steps garbled": (lambda d: _lines(d / S, lambda ls: [ls[0], "}{ garbage\n", ls[2]]), S,
                      "line 2 is not a JSON record"),
    "steps not UTF-8": (lambda d: (d / S).write_bytes(b"\xff\xfe" + (d / S).read_bytes()), S, "not UTF-8"),
    "steps out of order": (lambda d: _lines(d / S, lambda ls: [ls[1], ls[0], ls[2]]), S,
                           "line 1 is the record of step 2"),
    "steps of another run": (lambda d: _lines(d / S, lambda ls: [ls[0], ls[1], ls[2].replace('"action": [',
                                                                                         '"action": [0.5, ')]),
                             S, "line 3: 'action' disagrees"),
    "steps mixed by two writers": (lambda d: _lines(d / S, lambda ls: ls + ls[:2]), S, "more than an interrupted step"),
    "steps without terms": (lambda d: _lines(d / S, lambda ls: [ls[0], ls[1].replace('"terms"', '"trems"'), ls[2]]),
                            S, "line 2: 'terms' must hold"),
    # resume_cache/
    "stray file in cache": (lambda d: (d / C / "notes.txt").write_text("hi"), "notes.txt", "stray file"),
    "stray folder in cache": (lambda d: (d / C / "000002.npz.d").mkdir(), "000002.npz.d", "stray file"),
    "cache chunk truncated": (lambda d: (d / C / "000002.npz").write_bytes((d / C / "000002.npz").read_bytes()[:100]),
                              "000002.npz", "not a readable .npz"),
    "cache chunk without values": (lambda d: _npz(d / C / "000001.npz", cache_values=None), "000001.npz",
                                   "lacks the entry 'cache_values'"),
    "cache chunk with NaN": (lambda d: _npz(d / C / "000003.npz", cache_values=lambda v: _set(v, 0, np.nan)),
                             "000003.npz", "holds NaN"),
    "cache chunk copied": (lambda d: shutil.copy(d / C / "000001.npz", d / C / "000002.npz"), C,
                           "the same state in two chunks"),
    # config.yaml
    "config garbage": (lambda d: (d / "config.yaml").write_text("env: [unclosed\n"), "config.yaml", "not readable YAML"),
    "config deleted": (lambda d: (d / "config.yaml").unlink(), "config.yaml", "is missing but the folder holds"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_damaged_run_directory_is_refused_in_one_line_and_left_unchanged(tmp_path, reference, plan_cli, damage):
    make, file, problem = DAMAGES[damage]
    out = tmp_path / "cut"
    shutil.copytree(reference["cut"], out)
    make(out)
    before = snapshot(out)
    code, _, err = plan_cli("--config", reference["cut_cfg"], "--out", out, "--resume")
    assert_one_line_refusal(code, err, file, problem)
    assert snapshot(out) == before


FINISHED_DAMAGES = {
    "summary garbage": (lambda d: (d / "summary.json").write_text("{"), "summary.json", "not readable JSON"),
    "summary of another run": (lambda d: (d / "summary.json").write_text('{"steps": 2}'), "summary.json",
                               "does not describe the 4 steps"),
    "trajectory NaN": (lambda d: _npz(d / "trajectory.npz", states=lambda s: _set(s, (1, 1), np.nan)),
                       "trajectory.npz", "'states' holds NaN"),
    "trajectory without states": (lambda d: _npz(d / "trajectory.npz", states=np.zeros((0, D))), "trajectory.npz",
                                  "holds no states"),
    "trajectory truncated": (lambda d: (d / "trajectory.npz").write_bytes(b"PK\x03\x04"), "trajectory.npz",
                             "not a readable .npz"),
    "trajectory of another run": (lambda d: _npz(d / "trajectory.npz", valid=lambda v: ~v), "trajectory.npz",
                                  "'valid' disagrees"),
}


@pytest.mark.parametrize("damage", list(FINISHED_DAMAGES))
def test_damaged_finished_run_is_refused_on_resume_and_post_hoc(tmp_path, reference, plan_cli, damage):
    make, file, problem = FINISHED_DAMAGES[damage]
    out = tmp_path / "full"
    shutil.copytree(reference["full"], out)
    make(out)
    before = snapshot(out)
    code, _, err = plan_cli("--config", reference["cfg"], "--out", out, "--resume")
    assert_one_line_refusal(code, err, file, problem)
    assert snapshot(out) == before
    if file == "trajectory.npz" and "another run" not in damage:  # post hoc reads config + trajectory
        with pytest.raises(FlatplayError, match=problem):
            posthoc.load_run(out)


def test_post_hoc_reader_checks_the_trajectory_against_the_env(tmp_path, reference):
    out = tmp_path / "full"
    shutil.copytree(reference["full"], out)
    traj = runs.read_trajectory(out)
    assert traj["states"].shape == (5, D) and traj["actions"].shape == (4, 2) and traj["valid"].dtype == bool
    _npz(out / "trajectory.npz", states=lambda s: s[:, :10])
    with pytest.raises(FlatplayError, match=r"trajectory.npz: entry 'states' has shape \[5, 10\], expected \[\*, 14\]"):
        runs.read_trajectory(out)
    (out / "config.yaml").write_text("env: {name: nowhere}\n")
    with pytest.raises(FlatplayError, match="config.yaml: its env cannot be built here"):
        runs.read_trajectory(out)


# --- interruptions ------------------------------------------------------------------------------------
SLOW = {"planner": {"horizon": 8, "n_trajectories": 256, "elites_size": 5, "n_inner_iterations": 3}}


def _default_signals() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@pytest.mark.parametrize("sig, status, name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "Ctrl-C")])
def test_sigterm_and_ctrl_c_stop_resumably_with_one_line(tmp_path, sig, status, name):
    data = config_data(max_steps=12, cache=False)
    data["planner"].update(SLOW["planner"])
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / "cut"
    # the child gets the default SIGINT/SIGTERM handling whatever this process inherited: a shell starts
    # background jobs with SIGINT ignored, and Python then never raises KeyboardInterrupt (the run
    # would finish with exit 0, as it did under `bash -c '... &'`)
    proc = subprocess.Popen(CMD + ["--config", str(cfg), "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=ENV,  # bytes: text mode would turn the bar's \r into \n
                            preexec_fn=_default_signals)
    steps = out / "steps.jsonl"
    deadline = time.monotonic() + 120
    while (not steps.exists() or len(steps.read_text().splitlines()) < 2) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(sig)
    err = proc.communicate(timeout=120)[1].decode()
    assert proc.returncode == status, err
    assert "Traceback" not in err
    said = visible_lines(err)
    assert len(said) == 1 and said[0].startswith(f"flatplay plan: interrupted ({name}); "), err
    assert said[0].endswith(f"{out} is resumable: flatplay plan --config {cfg} --out {out} --resume")
    assert not (out / "summary.json").exists()
    resumed = plan_subprocess(["--config", cfg, "--out", out, "--resume"])
    assert resumed.returncode == 0, resumed.stderr
    full = plan_subprocess(["--config", cfg, "--out", tmp_path / "full"])
    assert full.returncode == 0, full.stderr
    assert_same_results(out, tmp_path / "full")


def test_resume_of_a_missing_or_empty_folder_starts_a_run_and_says_so(tmp_path, reference, plan_cli):
    for out in (tmp_path / "missing", tmp_path / "empty"):
        if out.name == "empty":
            out.mkdir()
        code, said, err = plan_cli("--config", reference["cfg"], "--out", out, "--resume")
        assert code == 0, err
        assert f"flatplay plan: {out} holds no run to resume; starting a new one" in said.splitlines()
        assert_same_results(out, reference["full"])


def test_resume_of_seeds_leaves_finished_seeds_untouched(tmp_path, reference, plan_cli):
    out = tmp_path / "seeds"
    code, _, err = plan_cli("--config", reference["cfg"], "--out", out, "--seeds", "0,1")
    assert code == 0, err
    stamps = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("seed_[01]/**/*") if p.is_file()}
    code, said, err = plan_cli("--config", reference["cfg"], "--out", out, "--seeds", "0-2", "--resume")
    assert code == 0, err
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in stamps} == stamps
    assert sorted(p for p in out.glob("seed_[01]/**/*") if p.is_file()) == sorted(stamps)
    lines = said.splitlines()
    assert f"flatplay plan: {out / 'seed_0'} finished before; left untouched" in lines
    assert f"flatplay plan: {out / 'seed_2'} holds no run to resume; starting a new one" in lines
    assert json.loads((out / "aggregate.json").read_text())["seeds"] == [0, 1, 2]
    assert (out / "seed_2" / "summary.json").is_file()


def test_resume_ignores_a_logging_setting(tmp_path, reference, plan_cli):
    """run.wandb changes what is logged, not the run: --resume does not compare it."""
    out = tmp_path / "cut"
    shutil.copytree(reference["cut"], out)
    saved = yaml.safe_load((out / "config.yaml").read_text())
    saved["run"]["wandb"] = {"mode": "offline", "project": "elsewhere"}
    (out / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    code, _, err = plan_cli("--config", reference["cut_cfg"], "--out", out, "--resume")
    assert code == 0, err
    code, _, err = plan_cli("--config", reference["cut_cfg"], "--out", tmp_path / "other", "--run.max_steps", "6")
    assert code == 0, err
    code, _, err = plan_cli("--config", reference["cut_cfg"], "--out", out, "--resume", "--run.max_steps", "6")
    assert_one_line_refusal(code, err, "run.max_steps differs")


# --- disk full, output paths, values accepted without notice ------------------------------------------
def test_disk_full_is_one_line_naming_the_file_and_the_run_resumes_once_space_is_freed(tmp_path, reference,
                                                                                       plan_cli, monkeypatch):
    real_replace = os.replace
    writes = {"n": 0}

    def replace(src, dst):
        if Path(dst).name == "resume.npz":
            writes["n"] += 1
            if writes["n"] == 3:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    out = tmp_path / "run"
    monkeypatch.setattr(atomic.os, "replace", replace)
    code, _, err = plan_cli("--config", reference["cfg"], "--out", out)
    assert_one_line_refusal(code, err, str(out / "resume.npz"), "no space left on device")
    assert not [p for p in out.rglob(".*") if atomic.is_temp(p)]
    monkeypatch.undo()

    real_fsync = os.fsync
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.ENOSPC, "full")))
    code, _, err = plan_cli("--config", reference["cfg"], "--out", out, "--resume")  # the steps line now
    assert_one_line_refusal(code, err, str(out / "steps.jsonl"), "no space left on device")
    monkeypatch.setattr(atomic.os, "fsync", real_fsync)
    code, _, err = plan_cli("--config", reference["cfg"], "--out", out, "--resume")
    assert code == 0, err
    assert_same_results(out, reference["full"])


def test_bad_output_folders_are_refused_before_any_work(tmp_path, reference, plan_cli, monkeypatch):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for out, problem in [(a_file, "is a file, not a folder"), (a_file / "run", "is a file, not a folder"),
                         ("/dev/null", "is under /dev"), ("/proc/flatplay", "is under /proc"),
                         ("", "--out must name a folder")]:
        code, _, err = plan_cli("--config", reference["cfg"], "--out", out)
        assert_one_line_refusal(code, err, problem)
    real_access = os.access  # root may write anywhere: make this test's folder read-only to access()
    monkeypatch.setattr(atomic.os, "access", lambda path, mode: not str(path).startswith(str(tmp_path))
                        and real_access(path, mode))
    code, _, err = plan_cli("--config", reference["cfg"], "--out", tmp_path / "ro" / "run")
    assert_one_line_refusal(code, err, f"{tmp_path} is not writable")
    assert not (tmp_path / "ro").exists()


@pytest.mark.parametrize("args, problem", [
    (["--seeds", "0-100000000"], "--seeds names 100000001 seeds, more than the 10000"),
    (["--seeds", "5-2"], "increasing ranges"),
    (["--seeds", "1,1"], "distinct"),
    (["--seeds", "-3"], "--seeds must"),
    (["--run.animation_fps", "0"], "run.animation_fps must be >= 1"),
    (["--run.animation_fps", "-4"], "run.animation_fps must be >= 1"),
    (["--run.seed", "-1"], "run.seed must be >= 0"),
    (["--planner.n_trajectories", "-5"], "planner.n_trajectories must be >= 1, got -5"),
    (["--planner.elites_size", "0"], "planner.elites_size must be >= 1, got 0"),
    (["--planner.elites_size", "30"], "planner.elites_size must be <= n_trajectories=24, got 30"),
    (["--planner.alpha", "1.5"], "planner.alpha must be in [0, 1], got 1.5"),
])
def test_values_once_accepted_without_notice_are_refused(tmp_path, reference, plan_cli, args, problem):
    code, _, err = plan_cli("--config", reference["cfg"], "--out", tmp_path / "run", *args)
    assert_one_line_refusal(code, err, problem)
    assert not (tmp_path / "run").exists()


def test_seed_ranges_are_sized_before_they_are_built():
    assert parse_seeds("0-3,7,10-11") == [0, 1, 2, 3, 7, 10, 11]
    assert len(parse_seeds("0-9999")) == 10000
    with pytest.raises(FlatplayError, match="more than the 10000"):
        parse_seeds(f"0-{10 ** 12}")  # instant: no list of 10^12 seeds is built


def test_demo_refusals(tmp_path, capsys):
    for args, problem in [(["--seed", "-1"], "--seed must be >= 0, got -1"), (["--out", ""], "--out must name a folder"),
                          (["--out", "/dev/null"], "is under /dev")]:
        capsys.readouterr()
        assert flatplay_main(["demo", *args]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and problem in err and "Traceback" not in err
