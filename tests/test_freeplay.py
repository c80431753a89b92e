"""Free play end to end: run directories with a classifier and a tiny CLIP, exact dedupe, refusals."""

import dataclasses
import json

import imageio.v2 as imageio
import numpy as np
import pytest
import torch
import yaml

from flatplay.cli import main as flatplay_main
from flatplay.envs import make_core
from flatplay.scorers.checkpoint import make_meta, save_export
from flatplay.scorers.flatnet import build_flatnet
from flatplay.errors import ConfigError
from plan import config as plan_config
from plan.cli import main as plan_main, parse
from plan.config import Schedule, TermConfig, from_dict, register_term
from plan.freeplay import FreePlay, build
from flatplay.runs import OUTPUTS, read_steps, read_trajectory
from plan.rundir import read_config

torch.set_num_threads(1)

SMALL_GRID = {"width": 10, "height": 10, "n_pixels": 8, "size": 4, "step_x": 2, "step_y": 2}
TINY_PLANNER = {"horizon": 3, "n_trajectories": 12, "elites_size": 3, "n_inner_iterations": 2}


def tiny_flatnet_export(path, render_params=SMALL_GRID):
    """A random compact flatnet with a small ShapeGridWorld render spec, as a portable export."""
    torch.manual_seed(0)
    meta = make_meta("flatnet", {"arch": "compact", "input_size": 28, "num_classes": 10},
                     [str(i) for i in range(10)], normalization={"mean": [0.5], "std": [0.5]},
                     render={"env": "shapegrid", "params": make_core("shapegrid", **render_params).params_dict()})
    return save_export(path / "tiny.safetensors", build_flatnet("compact", 10, 28).state_dict(), meta)


def write_config(tmp_path, semantics, regularity_weight=0.5, grid=SMALL_GRID, max_steps=3, **run):
    cfg = {"env": {"name": "shapegrid", "params": dict(grid)},
           "reward": {"semantics": semantics,
                      "regularity": {"weight": regularity_weight, "params": {"precision": 1}}},
           "planner": dict(TINY_PLANNER), "run": {"max_steps": max_steps, "seed": 0, "judge": False, **run}}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path, cfg


def check_run_dir(out, steps, categories, image_px=40):
    for name in OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    records = read_steps(out / "steps.jsonl")
    assert [r["step"] for r in records] == list(range(1, steps + 1))
    for r in records:
        assert set(r["terms"]) == {"semantics", "regularity"}
        assert 0.0 <= r["entropy"] <= 1.0 and r["top_class"] in categories and 0 < r["top_prob"] <= 1
        assert r["rair"] == r["terms"]["regularity"] <= 0.0
        assert r["terms"]["semantics"] == pytest.approx(-r["entropy"])
        assert r["reward"] == pytest.approx(r["terms"]["semantics"] + 0.5 * r["terms"]["regularity"])
        assert 0 < r["unique_evaluations"] <= r["evaluations"] and r["seconds"] > 0
    with np.load(out / "trajectory.npz") as d:
        states, actions, valid = d["states"], d["actions"], d["valid"]
    assert states.shape[0] == steps + 1 and actions.shape[0] == steps and valid.shape == (steps,)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == steps
    assert summary["top_class"] == records[-1]["top_class"] and summary["top_prob"] == records[-1]["top_prob"]
    assert summary["evaluations"] == sum(r["evaluations"] for r in records)
    assert summary["unique_evaluations"] == sum(r["unique_evaluations"] for r in records)
    assert summary["final_state"] == states[-1].tolist()
    for key, value in read_trajectory(out).items():
        np.testing.assert_array_equal(value, {"states": states, "actions": actions, "valid": valid}[key])
    assert len(imageio.mimread(out / "animation.gif")) == steps + 1
    assert imageio.imread(out / "final.png").shape[:2] == (image_px, image_px)


def test_classifier_run_writes_every_file(tmp_path):
    export = tiny_flatnet_export(tmp_path)
    path, _ = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)})
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "run")]) == 0
    check_run_dir(tmp_path / "run", 3, [str(i) for i in range(10)])
    assert read_config(tmp_path / "run") == parse(["--config", str(path)])[0]  # config.yaml round trip


def test_tiny_clip_run_writes_every_file(tmp_path, tiny_clip_spec):
    categories = ["house", "bird", "tree"]
    grid = {**SMALL_GRID, "width": 16, "height": 16}  # 64 px renders: the tiny CLIP's input size
    path, _ = write_config(tmp_path, {"weight": 1.0, "scorer": tiny_clip_spec, "categories": categories,
                                      "params": {"alpha_l": 0.3, "beta_i": 0.3}}, grid=grid)
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "run")]) == 0
    check_run_dir(tmp_path / "run", 3, categories, image_px=64)


def test_dedupe_and_cache_are_exact(tmp_path):
    export = tiny_flatnet_export(tmp_path)
    _, data = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)}, cache=True)
    reward = build(from_dict(data)).reward
    core = reward.core
    state = core.reset(np.random.default_rng(0), 1)[0]
    actions = np.random.default_rng(1).uniform(-1, 1, (16, 4, core.action_dim))
    actions[8:] = actions[:8]  # duplicates for sure
    states = core.rollout(state, actions)[0].reshape(-1, core.state_dim)
    reward.reset(state)
    deduped = reward.parts(states)
    every = reward.score(states)
    np.testing.assert_allclose(deduped, every, rtol=1e-6, atol=1e-9)
    n_distinct = len(np.unique(core.key(states)))
    assert reward.n_evaluations == 64 and reward.n_unique == n_distinct <= 32
    again = reward.parts(states[::-1])  # all cached: nothing new is scored
    assert reward.n_unique == n_distinct
    np.testing.assert_array_equal(again, deduped[::-1])


def test_record_is_the_total_reward_of_the_real_state(tmp_path):
    """The step record goes through the planner's (2.29): same terms, weights and sum, bit for bit."""
    export = tiny_flatnet_export(tmp_path)
    _, data = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)}, max_steps=2)
    play = FreePlay(build(from_dict(data)))
    play.start(play.core.reset(np.random.default_rng(0), 1)[0])
    record = play.step()
    parts = play.reward.score(play.state[None])[0]
    assert record["terms"] == dict(zip(play.names, parts.tolist()))
    assert record["reward"] == float(play.reward.total(play.state[None], play.t - 1)[0])
    assert record["reward"] == 1.0 * parts[0] + 0.5 * parts[1]
    assert record["top_class"] in [str(i) for i in range(10)] and record["rair"] == record["terms"]["regularity"]


def test_schedules_by_hand():
    ramp = Schedule(kind="linear", start=0.0, end=1.0, ramp_start=10, ramp_end=20)
    assert [ramp.at(t) for t in (0, 10, 15, 20, 99)] == [0.0, 0.0, 0.5, 1.0, 1.0]
    steps = Schedule(kind="steps", milestones=[5, 10], values=[0.0, 0.5, 2.0])
    assert [steps.at(t) for t in (0, 4, 5, 9, 10, 50)] == [0.0, 0.0, 0.5, 0.5, 2.0, 2.0]


def test_scheduled_weight_is_applied_per_step(tmp_path):
    export = tiny_flatnet_export(tmp_path)
    _, data = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)}, max_steps=3)
    data["reward"]["regularity"]["schedule"] = {"kind": "steps", "milestones": [2], "values": [0.0, 3.0]}
    play = FreePlay(build(from_dict(data)))
    play.start(play.core.reset(np.random.default_rng(0), 1)[0])
    weights = [play.step()["weights"]["regularity"] for _ in range(3)]
    assert weights == [0.0, 0.0, 3.0]


class Result:
    def __init__(self, returncode, stderr):
        self.returncode, self.stderr = returncode, stderr


@pytest.fixture
def run_cli(capsys):
    """``flatplay plan ARGS`` through the real dispatcher, in this process (fast)."""
    def run(*args):
        capsys.readouterr()
        code = flatplay_main(["plan", *args])
        return Result(code, capsys.readouterr().err)
    return run


def test_misfit_scorer_is_refused_in_one_line(tmp_path, run_cli):
    export = tiny_flatnet_export(tmp_path)  # trained on 4 px cells
    path, _ = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)}, grid={**SMALL_GRID, "size": 5})
    out = run_cli("--config", str(path), "--out", str(tmp_path / "run"))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "50x50" in out.stderr and "40x40" in out.stderr
    assert not (tmp_path / "run").exists()  # refused before the run started
    path, _ = write_config(tmp_path, {"weight": 1.0, "scorer": str(export)}, grid={**SMALL_GRID, "invert": False})
    out = run_cli("--config", str(path), "--out", str(tmp_path / "run"))
    assert out.returncode == 2 and "env.params.invert" in out.stderr


@pytest.mark.parametrize("override, message", [
    (["--reward.semantics.weight", "1"], "reward.semantics.scorer is required"),
    (["--planner.horizon", "zero"], "planner.horizon"),
    (["--planner.cost_along_trajectory", "mean"], "cost_along_trajectory"),
    (["--planner.n_inner_iterations", "0"], "planner.n_inner_iterations"),
    (["--reward.regularity.params", '{"precison": 1}'],
     "reward.regularity.params.precison is not a parameter of Regularity (known: precision, granularity"),
    (["--reward.semantics.params", '{"alpah_l": 0.5}'], "reward.semantics.params.alpah_l is not a parameter"),
    (["--reward.semantics.params", '{"categories": ["1"]}'], "reward.semantics.params.categories is not a parameter"),
    (["--env.name", "shapegird"], "env.name must be one of"),
])
def test_bad_config_is_refused_in_one_line(tmp_path, run_cli, override, message):
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump({"env": {"name": "shapegrid", "params": SMALL_GRID},
                                    "reward": {"regularity": {"weight": 1.0}}, "planner": TINY_PLANNER}))
    out = run_cli("--config", str(path), "--out", str(tmp_path / "run"), *override)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and message in out.stderr
    assert not (tmp_path / "run").exists()  # refused before the run started


def test_demo_writes_a_full_run_directory(tmp_path, tiny_flatnet_export, capsys):
    out = tmp_path / "demo"
    # any dotted config override passes on to the demo config (here: a tiny model instead of builtin:digits)
    assert flatplay_main(["demo", "--out", str(out), "--steps", "1",
                          "--reward.semantics.scorer", str(tiny_flatnet_export)]) == 0
    for name in OUTPUTS:
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text())["steps"] == 1
    assert "flatplay demo: the reward model made" in capsys.readouterr().out
    assert flatplay_main(["demo", "--out", str(out), "--steps", "0"]) == 2  # one-line refusal, exit 2
    assert flatplay_main(["demo", "--out", str(out), "--resume"]) == 2  # only dotted config overrides pass on


def test_hooks_see_every_step_of_every_seed(tmp_path):
    """plan.cli.main(argv, on_start=, on_step=, on_end=): the hook points for experiment tracking."""
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump({"env": {"name": "shapegrid", "params": SMALL_GRID},
                                    "reward": {"regularity": {"weight": 1.0, "params": {"precision": 1}}},
                                    "planner": TINY_PLANNER, "run": {"max_steps": 2, "judge": False}}))
    events = []
    code = plan_main(["--config", str(path), "--out", str(tmp_path / "runs"), "--seeds", "0,1"],
                     on_start=[lambda d: events.append(("start", d.name))],
                     on_step=[lambda r, state: events.append(("step", r["step"], state.shape))],
                     on_end=[lambda d: events.append(("end", d.name))])
    assert code == 0
    per_seed = [("step", 1, (18,)), ("step", 2, (18,))]  # 8 pixels: [x.., y.., current, t]
    assert events == [("start", "seed_0"), *per_seed, ("end", "seed_0"),
                      ("start", "seed_1"), *per_seed, ("end", "seed_1")]
    assert json.loads((tmp_path / "runs" / "aggregate.json").read_text())["seeds"] == [0, 1]
    for seed in (0, 1):
        assert yaml.safe_load((tmp_path / "runs" / f"seed_{seed}" / "config.yaml").read_text())["run"]["seed"] == seed


# --- a reward term defined outside the package: one registration ---------------------------------------
@dataclasses.dataclass
class NoveltyConfig(TermConfig):
    """-scale * L1 distance of a state from the episode's initial state."""

    scale: float = 1.0

    def check(self, where):
        if self.scale <= 0:
            raise ConfigError(f"{where}.scale must be > 0, got {self.scale}")


class Novelty:
    needs_images = False

    def __init__(self, scale):
        self.scale = scale

    def reset(self, initial_state, initial_image):
        self.initial = np.asarray(initial_state, dtype=np.float64)

    def __call__(self, states, images=None):
        return -self.scale * np.abs(states - self.initial).sum(-1)


@pytest.fixture
def registered(monkeypatch):
    """Forget the terms a test registers (and the RewardConfig made from them) afterwards."""
    monkeypatch.setattr(plan_config, "RewardConfig", plan_config.RewardConfig)
    names = list(plan_config.TERMS)
    yield
    for name in [n for n in plan_config.TERMS if n not in names]:
        del plan_config.TERMS[name]


def test_register_term_adds_a_term_to_config_cli_and_free_play(tmp_path, registered, capsys):
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump({"env": {"name": "shapegrid", "params": SMALL_GRID},
                                    "reward": {"regularity": {"weight": 1.0, "params": {"precision": 1}}},
                                    "planner": TINY_PLANNER, "run": {"max_steps": 3, "judge": False}}))
    def stop(record, state):
        if record["step"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # a run directory written before the registration
        plan_main(["--config", str(path), "--out", str(tmp_path / "before")], on_step=[stop])

    register_term("novelty", NoveltyConfig, lambda cfg, ctx: Novelty(cfg.scale))
    with pytest.raises(ConfigError, match="'novelty' is already registered"):
        register_term("novelty", NoveltyConfig, lambda cfg, ctx: Novelty(cfg.scale))
    with pytest.raises(ConfigError, match="must be a dataclass subclass of plan.config.TermConfig"):
        register_term("other", dict, lambda cfg, ctx: None)
    cfg, _ = parse(["--config", str(path), "--reward.novelty.weight", "0.5", "--reward.novelty.scale", "2"])
    assert cfg.reward.novelty == NoveltyConfig(weight=0.5, scale=2.0)
    capsys.readouterr()
    assert flatplay_main(["plan", "--config", str(path), "--reward.novelty.weight", "0.5",
                          "--reward.novelty.scale", "-1", "--out", str(tmp_path / "bad")]) == 2
    assert "reward.novelty.scale must be > 0, got -1.0" in capsys.readouterr().err

    out = tmp_path / "run"
    assert plan_main(["--config", str(path), "--reward.novelty.weight", "0.5", "--reward.novelty.scale", "2",
                      "--out", str(out)]) == 0
    records = read_steps(out / "steps.jsonl")
    states = read_trajectory(out)["states"]
    for r, state in zip(records, states[1:]):
        assert list(r["terms"]) == ["regularity", "novelty"] and r["weights"]["novelty"] == 0.5
        assert r["terms"]["novelty"] == -2.0 * np.abs(state - states[0]).sum()  # by hand
        assert r["reward"] == r["terms"]["regularity"] + 0.5 * r["terms"]["novelty"]
    assert read_config(out).reward.novelty.scale == 2.0  # in config.yaml
    # the run written before the registration resumes: the new term keeps its default (off)
    assert plan_main(["--config", str(path), "--out", str(tmp_path / "before"), "--resume"]) == 0
    assert [list(r["terms"]) for r in read_steps(tmp_path / "before" / "steps.jsonl")] == [["regularity"]] * 3
