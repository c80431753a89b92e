"""Issue 23, part 3: what one-line changes used to survive. Each test pins one rule; each was checked
to fail when the line it guards is changed (see the comments), then the line was restored.

- iCEM (Section 2.4): the population's floor 2 kappa and its rounding down as it decays, and the clip
  of the shifted elites' fresh last action on the next env step;
- compare (Section 3.4.8): false-positive entropy is measured on the random arrangements and
  true-positive entropy on the true creations, and the gap is FP - TP;
- the judge: a score exactly at the threshold is recognized (``score >= threshold``).
"""

from __future__ import annotations

import numpy as np

from flatplay.envs import make_core
from plan.icem import ICEM


# --- iCEM population: nu, then max(2 kappa, N_{i-1} / delta), rounded down ------------------------------
def test_population_decays_to_the_floor_and_is_rounded_down():
    """20 -> 13.33 -> 8.89 -> 5.93 (below 2 kappa = 6) -> 6: [20, 13, 8, 6, 6].

    Guards: ``int(n)`` (round(n) gives 9 at iteration 2, ceil 14 at iteration 1) and
    ``max(2 * self.elites_size, ...)`` (kappa alone gives 5 at iteration 3)."""
    planner = ICEM(1, horizon=2, n_trajectories=20, elites_size=3, factor_decrease_num=1.5,
                   n_inner_iterations=5, fraction_elites_reused=0.0, use_mean_actions=False, rng=0)
    assert [planner.population(i) for i in range(5)] == [20, 13, 8, 6, 6]
    sizes = []

    def cost(actions):
        sizes.append(len(actions))
        return np.zeros(actions.shape[:2])

    planner.plan(cost)  # the candidates each iteration scores: exactly the population
    assert sizes == [20, 13, 8, 6, 6]


def test_shifted_elites_get_a_fresh_last_action_inside_the_bounds():
    """On the second env step the reused elites move one step forward and get a new last action
    drawn around the mean with sigma_0 = 5 * (high - low) / 2: far outside [-1, 1] unless clipped.

    Guards: ``last = np.clip(last, self.low, self.high)`` in ``ICEM._shifted_elites``."""
    planner = ICEM(2, horizon=3, n_trajectories=10, elites_size=5, init_std=5.0, n_inner_iterations=2,
                   fraction_elites_reused=0.6, use_mean_actions=False, rng=1)
    seen = []

    def cost(actions):
        seen.append(actions.copy())
        return np.zeros(actions.shape[:2])

    planner.plan(cost)
    elites = planner.elites.copy()
    seen.clear()
    planner.plan(cost)
    first = seen[0]  # iteration 0 of the second step: the population, then the shifted elites
    k = int(len(elites) * 0.6)
    assert len(first) == planner.population(0) + k
    shifted = first[-k:]
    np.testing.assert_array_equal(shifted[:, :-1], elites[:k, 1:])  # one step forward
    last = shifted[:, -1]
    assert np.all(last >= -1.0) and np.all(last <= 1.0)
    assert np.any(np.abs(last) == 1.0)  # sigma 5: the bounds are hit, so the clip did the work


# --- compare: FP entropy on the random set, TP entropy on the true creations -------------------------
class _SetStub:
    """A model that is sure of class 0 on states whose first coordinate is TRUE_X (the true
    creations here) and uniform on any other state (the random arrangements): FP entropy 1, TP 0."""

    TRUE_X = 5.0

    def __init__(self, n_classes: int = 4):
        self.label = "stub"
        self.categories = [str(i) for i in range(n_classes)]

    def reset(self, initial_state, initial_image) -> None:
        pass

    def evaluate(self, states, images) -> dict:
        n, c = len(states), len(self.categories)
        probs = np.full((n, c), 1.0 / c)
        sure = states[:, 0] == self.TRUE_X
        probs[sure] = np.eye(c)[0]
        return {"probs": probs, "reward": -np.ones(n)}


def test_fp_entropy_is_on_random_states_tp_on_true_creations_and_the_gap_is_fp_minus_tp():
    """Guards in ``plan.compare.measures.measure``: ``set_summary(fp_probs ...)`` on
    ``random_scores`` and ``set_summary(tp_probs ...)`` on ``true_scores`` (swapping the sets gives
    FP 0, TP 1), and ``boot.gap(FP, TP)`` (TP - FP has the other sign)."""
    from plan.compare.measures import measure
    from plan.compare.samples import Samples
    from plan.compare.statistics import Bootstrap

    core = make_core("shapegrid")
    rng = np.random.default_rng(0)
    random_states = core.reset(rng, 12)
    random_states[:, 0] = np.arange(12) % 4  # never TRUE_X: the model is uniform here
    true_states = core.reset(rng, 6)
    true_states[:, 0] = _SetStub.TRUE_X  # the model is sure here
    rollouts = np.stack([true_states[:2]] * 3, axis=1)  # [R=2, T+1=3, D]
    samples = Samples(random_states=random_states, true_states=true_states, true_names=["0"] * 6,
                      rollout_states=rollouts, rollout_names=["0", "0"], baseline_state=random_states[0])
    (result,) = measure([_SetStub()], core, samples, Bootstrap(n=10, seed=0))
    fp, tp = result["false_positive"], result["true_positive"]
    assert fp["entropy"]["mean"] == 1.0 and fp["entropy"]["n"] == 12
    assert tp["entropy"]["mean"] == 0.0 and tp["entropy"]["n"] == 6
    assert tp["accuracy"]["mean"] == 1.0
    assert result["gap"]["mean"] == 1.0  # FP - TP > 0: false confidence is lower than true confidence


# --- the judge at exactly its threshold ----------------------------------------------------------------
def test_a_score_exactly_at_the_threshold_is_recognized():
    """``recognized = score >= threshold`` (docs/INTERFACES.md "Judges"): at the threshold it is
    recognized, one float below it is not. Guards the ``>=`` in ``Judge.judge``."""
    from flatplay.judges.base import Judge

    class FirstCoordinate(Judge):
        kind = "stub"

        def __init__(self, core, threshold=float("nan"), **options):
            super().__init__(core, threshold, **options)
            self.categories = ["a", "b"]

        def scores(self, states):
            return np.stack([states[:, 0], np.zeros(len(states))], axis=1)

        def settings(self):
            return {}

    core = make_core("shapegrid")
    threshold = 0.625
    states = np.zeros((3, core.state_dim))
    states[:, 0] = [threshold, np.nextafter(threshold, 0.0), np.nextafter(threshold, 1.0)]
    verdicts = FirstCoordinate(core, threshold).judge(states)
    assert verdicts.category == ["a", "a", "a"]
    assert verdicts.recognized.tolist() == [True, False, True]
    assert verdicts.recognizes(["a", "a", "b"]).tolist() == [True, False, False]
    assert not FirstCoordinate(core).judge(states).recognized.any()  # nan: nothing is recognized
