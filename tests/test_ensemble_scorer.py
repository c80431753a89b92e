"""The ``ensemble:SPEC,SPEC`` scorer (flatplay/scorers/ensemble.py): the mean belief of its members."""

from __future__ import annotations

import numpy as np
import pytest

from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError
from flatplay.rewards import SemanticsReward
from flatplay.rewards.entropy import entropy, softmax
from flatplay.scorers import load_scorer
from flatplay.scorers.fits import check_scorer_fits
from helpers_clip import make_tiny_clip_dir, make_tiny_flatnet_export


@pytest.fixture(scope="module")
def two_flatnets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ensemble")
    return [str(make_tiny_flatnet_export(folder / f"net{s}.safetensors", seed=s)) for s in (0, 1)]


def test_belief_is_the_mean_of_the_members_beliefs(two_flatnets):
    a, b = two_flatnets
    core = make_core("shapegrid")
    images = core.render(core.reset(np.random.default_rng(0), 9))
    ens = load_scorer(f"ensemble:{a}, {b}")
    p_a, p_b = (softmax(load_scorer(s).logits(images)) for s in (a, b))
    assert not np.allclose(p_a, p_b, atol=1e-3)  # the members differ, so the mean is a real mixture
    p = softmax(ens.logits(images))
    np.testing.assert_allclose(p, (p_a + p_b) / 2, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-6)
    # the mean of a distribution with itself is that distribution
    np.testing.assert_allclose(softmax(load_scorer(f"ensemble:{a},{a}").logits(images)), p_a, rtol=1e-5, atol=1e-7)
    assert ens.categories == list("0123456789") and ens.meta["kind"] == "ensemble"
    assert ens.meta["members"] == [a, b] and ens.meta["render"]["env"] == "shapegrid"
    assert "architecture" not in ens.meta  # per-member metadata is not claimed for the ensemble


def test_semantics_reward_is_minus_the_entropy_of_the_mean_belief(two_flatnets):
    a, b = two_flatnets
    core = make_core("shapegrid")
    states = core.reset(np.random.default_rng(3), 6)
    images = core.render(states)
    reward = SemanticsReward(load_scorer(f"ensemble:{a},{b}"))  # a classifier: tau 1
    mean = (softmax(load_scorer(a).logits(images)) + softmax(load_scorer(b).logits(images))) / 2
    np.testing.assert_allclose(reward(None, images), -entropy(mean, normalize=True), rtol=1e-5, atol=1e-7)
    # the entropy of the mean is at least the mean of the entropies (concavity): disagreement costs reward
    each = [entropy(softmax(load_scorer(s).logits(images)), normalize=True) for s in (a, b)]
    assert np.all(-reward(None, images) >= (each[0] + each[1]) / 2 - 1e-9)
    # bound to the grid core the ensemble reads states, bit for bit what its renders give
    reward.bind(core)
    assert not reward.needs_images
    assert np.array_equal(reward.evaluate(states, None)["reward"], reward.evaluate(states, images)["reward"])
    check_scorer_fits(reward.scorer, core, "shapegrid")
    with pytest.raises(ConfigError, match="trained on 'shapegrid' renders"):
        check_scorer_fits(reward.scorer, make_core("tangram"), "tangram")


def test_clip_members_average_at_their_own_temperature(tmp_path):
    specs = [make_tiny_clip_dir(tmp_path / f"clip{s}", seed=s) for s in (0, 1)]
    cats = ["a square", "a circle", "a cross"]
    images = np.random.default_rng(0).integers(0, 256, (4, 64, 64, 3), dtype=np.uint8)
    members = [load_scorer(s, categories=cats) for s in specs]
    ens = load_scorer("ensemble:" + ",".join(specs), categories=cats)
    mean = sum(softmax(m.logits(images)) for m in members) / 2  # logits = logit_scale * cosine
    np.testing.assert_allclose(softmax(ens.logits(images)), mean, rtol=1e-4, atol=1e-6)
    assert ens.state_logits(make_core("tangram")) is None  # CLIP members render


def test_bad_ensembles_are_one_line(two_flatnets, tmp_path):
    a, _ = two_flatnets
    other = str(make_tiny_flatnet_export(tmp_path / "abc.safetensors", categories=("x", "y", "z")))
    cases = [(f"ensemble:{a}", ConfigError, "two or more"),
             (f"ensemble:{a},", ConfigError, "two or more"),
             (f"ensemble:{a},ensemble:{a},{a}", ConfigError, "cannot be an ensemble"),
             (f"ensemble:{a},{other}", FlatplayError, "share their categories"),
             (f"ensemble:{a},{tmp_path / 'missing.safetensors'}", FlatplayError, "ensemble member .*does not exist"),
             (f"ensemble:{a},builtin:nope", ConfigError, "ensemble member builtin:nope: .*no builtin model")]
    for spec, error, message in cases:
        with pytest.raises(error, match=message) as info:
            load_scorer(spec)
        assert "\n" not in str(info.value)
    # the same classes, trained on other renders
    coloured = str(make_tiny_flatnet_export(tmp_path / "colour.safetensors", env_params={"color": True}))
    with pytest.raises(FlatplayError, match="trained on the same renders"):
        load_scorer(f"ensemble:{a},{coloured}")


def test_free_play_with_an_ensemble_reward_through_the_cli(tmp_path, capsys):
    import json

    import yaml

    from flatplay.cli import main as flatplay_main

    grid = {"width": 10, "height": 10, "n_pixels": 8, "size": 4, "step_x": 2, "step_y": 2}
    core = make_core("shapegrid", **grid)
    files = [str(make_tiny_flatnet_export(tmp_path / f"m{seed}.safetensors", seed=seed, env_params=grid,
                                          input_size=28)) for seed in (0, 1)]
    spec = "ensemble:" + ",".join(files)
    cfg = {"env": {"name": "shapegrid", "params": grid},
           "reward": {"semantics": {"weight": 1.0, "scorer": spec, "params": {"tau": 1.0}}},
           "planner": {"horizon": 3, "n_trajectories": 12, "elites_size": 3, "n_inner_iterations": 2},
           "run": {"max_steps": 2, "seed": 0, "judge": False}}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert flatplay_main(["plan", "--config", str(path), "--out", str(tmp_path / "run")]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["steps"] == 2 and summary["top_class"] in list("0123456789")
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["reward"]["semantics"]["scorer"] == spec
    # the final state's reward is minus the normalised entropy of the two members' mean belief
    final = np.asarray([summary["final_state"]])
    mean = sum(softmax(load_scorer(f).logits(core.render(final))) for f in files) / 2
    assert summary["top_prob"] == pytest.approx(mean.max(), rel=1e-5)
    # a member that does not fit the env is refused in one line, before a run folder exists
    capsys.readouterr()
    code = flatplay_main(["plan", "--config", str(path), "--out", str(tmp_path / "wide"),
                          "--reward.semantics.scorer", f"ensemble:{files[0]},{files[1]}", "--env.params",
                          json.dumps({**grid, "size": 5})])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "wide").exists()
