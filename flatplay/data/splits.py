"""The one held-out split: which labelled images training validates on and the comparison treats
as true creations (Appendix E: "held-out" digits the classifier never trained on).

Training data modules (:mod:`train.datamodules`) and ``flatplay compare`` (the true creations of
:mod:`plan.compare.samples` and the resolution study) both call :func:`split_indices` with the same
``(n, val_fraction, seed)``, so the images a model was validated on are exactly the ones it is
compared on.
"""

from __future__ import annotations

import numpy as np

from flatplay.errors import check


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic ``(train_idx, val_idx)`` split of ``range(n)``, each sorted ascending.

    A permutation of ``range(n)`` drawn with ``numpy.random.default_rng(seed)``; its first
    ``max(1, round(n * val_fraction))`` entries are held out. Raises ConfigError unless
    ``0 < val_fraction < 1``.
    """
    check(0.0 < val_fraction < 1.0, f"val_fraction must lie in (0, 1), got {val_fraction}")
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(n * val_fraction)))
    return np.sort(order[n_val:]), np.sort(order[:n_val])
