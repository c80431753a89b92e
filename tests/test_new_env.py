"""A third environment added from a test module with one ``register_env`` line (issue 10).

BeadLine: ``n_beads`` beads on a line of ``length`` cells, drawn as a strip of black squares on white.
It is defined here (a few dozen lines), registered with one line, and then runs through
``flatplay plan`` (semantics with a tiny flatnet trained on nothing + RaIR), ``flatplay compare``
(false-positive entropy, rollouts from its true creations), a training data module and the closeness
reward, with no change to any other project file. The steps it follows are docs/INTERFACES.md
"How to add an environment".
"""

import dataclasses
import json
from typing import Any, ClassVar

import numpy as np
import pytest
import torch
import yaml

from flatplay.envs import core_class, env_names, make_core, register_env
from flatplay.envs.actions import to_steps
from flatplay.envs.core import EnvCore
from flatplay.envs.params import Checker
from flatplay.errors import ConfigError

torch.set_num_threads(1)
_check = Checker("BeadLine")
SHAPES = {"left": lambda n, L: np.arange(n), "right": lambda n, L: np.arange(L - n, L),
          "spread": lambda n, L: np.rint(np.linspace(0, L - 1, n))}


@dataclasses.dataclass(frozen=True)
class BeadParams:
    length: int = 12  # cells on the line
    n_beads: int = 4
    size: int = 4     # px per cell
    step: int = 2     # largest move per action, in cells

    def __post_init__(self):
        for name, low in (("length", 2), ("n_beads", 1), ("size", 1), ("step", 1)):
            object.__setattr__(self, name, _check.integer(name, getattr(self, name), low))
        _check.check(self.n_beads <= self.length, f"n_beads must be <= length, got {self.n_beads}")


class BeadCore(EnvCore):
    """State ``[x_1, ..., x_n, current, t]``; action ``[dx]`` moves bead ``current`` by
    ``to_steps(dx, step)`` cells (rejected off the line or onto a bead), then focus passes on."""

    name: ClassVar[str] = "beads"
    title: ClassVar[str] = "BeadLine"
    params_cls: ClassVar[type] = BeadParams
    render_params: ClassVar[tuple[str, ...]] = ("length", "size")

    state_dim = property(lambda self: self.params.n_beads + 2)
    action_dim = property(lambda self: 1)
    image_shape = property(lambda self: (self.params.size, self.params.length * self.params.size, 3))
    n_objects = property(lambda self: self.params.n_beads)

    def reset(self, rng, n):
        x = np.argsort(rng.random((n, self.params.length)), axis=1)[:, :self.params.n_beads]
        return np.concatenate([x, np.zeros((n, 2))], axis=1).astype(np.float64)

    def step(self, states, actions):
        s = np.array(states, dtype=np.float64)
        x, cur = s[..., :-2], s[..., -2].astype(np.int64)
        pos = np.take_along_axis(x, cur[..., None], -1)[..., 0]
        target = pos + to_steps(np.asarray(actions)[..., 0], self.params.step)
        free = ~((x == target[..., None]).sum(-1) > (target == pos))  # own cell counts as free
        valid = (target >= 0) & (target < self.params.length) & free
        np.put_along_axis(x, cur[..., None], np.where(valid, target, pos)[..., None], -1)
        s[..., :-2], s[..., -2] = x, (cur + 1) % self.params.n_beads
        return s, valid

    def focus(self, states, i):
        out = np.array(states, dtype=np.float64)
        out[..., -2], out[..., -1] = i, 0
        return out

    def render(self, states):
        s = np.asarray(states, dtype=np.float64)
        cells = np.arange(self.params.length)
        lit = (np.rint(s[..., :-2, None]) == cells).any(-2)  # [..., length]
        row = np.repeat(np.where(lit, 0, 255).astype(np.uint8), self.params.size, axis=-1)
        return np.broadcast_to(row[..., None, :, None], s.shape[:-1] + self.image_shape).copy()

    def entities(self, states, kind=None):
        return np.asarray(states, dtype=np.float64)[..., :-2, None]

    def observed(self, states):
        return np.sort(np.asarray(states, dtype=np.float64)[..., :-2], axis=-1)

    def creation_categories(self, **options: Any):
        return list(SHAPES)

    def true_creations(self, rng, n, split="heldout", **options: Any):
        labels = [list(SHAPES)[k % len(SHAPES)] for k in range(n)]
        return np.stack([self.creation_state(name) for name in labels]), labels

    def creation_state(self, name):
        _check.check(name in SHAPES, f"creation must be one of {list(SHAPES)}, got {name!r}")
        return np.concatenate([SHAPES[name](self.params.n_beads, self.params.length), [0, 0]]).astype(np.float64)

    def closeness_points(self, states):
        return self.observed(states)[..., None]  # bead positions in order: one 1-D point each


register_env("beads", BeadCore, gym_id="flatplay-test/BeadLine-v0")

# ------------------------------------------------------------------------------------------------

PARAMS = {"length": 12, "n_beads": 4, "size": 4}


def tiny_bead_flatnet(path) -> str:
    """A random compact flatnet for the three bead shapes with the BeadLine render spec."""
    from flatplay.scorers.checkpoint import save_export, scorer_metadata
    from flatplay.scorers.flatnet import build_flatnet

    torch.manual_seed(0)
    meta = scorer_metadata("flatnet", {"arch": "compact", "input_size": 12, "num_classes": 3}, list(SHAPES),
                           normalization={"mean": [0.5], "std": [0.5]},
                           render={"env": "beads", "params": make_core("beads", **PARAMS).params_dict()})
    return str(save_export(path / "beads.safetensors", build_flatnet("compact", 3, 12).state_dict(), meta))


def test_one_line_registers_the_env_in_the_table_and_gymnasium():
    import gymnasium

    assert env_names()[:2] == ["shapegrid", "tangram"] and "beads" in env_names()
    assert core_class("beads") is BeadCore and make_core("beads", length=5).params.length == 5
    register_env("beads", BeadCore, gym_id="flatplay-test/BeadLine-v0")  # the same line again: no-op
    with pytest.raises(ConfigError, match=r"^env.name must be one of \['shapegrid', 'tangram', .*'beads'.*got 'bead'$"):
        make_core("bead")
    with pytest.raises(ConfigError, match="already registered"):
        register_env("beads", type("Other", (BeadCore,), {}))
    with pytest.raises(ConfigError, match="Other.name is 'beads', it must be 'other'"):
        register_env("other", type("Other", (BeadCore,), {}))
    with pytest.raises(ConfigError, match=r"^BeadLine: unknown parameter 'width'"):
        make_core("beads", width=3)
    env = gymnasium.make("flatplay-test/BeadLine-v0", render_mode="rgb_array", length=6, n_beads=2)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4,) and info == {"valid": True} and env.render().shape == (4, 24, 3)


def test_bead_dynamics_by_hand():
    core = make_core("beads", **PARAMS)
    s = np.array([0.0, 1.0, 5.0, 11.0, 0.0, 0.0])  # bead 0 in focus
    nxt, valid = core.step(np.stack([s, s, core.focus(s, 3), core.focus(s, 2)]),
                           np.array([[1.0], [0.3], [1.0], [-1.0]]))
    # +2 cells: 0 -> 2; +1 cell: onto bead 1, rejected; bead 3 +2: off the line; bead 2 -2: 5 -> 3
    assert nxt[:, :4].tolist() == [[2, 1, 5, 11], [0, 1, 5, 11], [0, 1, 5, 11], [0, 1, 3, 11]]
    assert valid.tolist() == [True, False, False, True] and nxt[:, 4].tolist() == [1, 1, 0, 3]
    image = core.render(s[None])[0]
    assert image.shape == (4, 48, 3) and (image[:, ::4, 0] == 0).sum(1).tolist() == [4, 4, 4, 4]


def test_plan_runs_with_semantics_and_rair(tmp_path):
    from plan.cli import main as plan_main
    from flatplay.runs import read_steps

    cfg = {"env": {"name": "beads", "params": PARAMS},
           "reward": {"semantics": {"weight": 1.0, "scorer": tiny_bead_flatnet(tmp_path)},
                      "regularity": {"weight": 0.5, "params": {"precision": 1}}},
           "planner": {"horizon": 3, "n_trajectories": 12, "elites_size": 3, "n_inner_iterations": 2},
           "run": {"max_steps": 4, "seed": 0}}
    (tmp_path / "beads.yaml").write_text(yaml.safe_dump(cfg))
    assert plan_main(["--config", str(tmp_path / "beads.yaml"), "--out", str(tmp_path / "run")]) == 0
    records = read_steps(tmp_path / "run" / "steps.jsonl")
    assert [r["step"] for r in records] == [1, 2, 3, 4]
    assert all(set(r["terms"]) == {"semantics", "regularity"} and r["top_class"] in SHAPES for r in records)
    with np.load(tmp_path / "run" / "trajectory.npz") as d:
        states = d["states"]
    assert states.shape == (5, 6)
    beads = states[:, :4]
    assert ((beads >= 0) & (beads < 12)).all() and all(len(set(row)) == 4 for row in beads.tolist())
    # a scorer trained on other renders is refused by the env's render parameters
    cfg["env"]["params"] = {**PARAMS, "size": 5}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="renders"):
        plan_main(["--config", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "bad")])


def test_compare_measures_fp_entropy_and_rollouts(tmp_path):
    from flatplay.cli import main

    spec = tiny_bead_flatnet(tmp_path)
    out = tmp_path / "cmp"
    assert main(["compare", spec, "--samples.n_random", "16", "--samples.n_true", "6", "--samples.n_rollouts",
                 "2", "--samples.rollout_steps", "5", "--bootstrap.n", "20", "--progress", "false",
                 "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["env"]["name"] == "beads"  # from the scorer's render spec
    assert doc["samples"]["rollout_starts"] == ["left", "right"]
    (model,) = doc["models"]
    assert 0.0 <= model["false_positive"]["entropy"]["mean"] <= 1.0
    assert model["false_positive"]["entropy"]["n"] == 16
    assert np.array(model["noise"]["entropy"]).shape == (2, 6)  # 2 rollouts, 5 steps + the start


def test_data_module_draws_creations_and_random_renders():
    from flatplay.data import random_arrangements
    from train.datamodules import ClipRendersDataModule

    dm = ClipRendersDataModule(labelled="creations", env="beads", env_params=PARAMS, creations_size=9,
                               random_size=5, val_random=3, image_size=16, batch_size=64)
    assert dm.categories == ["left", "right", "spread"] and dm.metadata()["render"]["env"] == "beads"
    dm.setup("fit")
    x, target, labelled = dm._tensors["train"]
    assert x.shape == (7 + 5, 16, 16, 3) and int(labelled.sum()) == 7 and (target[~labelled] == -1).all()
    assert dm._tensors["val_tp"][0].shape[0] == 2 and dm._tensors["val_fp"][0].shape[0] == 3
    images, targets = random_arrangements("beads", PARAMS, 3, num_classes=3, seed=0)
    core = make_core("beads", **PARAMS)
    assert np.array_equal(images, core.render(core.reset(np.random.default_rng(0), 3)))
    assert np.allclose(targets, 1 / 3)


def test_closeness_needs_only_the_core_points():
    from flatplay.rewards.closeness import Closeness

    core = make_core("beads", **PARAMS)
    dense, sparse = Closeness(core, "left", kind="dense"), Closeness(core, "left", epsilon=0.5)
    assert sparse.n_dims == 4
    s = np.array([[1.0, 0.0, 2.0, 3.0, 0, 0], [0.0, 1.0, 2.0, 6.0, 0, 0], [4.0, 5.0, 6.0, 7.0, 2, 0]])
    # bead order does not matter (the image does not show it); beads off by 0, 3, and 4 cells each
    assert dense(s) == pytest.approx([0.0, -3.0, -8.0]) and sparse(s).tolist() == [0.0, -1.0, -4.0]
    assert sparse.reached(s).tolist() == [True, False, False]
    with pytest.raises(ConfigError, match="creation must be one of"):
        Closeness(core, "zigzag")
