"""Bootstrap confidence intervals for the comparison's means (seeded, paired across models).

The thesis compared reward models by eye (Section 3.2, Appendix E); the comparison attaches a
percentile bootstrap interval to every mean instead. The resampling indices depend only on the seed
and the sample count, so every model measured on the same samples is resampled the same way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flatplay.errors import check


def bootstrap_ci(values: np.ndarray, *, seed: int = 0, n_boot: int = 1000,
                 level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values [n]``.

    The resampling indices depend only on ``seed``, ``n`` and ``n_boot``, so every model measured on
    the same samples is resampled the same way (paired intervals). NaNs are left out.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    if v.size == 0:
        return (float("nan"), float("nan"))
    if v.size == 1 or n_boot <= 0:
        return (float(v.mean()), float(v.mean()))
    idx = np.random.default_rng(seed).integers(0, v.size, size=(n_boot, v.size))
    means = v[idx].mean(1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    return (float(lo), float(hi))


def mean_ci(values: np.ndarray, *, seed: int = 0, n_boot: int = 1000, level: float = 0.95) -> dict:
    """``{"mean", "lo", "hi", "n"}`` of ``values`` (NaNs left out) with a bootstrap interval."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    lo, hi = bootstrap_ci(v, seed=seed, n_boot=n_boot, level=level)
    return {"mean": float(v.mean()) if v.size else float("nan"), "lo": lo, "hi": hi, "n": int(v.size)}


def gap_ci(fp: np.ndarray, tp: np.ndarray, *, seed: int = 0, n_boot: int = 1000,
           level: float = 0.95) -> dict:
    """Mean FP entropy - mean TP entropy (adversarial performance, Section 3.4.8) with a bootstrap
    interval that resamples both sets independently."""
    fp = np.asarray(fp, dtype=np.float64).ravel()
    tp = np.asarray(tp, dtype=np.float64).ravel()
    gap = float(fp.mean() - tp.mean())
    if n_boot <= 0 or fp.size < 2 or tp.size < 2:
        return {"mean": gap, "lo": gap, "hi": gap, "n": int(min(fp.size, tp.size))}
    rng = np.random.default_rng(seed)
    i = rng.integers(0, fp.size, size=(n_boot, fp.size))
    j = rng.integers(0, tp.size, size=(n_boot, tp.size))
    diffs = fp[i].mean(1) - tp[j].mean(1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(diffs, [a, 1.0 - a])
    return {"mean": gap, "lo": float(lo), "hi": float(hi), "n": int(min(fp.size, tp.size))}


# resamples per interval: fewer than 10 collapse the interval onto a few means; the resampling draws
# n x (sample count) indices at once, so the upper bound keeps that array within memory
N_BOOT_RANGE = (10, 100_000)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclasses.dataclass(frozen=True)
class Bootstrap:
    """Bootstrap settings shared by every interval (config section ``bootstrap``): resamples,
    confidence level, seed."""

    n: int = 1000
    level: float = 0.95
    seed: int = 0

    def __post_init__(self):
        low, high = N_BOOT_RANGE
        check(_is_int(self.n) and low <= self.n <= high,
              f"bootstrap.n must be an integer in [{low}, {high}] (resamples per interval; 1000 is usual), got {self.n!r}")
        check(isinstance(self.level, (int, float)) and 0.0 < self.level < 1.0,
              f"bootstrap.level must lie in (0, 1), got {self.level!r}")
        check(_is_int(self.seed) and self.seed >= 0, f"bootstrap.seed must be an integer >= 0, got {self.seed!r}")

    def mean(self, values) -> dict:
        """:func:`mean_ci` with these settings."""
        return mean_ci(values, seed=self.seed, n_boot=self.n, level=self.level)

    def gap(self, fp, tp) -> dict:
        """:func:`gap_ci` with these settings."""
        return gap_ci(fp, tp, seed=self.seed, n_boot=self.n, level=self.level)
