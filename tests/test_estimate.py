"""Say what will happen (issue 16): the run-time estimate before a slow run, and a progress bar that
moves within a planning step. No wall clock is asserted: the timings are replaced by hand-set ones."""

import json
import re

import numpy as np
import pytest
import yaml

from plan import estimate as est
from plan.cli import main as plan_main
from plan.config import from_dict
from plan.freeplay import FreePlay, build
from plan.icem import ICEM

GRID = {"width": 16, "height": 16, "n_pixels": 8, "size": 4, "step_x": 2, "step_y": 2}  # 64 px: the tiny CLIP's input
PLANNER = {"horizon": 4, "n_trajectories": 16, "elites_size": 4, "n_inner_iterations": 3,
           "fraction_elites_reused": 0.5}


def config(tmp_path, clip_spec, max_steps=3, **semantics):
    cfg = {"env": {"name": "shapegrid", "params": dict(GRID)},
           "reward": {"semantics": {"weight": 1.0, "scorer": clip_spec, "categories": ["house", "tree"], **semantics}},
           "planner": dict(PLANNER), "run": {"max_steps": max_steps, "seed": 0, "judge": False, "cache": True}}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path, cfg


def test_states_per_step_are_icem_s_own_count_and_the_planner_is_untouched():
    """P = 16, H = 4, 3 iterations, kappa = 4, zeta = 0.5 on the first step (no shifted elites yet):
    iteration 0: 16 sequences; 1: 16 + 2 kept elites; 2: 16 + 2 + the mean. (16 + 18 + 19) x 4 = 212."""
    from flatplay.envs import make_core

    core = make_core("shapegrid", **GRID)
    planner = ICEM(core.action_dim, rng=np.random.default_rng(5), **PLANNER)
    before = planner.state_dict()
    state = core.reset(np.random.default_rng(0), 1)[0]
    total, distinct = est.planned_states(planner, core, state)
    assert total == 212 and 0 < distinct <= total
    after = planner.state_dict()
    assert all(np.array_equal(before[k], after[k]) for k in before)  # memory and generator as they were
    first = planner.sample(16, planner.mean, planner.initial_std)  # the run's own first draw ...
    rolled = core.rollout(state, first)[0].reshape(-1, core.state_dim)
    sample = est.sample_states(ICEM(core.action_dim, rng=np.random.default_rng(5), **PLANNER), core, state, 1000)
    assert sorted(map(bytes, core.key(sample))) == sorted(set(map(bytes, core.key(rolled))))  # ... is what is timed


def test_seconds_per_state_doubles_the_batch_until_it_is_timed_long_enough(monkeypatch):
    clock = [0.0]
    sizes = []

    class Reward:  # every state takes 0.01 s of a fake clock
        def score(self, states):
            sizes.append(len(states))
            clock[0] += 0.01 * len(states)

    monkeypatch.setattr(est.time, "perf_counter", lambda: clock[0])
    assert est.seconds_per_state(Reward(), np.zeros((500, 3))) == pytest.approx(0.01)
    assert sizes == [1, 8, 16, 32, 32]  # warm-up, then 0.08 s, 0.16 s, 0.32 s >= MIN_TIMED_S, and 32 warm
    sizes.clear()
    assert est.seconds_per_state(Reward(), np.zeros((12, 3))) == pytest.approx(0.01)
    assert sizes == [1, 8, 12, 12]  # never more states than there are


def test_seconds_per_state_counts_the_warm_call_not_a_new_batch_size_s_set_up(monkeypatch):
    """The first call at each batch size costs 1 s more (a new shape's set-up, paid once in a run):
    8 states at 0.01 s are timed 1.08 s (>= MIN_TIMED_S), then again warm: 0.08 s / 8 = 0.01 s."""
    clock = [0.0]
    sizes = []

    class Reward:
        def score(self, states):
            clock[0] += 0.01 * len(states) + (0.0 if len(states) in sizes else 1.0)
            sizes.append(len(states))

    monkeypatch.setattr(est.time, "perf_counter", lambda: clock[0])
    assert est.seconds_per_state(Reward(), np.zeros((500, 3))) == pytest.approx(0.01)
    assert sizes == [1, 8, 8]


def test_durations_read_well_from_tenths_of_a_second_to_hours():
    assert [est._duration(x) for x in (0.314, 3.14, 31.4, 314.0, 31400.0)] == \
        ["0.31 s", "3.1 s", "31 s", "5 min", "8.7 h"]


def test_warning_says_how_long_and_the_way_out(tmp_path, tiny_clip_spec, monkeypatch, capsys):
    path, _ = config(tmp_path, tiny_clip_spec, max_steps=100)
    monkeypatch.setattr(est, "seconds_per_state", lambda reward, states: 0.5)
    monkeypatch.setattr(est, "planned_states", lambda planner, core, state: (212, 150))
    cfg = from_dict(yaml.safe_load(path.read_text()))
    e = est.estimate(build(cfg), 100)
    assert (e.states_per_step, e.distinct_per_step, e.seconds_per_step, e.seconds) == (212, 150, 75.0, 7500.0)
    line = est.warning(e, cfg)
    assert line == ("flatplay plan: this will take about 2.1 h (100 steps of about 75 s: 150 of 212 imagined states "
                    "per step are distinct, 0.5 s each to render and score); to go faster: "
                    "--reward.semantics.device cuda, a smaller planner (--planner.n_trajectories 4 "
                    "--planner.horizon 2: about 16 min), fewer --run.max_steps")
    assert est.warning(est.Estimate(212, 150, 0.5, 8), cfg) is None  # 600 s: not worth a line
    on_gpu = from_dict({**yaml.safe_load(path.read_text()),
                        "reward": {"semantics": {**yaml.safe_load(path.read_text())["reward"]["semantics"],
                                                 "device": "cuda"}}})
    assert "--reward.semantics.device" not in est.warning(e, on_gpu)

    # from the command line: the line comes once, before the first step, for every seed together
    monkeypatch.setattr(est, "planned_states", lambda planner, core, state: (212, 150))
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "runs"), "--seeds", "0-1",
                      "--run.max_steps", "3", "--planner.n_trajectories", "8", "--planner.horizon", "2",
                      "--planner.elites_size", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count("this will take about") == 0  # 2 runs x 3 steps x 75 s = 450 s < 600 s
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "long"), "--seeds", "0-1",
                      "--run.max_steps", "5", "--planner.n_trajectories", "8", "--planner.horizon", "2",
                      "--planner.elites_size", "2"]) == 0
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    assert first.startswith("flatplay plan: this will take about 12 min (2 runs, 10 steps of about 75 s")
    # a resumed command counts only the steps left: both seeds finished, nothing to say
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "long"), "--seeds", "0-1",
                      "--run.max_steps", "5", "--planner.n_trajectories", "8", "--planner.horizon", "2",
                      "--planner.elites_size", "2", "--resume"]) == 0
    assert "this will take" not in capsys.readouterr().out


def records_of(run_dir):
    lines = [json.loads(x) for x in (run_dir / "steps.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k != "seconds"} for r in lines]


def test_the_estimate_and_the_progress_hooks_change_nothing_in_the_run(tmp_path, tiny_clip_spec):
    """The planner copy, the reward reset and the timing leave the run bit-identical: steps.jsonl
    (but its seconds) and resume.npz are the same with and without them."""
    path, _ = config(tmp_path, tiny_clip_spec, batch_size=8)
    cfg = from_dict(yaml.safe_load(path.read_text()))
    told = []
    plain = FreePlay(build(cfg))
    plain.run(tmp_path / "plain")
    setup = build(cfg)
    e = est.estimate(setup, 3)
    assert e.states_per_step == 212 and 0 < e.distinct_per_step <= 212 and e.seconds_per_state > 0
    FreePlay(setup, on_iteration=[lambda done, n: told.append((done, n))]).run(tmp_path / "watched")
    assert records_of(tmp_path / "plain") == records_of(tmp_path / "watched")
    with np.load(tmp_path / "plain" / "resume.npz") as a, np.load(tmp_path / "watched" / "resume.npz") as b:
        assert sorted(a.files) == sorted(b.files) and all(np.array_equal(a[k], b[k]) for k in a.files)

    # the progress within a step: rising from just above 0 to 3 iterations, in chunks of 8 images
    assert {n for _, n in told} == {3}
    steps, current = [], []
    for done, _ in told:
        if current and done <= current[-1]:
            steps.append(current)
            current = []
        current.append(done)
    steps.append(current)
    assert len(steps) == 3  # one rising sequence per env step
    for seq in steps:
        assert seq[-1] == 3.0 and all(a < b for a, b in zip(seq, seq[1:]))
        assert [d for d in seq if d == int(d)] == [1.0, 2.0, 3.0]  # every iteration's end
    assert any(d != int(d) for d in steps[0])  # chunks of images within an iteration of the first step


def test_the_progress_bar_moves_within_the_first_step(tmp_path, tiny_clip_spec, capsys):
    path, _ = config(tmp_path, tiny_clip_spec, max_steps=1, batch_size=8)
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    frames = [f for f in err.replace("\r", "\n").splitlines() if re.search(r"\| \d+\.\d/1 \[", f)]
    shown = [float(re.search(r"\| (\d+\.\d)/1 \[", f).group(1)) for f in frames]
    assert any(0 < s < 1 for s in shown)  # before the one step ended the bar was part-way
    assert any("iCEM=1/3" in f for f in frames) and any("iCEM=2/3" in f for f in frames)
