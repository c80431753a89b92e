"""The comparison's bootstrap intervals (plan/compare/statistics.py) have the level they claim.

A 95 % interval that is really a 90 % one is 16 % narrower (1.645 / 1.960) and misses the true
mean twice as often (10 % against 5 %). Two checks catch that, for the mean interval and for the
gap interval (mean FP entropy - mean TP entropy, Section 3.4.8):

- on one large sample the percentile interval has the width and centre of the normal
  approximation, mean +- z_{(1+level)/2} * se (the central limit theorem; se from the sample);
- on many simulated samples of moderate size the interval covers the true mean / gap at close to
  its nominal rate (the percentile bootstrap under-covers a little at small n: ~94 % at n = 100).

Everything is seeded, so the numbers below are exact on every run; the tolerances say how far a
correct implementation can be from the asymptotic values.
"""

import numpy as np
import pytest

from plan.compare.statistics import Bootstrap, bootstrap_ci, gap_ci, mean_ci

Z = {0.90: 1.6448536, 0.95: 1.9599640, 0.99: 2.5758293}  # standard normal quantiles (1 + level) / 2


@pytest.mark.parametrize("level", [0.90, 0.95, 0.99])
def test_mean_interval_matches_the_normal_approximation_on_a_large_sample(level):
    v = np.random.default_rng(1).exponential(1.0, 5000)  # skewed on purpose; n large enough for the CLT
    se = v.std(ddof=1) / np.sqrt(v.size)
    ci = Bootstrap(n=5000, level=level, seed=0).mean(v)
    assert ci["mean"] == pytest.approx(v.mean())
    # width within 5 % of 2 z se (the quantile estimate from 5000 resamples is good to ~ 2 %);
    # one level down (95 % read as 90 %, 99 % as 95 %) is >= 16 % narrower
    assert (ci["hi"] - ci["lo"]) / (2 * Z[level] * se) == pytest.approx(1.0, abs=0.05)
    assert (ci["hi"] + ci["lo"]) / 2 == pytest.approx(v.mean(), abs=0.1 * se)
    assert (ci["lo"], ci["hi"]) == bootstrap_ci(v, seed=0, n_boot=5000, level=level)


@pytest.mark.parametrize("level", [0.90, 0.95])
def test_gap_interval_matches_the_normal_approximation_on_a_large_sample(level):
    rng = np.random.default_rng(2)
    fp, tp = rng.beta(8, 1, 4000), rng.beta(2, 3, 3000)  # entropies in [0, 1], different sizes
    se = np.sqrt(fp.var(ddof=1) / fp.size + tp.var(ddof=1) / tp.size)  # independent samples
    gap = Bootstrap(n=5000, level=level, seed=0).gap(fp, tp)
    assert gap["mean"] == pytest.approx(fp.mean() - tp.mean())
    assert (gap["hi"] - gap["lo"]) / (2 * Z[level] * se) == pytest.approx(1.0, abs=0.05)
    assert (gap["hi"] + gap["lo"]) / 2 == pytest.approx(gap["mean"], abs=0.1 * se)


def test_95_percent_intervals_cover_the_truth_95_percent_of_the_time():
    """1000 simulated experiments: the mean interval (n = 100, normal data, true mean 0.3) and the
    gap interval (60 exponential FP values with mean 1 against 40 uniform TP values with mean 0.5,
    true gap 0.5). The coverage estimate has a standard error of 0.007: a correct 95 % interval
    lands in [0.925, 0.97], a 90 % one near 0.89."""
    rng = np.random.default_rng(0)
    trials = 1000
    mean_hits = gap_hits = 0
    for t in range(trials):
        ci = mean_ci(rng.normal(0.3, 1.0, 100), seed=t, n_boot=1000, level=0.95)
        mean_hits += ci["lo"] <= 0.3 <= ci["hi"]
        g = gap_ci(rng.exponential(1.0, 60), rng.uniform(0.0, 1.0, 40), seed=t, n_boot=1000, level=0.95)
        gap_hits += g["lo"] <= 0.5 <= g["hi"]
    assert 0.925 <= mean_hits / trials <= 0.97
    assert 0.925 <= gap_hits / trials <= 0.97
