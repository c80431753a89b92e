"""scikit-learn's bundled handwritten digits: the default, offline stand-in for MNIST (Appendix E).

1797 images of 8 x 8 pixels with grey levels 0..16 and labels 0..9, shipped inside scikit-learn,
so training works with no download. Images come back as ``uint8 [N, 8, 8]`` (0..255), white
strokes on black, the convention :func:`flatplay.registration.register` expects.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

DIGIT_CATEGORIES = [str(d) for d in range(10)]
SKLEARN_FILE = ("datasets", "data", "digits.csv.gz")  # what sklearn.datasets.load_digits reads


def load_bundled_digits() -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [1797, 8, 8], labels int64 [1797])``: ``sklearn.datasets.load_digits``'s data.

    Read straight from scikit-learn's data file (one CSV row per image: 64 grey levels, then the
    label), which is what ``load_digits`` parses, without importing scikit-learn (about 0.7 CPU-s,
    paid by every free-play run since its summary is judged, flatplay.judges); ``load_digits`` itself
    where the file is not where this scikit-learn keeps it."""
    spec = importlib.util.find_spec("sklearn")  # finds the package without importing it
    file = (Path(next(iter(spec.submodule_search_locations)), *SKLEARN_FILE)
            if spec is not None and spec.submodule_search_locations else None)
    if file is not None and file.is_file():
        data = np.loadtxt(file, delimiter=",")
        grey, target = data[:, :-1].reshape(-1, 8, 8), data[:, -1]
    else:
        from sklearn.datasets import load_digits  # scikit-learn takes over a second to import

        bunch = load_digits()
        grey, target = bunch.images, bunch.target
    images = np.round(grey * (255.0 / 16.0)).astype(np.uint8)
    return images, target.astype(np.int64)
