"""The complete reward (2.29): weighted sum of named terms with schedules, each reported unweighted,
identical states scored once, the score cache, and diagnostics for the record."""

import numpy as np
import pytest

from flatplay.errors import ConfigError, FlatplayError
from flatplay.rewards import Regularity, SemanticsReward, TotalReward, Weighted, rair, weighted_sum

CATS = ["house", "bird", "tree"]


class FakeClip:
    """An EmbeddingScorer with random unit embeddings keyed by the image's sum / the text."""

    categories: list = []
    input_size = (4, 4)
    meta: dict = {}
    logit_scale = 100.0

    @staticmethod
    def _unit(seed):
        v = np.random.default_rng(seed).normal(size=8)
        return v / np.linalg.norm(v)

    def embed_images(self, imgs):
        return np.stack([self._unit(int(im.sum())) for im in imgs])

    def embed_texts(self, texts):
        return np.stack([self._unit(sum(map(ord, t)) + 10**6) for t in texts])


class LineCore:
    """A stand-in env core: states are points on a line (entities [..., D, 1]); the key is the
    whole state; the render is a 4 x 4 image whose pixels encode the state; renders are counted."""

    state_dim = 4

    def __init__(self):
        self.renders = 0

    def entities(self, states, kind=None):
        return np.asarray(states, dtype=float)[..., None]

    def key(self, states):
        s = np.ascontiguousarray(np.asarray(states, dtype=np.float64))
        return s.view(np.dtype((np.void, 8 * s.shape[-1])))[..., 0]

    def render(self, states):
        self.renders += 1
        s = np.asarray(states, dtype=float)
        return (np.abs(s[..., :, None, None] * 37 + np.arange(12).reshape(4, 3)) % 256).astype(np.uint8)


class Column:
    """A term returning one coordinate of the state; records its resets and calls."""

    def __init__(self, k, needs_images=False):
        self.k, self.needs_images = k, needs_images
        self.resets, self.calls = [], []

    def reset(self, initial_state, initial_image):
        self.resets.append((initial_state, initial_image))

    def __call__(self, states, images):
        self.calls.append((len(states), images))
        return np.asarray(states, dtype=float)[:, self.k]


class Tagged(Column):
    """A column term with evaluate() and diagnostics() (the record's generic mechanism)."""

    def evaluate(self, states, images):
        reward = self(states, images)
        return {"reward": reward, "double": 2 * reward, "matrix": np.zeros((len(reward), 3))}

    def diagnostics(self, out):
        return {"double": out["double"], "sign": ["+" if r >= 0 else "-" for r in out["reward"]]}


STATES = np.array([[1.0, 0.5, 0, 0], [-2.0, 0.25, 0, 0]])


def test_weighted_sum_and_unweighted_parts():
    reward = TotalReward(LineCore(), {"semantics": Weighted(Column(0), 1.0), "regularity": Weighted(Column(1), 0.5)})
    total = reward.total(STATES, t=0)
    np.testing.assert_allclose(total, [1.25, -1.875])
    assert total.dtype == np.float64
    out = reward.evaluate(STATES, t=0)
    np.testing.assert_array_equal(out["total"], total)
    np.testing.assert_array_equal(out["parts"]["semantics"], [1.0, -2.0])
    np.testing.assert_array_equal(out["parts"]["regularity"], [0.5, 0.25])
    assert out["weights"] == {"semantics": 1.0, "regularity": 0.5}
    np.testing.assert_array_equal(reward.parts(STATES), [[1.0, 0.5], [-2.0, 0.25]])


def test_weighted_sum_is_the_same_alone_and_in_a_batch():
    parts = np.random.default_rng(0).normal(size=(257, 3))
    weights = np.array([1.0, 0.3, 0.7])
    batch = weighted_sum(parts, weights)
    alone = np.array([weighted_sum(parts[i:i + 1], weights)[0] for i in range(len(parts))])
    np.testing.assert_array_equal(batch, alone)
    np.testing.assert_array_equal(alone, [0.0 + 1.0 * a + 0.3 * b + 0.7 * c for a, b, c in parts])


def test_schedule_weights_apply_per_step():
    ramp = lambda t: min(t / 10, 1.0)  # noqa: E731 (any t -> weight, e.g. plan.config.Schedule.at)
    reward = TotalReward(LineCore(), {"a": Weighted(Column(0), 1.0), "b": Weighted(Column(1), 99.0, schedule=ramp)})
    np.testing.assert_array_equal(reward.weights_at(0), [1.0, 0.0])
    np.testing.assert_array_equal(reward.weights_at(5), [1.0, 0.5])
    np.testing.assert_array_equal(reward.weights_at(50), [1.0, 1.0])
    np.testing.assert_allclose(reward.total(STATES, t=5), [1.25, -1.875])
    np.testing.assert_allclose(reward.total(STATES, t=0), [1.0, -2.0])
    assert reward.evaluate(STATES, t=20)["weights"] == {"a": 1.0, "b": 1.0}


def test_reset_forwards_the_initial_render_and_images_go_only_where_needed():
    core = LineCore()
    a, b = Column(0), Column(1, needs_images=True)
    assert TotalReward(core, {"a": Weighted(a)}).needs_images is False
    reward = TotalReward(core, {"a": Weighted(a), "b": Weighted(b)})
    assert reward.needs_images is True
    state = np.ones(4)
    reward.reset(state)
    assert a.resets[0][0] is not None and np.array_equal(a.resets[0][0], state)
    np.testing.assert_array_equal(b.resets[0][1], core.render(state[None])[0])
    reward.score(STATES)
    assert a.calls[-1][1] is None and b.calls[-1][1].shape == (2, 4, 4, 3)
    core.renders = 0
    TotalReward(core, {"a": Weighted(a)}).score(STATES)
    assert core.renders == 0  # nothing needs images: nothing is rendered


def test_identical_states_are_scored_once_and_the_cache_keeps_them():
    a = Column(0)
    states = np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0], [1.0, 0, 0, 0], [1.0, 0, 0, 0]])
    reward = TotalReward(LineCore(), {"a": Weighted(a)}, cache=True)
    np.testing.assert_array_equal(reward.parts(states)[:, 0], [1.0, 2.0, 1.0, 1.0])
    assert (reward.n_evaluations, reward.n_unique) == (4, 2) and a.calls[-1][0] == 2
    more = np.array([[2.0, 0, 0, 0], [3.0, 0, 0, 0]])
    np.testing.assert_array_equal(reward.parts(more)[:, 0], [2.0, 3.0])
    assert (reward.n_evaluations, reward.n_unique) == (6, 3) and a.calls[-1][0] == 1  # only the new state
    saved = reward.cache_arrays()
    assert len(saved["cache_keys"]) == 3 and len(reward.cache_arrays(start=2)["cache_keys"]) == 1
    fresh = TotalReward(LineCore(), {"a": Weighted(Column(0))}, cache=True)
    fresh.load_cache(saved["cache_keys"], saved["cache_values"])
    np.testing.assert_array_equal(fresh.parts(states)[:, 0], [1.0, 2.0, 1.0, 1.0])
    assert fresh.n_unique == 0  # every state came from the restored cache
    reward.reset(np.zeros(4))
    assert reward.cache == {}


def test_diagnostics_come_from_the_terms():
    reward = TotalReward(LineCore(), {"a": Weighted(Tagged(0), 1.0), "b": Weighted(Column(1), 0.5)})
    diag = reward.evaluate(STATES, t=0)["diagnostics"]
    assert list(diag) == ["double", "sign"]  # only what diagnostics() names; Column has none
    np.testing.assert_array_equal(diag["double"], [2.0, -4.0])
    assert diag["sign"] == ["+", "-"]
    twice = TotalReward(LineCore(), {"a": Weighted(Tagged(0)), "b": Weighted(Tagged(1))})
    with pytest.raises(FlatplayError, match="'double' twice"):
        twice.evaluate(STATES, t=0)


def test_bad_terms():
    with pytest.raises(ConfigError, match="non-empty"):
        TotalReward(LineCore(), {})
    with pytest.raises(ConfigError, match="Weighted"):
        TotalReward(LineCore(), {"a": (1.0, Column(0))})
    with pytest.raises(ConfigError, match="weight"):
        TotalReward(LineCore(), {"a": Weighted(Column(0), "big")})
    with pytest.raises(ConfigError, match="weight"):
        TotalReward(LineCore(), {"a": Weighted(Column(0), float("nan"))})


def test_semantics_plus_lambda_rair_2_29():
    core = LineCore()
    states = np.array([[0, 1, 2, 3], [0, 1, 3, 7]], dtype=float)
    sem = SemanticsReward(FakeClip(), CATS, alpha_l=0.5, beta_i=0.25)
    reward = TotalReward(core, {"semantics": Weighted(sem, 1.0), "regularity": Weighted(Regularity(core), 0.3)})
    reward.reset(states[0])
    out = reward.evaluate(states, t=0)
    imgs = core.render(states)
    expected_rair = rair(states[..., None], normalize=True)
    np.testing.assert_allclose(out["parts"]["regularity"], expected_rair)
    np.testing.assert_allclose(out["parts"]["semantics"], sem(states, imgs))
    np.testing.assert_allclose(out["total"], sem(states, imgs) + 0.3 * expected_rair)
    probs = sem.evaluate(states, imgs)["probs"]
    np.testing.assert_array_equal(out["diagnostics"]["rair"], out["parts"]["regularity"])
    assert out["diagnostics"]["top_class"] == [CATS[k] for k in probs.argmax(1)]
    np.testing.assert_allclose(out["diagnostics"]["top_prob"], probs.max(1))
    np.testing.assert_allclose(out["diagnostics"]["entropy"], -out["parts"]["semantics"])
