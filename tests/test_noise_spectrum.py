"""The exponent of iCEM's coloured noise (2.30): power spectrum proportional to f^-beta along the
horizon (FFT method of Timmer & Koenig, /work/shared/REFERENCE.md).

Two independent checks that fail when the exponent is off (e.g. f^-beta used as the amplitude
instead of the power, which doubles it, or beta / 2 used as the power exponent):

- the log-log slope of the power spectrum, averaged over many sequences at a long horizon, is -beta;
- the lag-1 correlation at the planner's horizon H = 16 for beta = 1 equals its analytic value.

The analytic autocorrelation: ``colored_noise`` draws each rfft bin k of a length-H sequence as a
complex Gaussian with power S_k = f_k^-beta (f_k = k / H, f_0 := 1 / H; the DC bin, and the Nyquist
bin for even H, are real) and inverts the FFT, so the sequence is circularly stationary with

    r(l) = [S_0 + 2 sum_{0<k<H/2} S_k cos(2 pi k l / H) + S_{H/2} (-1)^l] / [S_0 + 2 sum S_k + S_{H/2}]

(each interior bin k contributes S_k cos(2 pi k l / H) through itself and its mirror H - k).
"""

import math

import numpy as np
import pytest

from plan.icem import ICEM, colored_noise


def analytic_correlation(beta: float, horizon: int, lag: int) -> float:
    """r(lag) of the formula in the module docstring (even ``horizon``), computed by hand-written loops."""
    num = den = 0.0
    for k in range(horizon // 2 + 1):
        f = k / horizon if k else 1.0 / horizon
        power = f ** (-beta)
        weight = 1.0 if k in (0, horizon // 2) else 2.0
        num += weight * power * math.cos(2 * math.pi * k * lag / horizon)
        den += weight * power
    return num / den


def lag_correlation(x: np.ndarray, lag: int = 1) -> float:
    """Pooled correlation of x[:, t] and x[:, t + lag] over every t (x is N(0, 1) entry-wise)."""
    return float(np.mean(x[:, :-lag] * x[:, lag:]) / np.mean(x * x))


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_log_log_slope_of_the_power_spectrum_is_minus_beta(beta):
    horizon, n = 1024, 2000
    x = colored_noise(np.random.default_rng(10 + int(beta)), beta, (n, horizon))
    power = np.mean(np.abs(np.fft.rfft(x, axis=-1)) ** 2, axis=0)  # averaged periodogram [H/2 + 1]
    f = np.fft.rfftfreq(horizon)
    k = slice(1, horizon // 2)  # the interior bins (no DC, no real-only Nyquist bin)
    slope, _ = np.polyfit(np.log(f[k]), np.log(power[k]), 1)
    # 511 bins, each an average of 2000 exponentials (relative sd ~ 2 %): the fitted slope is within
    # ~0.005 of the truth; a doubled or halved exponent is off by >= 0.5
    assert slope == pytest.approx(-beta, abs=0.03)


def test_lag1_correlation_of_pink_noise_at_horizon_16_matches_the_analytic_value():
    expected = analytic_correlation(1.0, 16, 1)
    # the check has power: an exponent off by a quarter moves r(1) by more than 0.05
    assert abs(analytic_correlation(0.75, 16, 1) - expected) > 0.05
    assert abs(analytic_correlation(1.25, 16, 1) - expected) > 0.05
    assert analytic_correlation(0.0, 16, 1) == pytest.approx(0.0, abs=1e-12)  # white noise
    x = colored_noise(np.random.default_rng(3), 1.0, (100_000, 16))
    # 1.5 M pairs: the sampling error of the pooled estimate is ~ 0.002
    assert lag_correlation(x, 1) == pytest.approx(expected, abs=0.01)
    assert lag_correlation(x, 4) == pytest.approx(analytic_correlation(1.0, 16, 4), abs=0.01)


def test_planner_samples_are_coloured_along_the_horizon_not_the_action_axis():
    """ICEM.sample colours each action dimension over time (2.30): lag-1 correlation along the
    horizon is the analytic one, and the action dimensions are independent of each other."""
    # a wide action box, so that clipping to the bounds does not touch the N(0, 1) samples
    planner = ICEM(3, low=-100.0, high=100.0, horizon=16, noise_beta=1.0, rng=0)
    mean, std = np.zeros((16, 3)), np.ones((16, 3))
    a = planner.sample(40_000, mean, std)  # [N, H, A]
    assert a.shape == (40_000, 16, 3)
    for d in range(3):
        assert lag_correlation(a[:, :, d], 1) == pytest.approx(analytic_correlation(1.0, 16, 1), abs=0.015)
    across = np.mean(a[:, :, 0] * a[:, :, 1]) / np.sqrt(np.mean(a[:, :, 0] ** 2) * np.mean(a[:, :, 1] ** 2))
    assert abs(across) < 0.02
