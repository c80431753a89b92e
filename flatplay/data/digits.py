"""scikit-learn's bundled handwritten digits: the default, offline stand-in for MNIST (Appendix E).

1797 images of 8 x 8 pixels with grey levels 0..16 and labels 0..9, shipped inside scikit-learn,
so training works with no download. Images come back as ``uint8 [N, 8, 8]`` (0..255), white
strokes on black, the convention :func:`flatplay.registration.register` expects.
"""

from __future__ import annotations

import numpy as np

DIGIT_CATEGORIES = [str(d) for d in range(10)]


def load_bundled_digits() -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [1797, 8, 8], labels int64 [1797])`` from ``sklearn.datasets.load_digits``."""
    from sklearn.datasets import load_digits  # scikit-learn takes over a second to import: only when asked for

    bunch = load_digits()
    images = np.round(bunch.images * (255.0 / 16.0)).astype(np.uint8)
    return images, bunch.target.astype(np.int64)
