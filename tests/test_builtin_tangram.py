"""builtin:tangram and builtin:tangram-base (issue 12, part 2): the shipped CLIP-architecture Tangram
reward models, the figure augmentations and Tangram training data they were trained on, and a tiny
run of both training stages (configs/train/tangram_base.yaml, configs/train/tangram_builtin.yaml)."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from flatplay.envs import geometry as geo
from flatplay.envs import make_core
from flatplay.errors import ConfigError
from flatplay.figures import (displace_pieces, figure_bounds, figure_names, figure_state, jitter_pieces,
                              mirror_figure, piece_area_fractions, place_figure, rotate_figure)
from flatplay.rewards.semantics import DEFAULT_BASELINE, SemanticsReward
from flatplay.scorers import load_scorer
from test_tangram import assert_legal

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def core():
    return make_core("tangram")


@pytest.fixture(scope="module")
def shipped():
    return load_scorer("builtin:tangram"), load_scorer("builtin:tangram-base")


@pytest.fixture(scope="module")
def library(core):
    return core.render(np.stack([figure_state(n, core) for n in figure_names()]))


@pytest.fixture(scope="module")
def scattered(core):
    return core.render(core.reset(np.random.default_rng(1), 200))


# --- figure augmentations (flatplay/figures.py) ------------------------------------------------------
def _corners(state):
    return geo.piece_vertices(np.asarray(state)[:28].reshape(7, 4))[geo.REAL_VERTEX]


def _pairwise(points):
    return np.linalg.norm(points[:, None] - points[None], axis=-1)


def test_piece_area_fractions_are_the_tangram_shares():
    np.testing.assert_allclose(piece_area_fractions(), [1 / 4, 1 / 4, 1 / 8, 1 / 16, 1 / 16, 1 / 8, 1 / 8])


@pytest.mark.parametrize("name", ["house", "swan", "cat"])
def test_mirror_reflects_every_corner_and_twice_is_the_identity(core, name):
    state = figure_state(name, core)
    mirrored = mirror_figure(state)
    centre = state[:28].reshape(7, 4)[:, 0].mean()
    a, b = _corners(state), _corners(mirrored)
    # corner sets per piece are reflections x -> 2c - x (in some order)
    for p in range(7):
        k = geo.REAL_VERTEX[:p].sum()
        n = geo.N_VERTICES[p]
        ref = np.c_[2 * centre - a[k:k + n, 0], a[k:k + n, 1]]
        d = np.linalg.norm(ref[:, None] - b[None, k:k + n], axis=-1)
        assert d.min(axis=1).max() < 1e-9
    np.testing.assert_allclose(mirror_figure(mirrored), state, atol=1e-12)
    assert_legal(core, mirrored[None])  # still in the canvas and overlap-free


def test_rotation_and_placement_are_rigid_and_stay_in_the_canvas(core):
    rng = np.random.default_rng(0)
    state = figure_state("bird", core)
    d0 = _pairwise(_corners(state))
    np.testing.assert_allclose(_pairwise(_corners(rotate_figure(state, 0.3))), d0, atol=1e-12)
    # a half turn maps every corner c to 2 m - c about the mean pivot m
    m = state[:28].reshape(7, 4)[:, :2].mean(0)
    half = _corners(rotate_figure(state, 1.0))
    assert np.linalg.norm((2 * m - _corners(state))[:, None] - half[None], axis=-1).min(1).max() < 1e-9
    lows, highs = [], []
    for _ in range(50):
        placed = place_figure(state, rng, 0.15, mirror=True, margin=0.02)
        np.testing.assert_allclose(_pairwise(_corners(placed)), d0, atol=1e-9)
        low, high = figure_bounds(placed)
        assert (low >= 0.02 - 1e-9).all() and (high <= 0.98 + 1e-9).all()
        lows.append(low)
        highs.append(high)
    # "anywhere": the placements reach both sides of the canvas
    assert np.min(lows) < 0.1 and np.max(highs) > 0.9


def test_jitter_and_displacement_move_only_what_they_say(core):
    rng = np.random.default_rng(3)
    state = figure_state("house", core)
    jittered = jitter_pieces(state, rng, 0.01, 0.02)
    delta = (jittered - state)[:28].reshape(7, 4)
    assert np.abs(delta[:, :2]).max() <= 0.01 and np.abs((delta[:, 2] + 1) % 2 - 1).max() <= 0.02
    moved = displace_pieces(state, rng, [0, 5])
    same = np.setdiff1d(np.arange(7), [0, 5])
    np.testing.assert_array_equal(moved[:28].reshape(7, 4)[same], state[:28].reshape(7, 4)[same])
    assert_legal(core, moved[None])  # rejection sampling found free places in the canvas
    box = (0.3, 0.3, 0.7, 0.7)
    heap = displace_pieces(state, rng, np.arange(7), box)
    assert ((heap[:28].reshape(7, 4)[:, :2] >= 0.3) & (heap[:28].reshape(7, 4)[:, :2] <= 0.7)).all()


# --- Tangram training data (train/datamodules.py) ----------------------------------------------------
def _dm(**kw):
    from train.datamodules import ClipRendersDataModule

    args = dict(labelled="figures", env="tangram", random_size=6, val_random=4, image_size=64,
                figure_augmentations=3, max_shift=None, max_rotation=0.15, mirror=True, max_scale=0.1,
                piece_jitter=0.006, piece_jitter_rotation=0.02, batch_size=16, seed=0)
    args.update(kw)
    dm = ClipRendersDataModule(**args)
    dm.setup("fit")
    return dm


def test_training_renders_are_resized_exactly_as_the_scorer_resizes(core):
    from flatplay.scorers.preprocess import to_clip_tensor

    dm = _dm()
    images = core.render(core.reset(np.random.default_rng(0), 5))
    small = dm._resize(images)
    assert small.shape == (5, 64, 64, 3) and small.dtype == np.uint8
    mean, std = (0.5, 0.4, 0.3), (0.2, 0.25, 0.3)
    torch.testing.assert_close(to_clip_tensor(small, 64, mean, std), to_clip_tensor(images, 64, mean, std))


def test_partial_figures_and_background_get_the_stated_targets():
    dm = _dm(partial_size=40, partial_max_pieces=7, background_size=10, background_pieces=2)
    x, target, labelled = dm._tensors["train"]
    c = len(figure_names())
    assert dm.background and target.shape == (len(x), c + 1) and torch.allclose(target.sum(1), torch.ones(len(x)))
    background = target[:, c] == 1
    assert int(background.sum()) == 10 and bool(labelled[background].all())
    # an (almost) empty canvas: at most 2 pieces' worth of coloured pixels (3136 px for all 7 at 224 px)
    coloured = (x[background] != 255).any(-1).sum((1, 2)).float()
    assert coloured.max() <= 2 * 0.25 * 3136 * (64 / 224) ** 2 * 1.3
    partial = ~labelled & (target.max(1).values > 1 / (c + 1) + 1e-6)
    w = (target[partial].max(1).values - 1 / (c + 1)) / (1 - 1 / (c + 1))  # w * onehot + (1 - w) / K
    allowed = torch.tensor(sorted({(1 - a) ** 2 for a in _subset_areas()}))
    assert bool(partial.any()) and torch.isclose(w[:, None], allowed[None], atol=1e-5).any(1).all()
    random = ~labelled & ~partial
    assert int(random.sum()) >= 6 and torch.allclose(target[random], torch.full((1,), 1 / (c + 1)))
    # the held-out sets hold figures only (indices < c) and random renders
    val_x, val_t, val_l = dm._tensors["val_tp"]
    assert bool(val_l.all()) and int(val_t.max()) < c


def _subset_areas():
    area = piece_area_fractions()
    return [float(area[[p for p in range(7) if m >> p & 1]].sum()) for m in range(128)]


def test_data_options_are_checked():
    from train.datamodules import ClipRendersDataModule

    with pytest.raises(ConfigError, match="partial_size needs labelled='figures'"):
        ClipRendersDataModule(labelled="digits", partial_size=3)
    with pytest.raises(ConfigError, match="max_scale"):
        ClipRendersDataModule(labelled="figures", env="tangram", max_scale=1.5)


# --- the shipped models ------------------------------------------------------------------------------
def test_shipped_files_are_small_clip_models_for_the_default_tangram(shipped, core):
    from plan.config import check_scorer_fits

    for scorer in shipped:
        assert scorer.categories == figure_names() and scorer.input_size == (64, 64)
        assert scorer.prefix == "a tangram of a " and abs(scorer.logit_scale - 100) < 1e-3
        assert scorer.meta["render"]["env"] == "tangram"
        check_scorer_fits(scorer, core, "tangram")  # what plan/freeplay.py checks
        with pytest.raises(ConfigError, match="mode"):
            check_scorer_fits(scorer, make_core("tangram", mode="grayscale"), "tangram")
    for name in ("tangram", "tangram-base"):
        assert (ROOT / "flatplay" / "scorers" / "builtin" / f"{name}.safetensors").stat().st_size <= 10_000_000
    fine, base = (s.meta["train_config"]["model"] for s in shipped)
    assert (fine["kappa"], base["kappa"]) == (0.25, 0.0)


def test_both_stages_name_every_library_figure_and_only_the_fine_tuned_one_is_flat_on_random(
        shipped, library, scattered):
    fine, base = (SemanticsReward(s) for s in shipped)
    for reward in (fine, base):
        out = reward.evaluate(None, library)
        assert list(out["top_class"]) == list(range(len(figure_names())))
    # (3.2) + uniform-labelled random arrangements: the FP entropy of stage 2 is near 1, stage 1's is not
    h_fine, h_base = fine.evaluate(None, scattered)["entropy"], base.evaluate(None, scattered)["entropy"]
    assert h_fine.mean() > 0.95 and h_base.mean() < 0.5
    assert fine.evaluate(None, library)["entropy"].mean() < 0.5


def test_every_clip_option_of_the_semantics_reward_works(shipped, library, scattered):
    scorer = shipped[0]
    blank = np.full((1, 224, 224, 3), 255, np.uint8)
    # the baseline prompt is a trained concept: the empty canvas is nearer to it than to any figure prompt
    text = scorer.embed_texts([DEFAULT_BASELINE] + scorer.prompts)
    sims = scorer.embed_images(blank) @ text.T
    assert int(sims.argmax()) == 0
    variants = [dict(alpha_l=0.5), dict(alpha_l=0.3, beta_i=0.3), dict(prefix="a ", suffix=""),
                dict(baseline_mode="negation", alpha_l=0.2), dict(post_suffix="shared"),
                dict(redundant_labels=3), dict(image_baseline=blank[0], beta_i=0.2), dict(tau="model"),
                dict(categories=["house", "swan", "heart"]), dict(image_operation="shear")]
    for kw in variants:
        reward = SemanticsReward(scorer, **kw)
        reward.reset(None, scattered[0])
        out = reward.evaluate(None, library)
        assert np.isfinite(out["reward"]).all() and np.allclose(out["probs"].sum(1), 1)
        assert len(out["probs"][0]) == len(kw.get("categories", figure_names()))
    # another template the text tower was trained on still names the figures
    out = SemanticsReward(scorer, prefix="a picture of a ").evaluate(None, library)
    assert np.mean(out["top_class"] == np.arange(len(figure_names()))) >= 0.8


def test_flatplay_score_and_plan_with_builtin_tangram(tmp_path, library):
    path = tmp_path / "house.png"
    cv2.imwrite(str(path), cv2.cvtColor(library[1], cv2.COLOR_RGB2BGR))
    run = subprocess.run([sys.executable, "-m", "flatplay.cli", "score", "builtin:tangram", str(path), "--json"],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert '"house"' in run.stdout
    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "flatplay.cli", "plan", "--config", "configs/plan/demo_tangram.yaml",
                          "--out", str(out), "--run.max_steps", "2", "--planner.horizon", "2",
                          "--planner.n_trajectories", "8", "--planner.elites_size", "2"],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 2 and summary["top_class"] in figure_names()
    assert set(summary["terms"]) == {"semantics"}  # semantics only, no closeness term


# --- both training stages on a tiny version of the configs ---------------------------------------------
TINY = {"embed_dim": 16, "init_logit_scale": 4.605170185988092,
        "vision_cfg": {"image_size": 32, "layers": [1, 1, 1, 1], "width": 4},
        "text_cfg": {"context_length": 16, "vocab_size": 49408, "width": 8, "heads": 1, "layers": 1}}
TINY_DATA = ["--data.figure_augmentations=2", "--data.background_size=4", "--data.val_random=4",
             "--data.image_size=32", "--data.batch_size=16", "--trainer.max_epochs=1",
             "--trainer.limit_train_batches=2", "--trainer.enable_progress_bar=false",
             "--trainer.enable_model_summary=false"]


def test_both_training_stages_run_on_tiny_configs(tmp_path, capsys):
    from flatplay.cli import main

    base_dir, fine_dir = tmp_path / "base", tmp_path / "fine"
    assert main(["train", "--config", str(ROOT / "configs/train/tangram_base.yaml"),
                 f"--model.model_cfg={json.dumps(TINY)}", *TINY_DATA,
                 f"--trainer.logger.init_args.save_dir={base_dir}"]) == 0
    (ckpt,) = base_dir.glob("*/version_0/checkpoints/last.ckpt")
    assert main(["export", str(ckpt), str(tmp_path / "base.safetensors")]) == 0
    assert main(["train", "--config", str(ROOT / "configs/train/tangram_builtin.yaml"),
                 f"--model.model={tmp_path / 'base.safetensors'}", "--data.random_size=8",
                 "--data.partial_size=8", *TINY_DATA, f"--trainer.logger.init_args.save_dir={fine_dir}"]) == 0
    (ckpt,) = fine_dir.glob("*/version_0/checkpoints/last.ckpt")
    capsys.readouterr()
    scorer = load_scorer(str(ckpt))
    assert scorer.categories == figure_names() and scorer.input_size == (32, 32)
    assert scorer.meta["architecture"]["model_cfg"] == TINY
    assert scorer.meta["train_config"]["model"]["kappa"] == 0.25
    base = load_scorer(str(tmp_path / "base.safetensors"))
    # stage 2 froze the text tower: the prompt and baseline embeddings are stage 1's
    prompts = scorer.prompts + [DEFAULT_BASELINE]
    np.testing.assert_array_equal(scorer.embed_texts(prompts), base.embed_texts(prompts))
    assert not np.array_equal(scorer.embed_images(np.full((1, 224, 224, 3), 255, np.uint8)),
                              base.embed_images(np.full((1, 224, 224, 3), 255, np.uint8)))


def test_clip_module_trains_the_baseline_prompt_as_an_extra_class(tiny_clip_spec):
    from train import ClipFinetuneModule

    module = ClipFinetuneModule(model=tiny_clip_spec, categories=["house", "tree"], prefix="a tangram of a ",
                                baseline_prompt=DEFAULT_BASELINE, freeze_text=False,
                                prompt_templates=[["a ", ""]])
    assert module.training_prompts(0) == ["a tangram of a house", "a tangram of a tree", DEFAULT_BASELINE]
    assert module.training_prompts(1) == ["a house", "a tree", DEFAULT_BASELINE]
    images = torch.full((2, 64, 64, 3), 255, dtype=torch.uint8)
    assert module(images).shape == (2, 2) and module(images, module.training_prompts(0)).shape == (2, 3)
    with pytest.raises(ConfigError, match="prompt_templates need a trainable text tower"):
        ClipFinetuneModule(model=tiny_clip_spec, freeze_text=True, prompt_templates=[["a ", ""]])
    with pytest.raises(ConfigError, match="open_clip scorer spec"):
        ClipFinetuneModule(model="builtin:digits")
