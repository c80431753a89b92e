"""plan.compare measures, samples, statistics, posthoc and resolution: the comparison metrics on
hand-computed arrays and on tiny stub scorers; the held-out split they share with training."""

from __future__ import annotations


import numpy as np
import pytest

from flatplay import atomic
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError
from flatplay.data.splits import split_indices
from flatplay import runs
from flatplay.rewards.semantics import SemanticsReward
from plan.compare import measures as M
from plan.compare import models as Mo
from plan.compare import posthoc as P
from plan.compare import resolution as Res
from plan.compare import samples as S
from plan.compare import statistics as St

from helpers_stubs import DIGITS, ConfidentScorer, UniformScorer


def model(scorer, label):
    term = SemanticsReward(scorer)
    return Mo.RewardModel(term=term, label=label, categories=list(term.categories))


SMALL = S.SampleSettings(n_random=24, n_true=12, n_rollouts=3, rollout_steps=8)


@pytest.fixture(scope="module")
def core():
    return make_core("shapegrid")


@pytest.fixture(scope="module")
def samples(core):
    return S.make_samples(core, SMALL, seed=0)


# --- arrays ----------------------------------------------------------------------------------------


def test_normalized_entropy_bounds():
    assert M.normalized_entropy(np.full(4, 0.25)) == pytest.approx(1.0)
    assert M.normalized_entropy(np.array([0.0, 1.0, 0.0])) == pytest.approx(0.0)
    # H([.5, .5, 0, 0]) = log 2, over log 4 = 0.5
    assert M.normalized_entropy(np.array([0.5, 0.5, 0.0, 0.0])) == pytest.approx(0.5)


def test_rollout_noise_hand_computed():
    u = [0.5, 0.5]
    a, b = [1.0, 0.0], [0.0, 1.0]
    # one rollout: entropies 0, 1, 0, 0 ; top classes 0, (tie->0), 1, 0
    probs = np.array([[a, u, b, a], [a, a, a, a]])
    noise = M.rollout_noise(probs)
    np.testing.assert_allclose(noise.entropy[0], [0, 1, 0, 0], atol=1e-12)
    assert noise.roughness[0] == pytest.approx(2 / 3)  # |0-1| + |1-0| + 0 over 3 steps
    assert noise.roughness[1] == 0.0
    assert list(noise.flips) == [2, 0]
    np.testing.assert_allclose(noise.flip_rate, [2 / 3, 0.0])
    assert noise.lost_step[0] == 2.0 and np.isnan(noise.lost_step[1])
    with pytest.raises(ConfigError):
        M.rollout_noise(np.ones((3, 4)))


def test_class_preference_hand_computed():
    pref = M.class_preference(np.array([0, 0, 1, 2]), 4)
    assert list(pref.counts) == [2, 1, 1, 0]
    assert pref.largest_share == 0.5 and pref.preferred == 0
    expected = -(0.5 * np.log(0.5) + 2 * 0.25 * np.log(0.25)) / np.log(4)
    assert pref.entropy == pytest.approx(expected)
    assert M.class_preference(np.arange(5), 5).entropy == pytest.approx(1.0)


def test_bootstrap_is_seeded_and_brackets_the_mean():
    v = np.random.default_rng(1).normal(size=200)
    ci = St.mean_ci(v, seed=3, n_boot=500)
    assert ci == St.mean_ci(v, seed=3, n_boot=500)
    assert ci["lo"] < ci["mean"] < ci["hi"]
    wide = St.mean_ci(v, seed=3, n_boot=500, level=0.99)
    assert wide["lo"] <= ci["lo"] and wide["hi"] >= ci["hi"]
    const = St.mean_ci(np.full(10, 0.7), seed=0)
    assert const["lo"] == pytest.approx(0.7) and const["hi"] == pytest.approx(0.7)
    gap = St.gap_ci(np.full(5, 0.9), np.full(7, 0.2))
    assert gap["mean"] == pytest.approx(0.7) and gap["lo"] == pytest.approx(0.7)


def test_accuracy_and_labels():
    labels = M.label_indices(["3", "House", None, "x"], ["house", "3"])
    assert list(labels) == [1, 0, -1, -1]
    probs = np.array([[0.1, 0.9], [0.2, 0.8], [0.5, 0.5], [1, 0]])
    acc = M.accuracy_per_sample(probs, labels)
    assert acc[0] == 1.0 and acc[1] == 0.0 and np.isnan(acc[2:]).all()


# --- samples and models ------------------------------------------------------------------------------


def test_random_rollouts_move_one_object_one_cell(core):
    starts = core.reset(np.random.default_rng(0), 4)
    roll = S.random_rollouts(S.rollout_core(core), starts, 6, np.random.default_rng(1))
    assert roll.shape == (4, 7, core.state_dim)
    np.testing.assert_array_equal(roll[:, 0], starts)
    cells = core.cells(roll)  # [R, T+1, n, 2]
    moved = np.abs(np.diff(cells, axis=1)).max(-1)  # [R, T, n]
    assert ((moved > 0).sum(-1) == 1).all()  # exactly one object per step
    assert moved.max() == 1  # by one cell
    ids = cells[..., 1] * core.params.width + cells[..., 0]
    assert all(len(set(r)) == core.n for r in ids.reshape(-1, core.n))  # never two on one cell


def test_samples_are_seeded(core, samples):
    again = S.make_samples(core, SMALL, seed=0)
    np.testing.assert_array_equal(again.rollout_states, samples.rollout_states)
    np.testing.assert_array_equal(again.random_states, samples.random_states)
    assert again.true_names == samples.true_names
    other = S.make_samples(core, SMALL, seed=1)
    assert not np.array_equal(other.random_states, samples.random_states)
    assert set(samples.true_names) <= set(DIGITS)


def test_uniform_model_has_fp_entropy_one_and_no_roughness(core, samples):
    (m,) = M.measure([model(UniformScorer(), "uniform")], core, samples, St.Bootstrap(n=50))
    assert m["false_positive"]["entropy"]["mean"] == pytest.approx(1.0)
    assert m["true_positive"]["entropy"]["mean"] == pytest.approx(1.0)
    assert m["gap"]["mean"] == pytest.approx(0.0, abs=1e-12)
    assert m["noise"]["roughness"]["mean"] == pytest.approx(0.0, abs=1e-12)
    assert m["noise"]["flip_rate"]["mean"] == 0.0 and m["noise"]["never_lost"] == 1.0
    assert len(m["noise"]["entropy"]) == 3 and len(m["noise"]["entropy"][0]) == 9


def test_confident_model_has_gap_near_zero(core, samples):
    (m,) = M.measure([model(ConfidentScorer(), "confident")], core, samples, St.Bootstrap(n=50))
    assert m["false_positive"]["entropy"]["mean"] < 1e-6
    assert m["true_positive"]["entropy"]["mean"] < 1e-6
    assert abs(m["gap"]["mean"]) < 1e-6
    # its class changes with any change of the image: noisy although certain
    assert m["noise"]["flip_rate"]["mean"] > 0.5
    counts = m["class_preference"]["counts"]
    assert sum(counts.values()) == SMALL.n_random


def test_score_states_renders_duplicates_once(core):
    calls = []

    class Counting(UniformScorer):
        def logits(self, images):
            calls.append(len(images))
            return super().logits(images)

    s = core.reset(np.random.default_rng(0), 3)
    states = np.concatenate([s, s, s[:1]])
    (out,) = Mo.score_states([model(Counting(), "c")], core, states)
    assert out["probs"].shape == (7, 10) and sum(calls) == 3


def test_posthoc_rescoring_of_a_run_directory(core, tmp_path):
    states = S.random_rollouts(S.rollout_core(core), core.reset(np.random.default_rng(2), 1), 5,
                               np.random.default_rng(3))[0]
    atomic.write_text(tmp_path / runs.CONFIG, "env:\n  name: shapegrid\n  params: {}\nrun: {seed: 0}\n")
    atomic.write_npz(tmp_path / runs.TRAJECTORY, states=states, actions=np.zeros((5, 2)),
                     valid=np.ones(5, bool))
    conf = model(ConfidentScorer(), "confident")
    (r,) = P.posthoc_scores([conf], tmp_path)
    assert len(r["reward"]) == 6
    direct = conf.evaluate(states, core.render(states))
    np.testing.assert_allclose(r["reward"], direct["reward"])
    assert r["cumulative_reward"] == pytest.approx(float(direct["reward"].sum()))
    (tmp_path / runs.TRAJECTORY).unlink()
    with pytest.raises(FlatplayError, match=runs.TRAJECTORY):
        P.load_run(tmp_path)


def test_resolution_study_registers_the_same_creations(core):
    rows = Res.resolution_study([model(UniformScorer(), "u")], core, [7, 14],
                                S.SampleSettings(n_true=6), seed=0, boot=St.Bootstrap(n=20))["u"]
    assert [r["size"] for r in rows] == [7, 14]
    assert all(r["entropy"]["mean"] == pytest.approx(1.0) and r["top_prob"]["n"] == 6 for r in rows)


def test_resolution_study_needs_a_grid_env():
    with pytest.raises(ConfigError, match="resolution.sizes needs an env drawn on a cell grid"):
        Res.resolution_study([model(UniformScorer(), "u")], make_core("tangram"), [7], S.SampleSettings(n_true=2),
                             seed=0)


def test_rollouts_in_tangram_move_one_piece_per_step():
    tangram = make_core("tangram")
    starts, _ = tangram.true_creations(np.random.default_rng(0), 2)
    roll = S.random_rollouts(S.rollout_core(tangram), starts, 4, np.random.default_rng(1))
    poses = roll[..., :-2].reshape(2, 5, 7, -1)
    moved = np.abs(np.diff(poses, axis=1)).max(-1) > 0  # [R, T, pieces]
    assert (moved.sum(-1) == 1).all()


# --- the held-out split ------------------------------------------------------------------------------


def test_split_indices_partition_and_size():
    """``max(1, round(n * f))`` held out, the rest trained on; disjoint, covering, sorted, seeded."""
    tr, va = split_indices(10, 0.25, seed=0)  # round(2.5) = 2 (half to even)
    assert len(va) == 2 and len(tr) == 8
    assert sorted(np.concatenate([tr, va]).tolist()) == list(range(10))
    assert list(tr) == sorted(tr) and list(va) == sorted(va)
    assert len(split_indices(3, 0.01, seed=0)[1]) == 1
    np.testing.assert_array_equal(split_indices(10, 0.25, seed=0)[1], va)
    with pytest.raises(ConfigError, match="val_fraction"):
        split_indices(10, 1.0, seed=0)


def test_true_creations_are_held_out_digits(core):
    """The comparison's true creations are registered digits of the held-out part of the split
    training uses (flatplay.data.splits via split_cells): the first objects of each state sit exactly
    on one held-out digit's lit cells, and the state's label is that digit's."""
    from flatplay.data.grid import split_cells

    held, _, names = split_cells(core, "heldout")
    lit = [c[c[:, 0] >= 0] for c in held]
    smp = S.make_samples(core, S.SampleSettings(n_random=1, n_true=5, n_rollouts=1, rollout_steps=1), seed=0)
    assert len(smp.true_states) == 5
    for state, name in zip(smp.true_states, smp.true_names):
        cells = core.cells(state)
        match = [j for j, c in enumerate(lit) if np.array_equal(cells[:len(c)], c)]
        assert match and name in {names[j] for j in match}
