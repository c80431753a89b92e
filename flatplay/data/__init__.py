"""Training data that needs no download (Appendix E, A.1.1).

- :mod:`~flatplay.data.digits`: scikit-learn's bundled digits (default);
- :mod:`~flatplay.data.splits`: the one held-out split, shared by training and the comparison;
- :mod:`~flatplay.data.mnist`: MNIST from local IDX files;
- :mod:`~flatplay.data.glyphs`: 0-9 A-Z from matplotlib's bundled fonts, augmented;
- :mod:`~flatplay.data.grid`: labelled images registered to the ShapeGridWorld grid and drawn by the env;
- :mod:`~flatplay.data.arrangements`: random arrangements from an env's reset distribution, uniform targets;
- :mod:`~flatplay.data.scrambled`: scrambled digits (part of a digit's cells moved), soft targets.
"""

from flatplay.data.arrangements import random_arrangements, uniform_targets
from flatplay.data.digits import DIGIT_CATEGORIES, load_bundled_digits
from flatplay.data.glyphs import GLYPH_CATEGORIES, render_glyphs
from flatplay.data.grid import grid_dataset, load_source, render_grid
from flatplay.data.mnist import load_mnist, read_idx, write_idx
from flatplay.data.scrambled import scramble_cells, scrambled_digits, scrambled_targets
from flatplay.data.splits import split_indices

__all__ = ["DIGIT_CATEGORIES", "GLYPH_CATEGORIES", "grid_dataset", "load_bundled_digits", "load_mnist",
           "load_source", "random_arrangements", "read_idx", "render_glyphs", "render_grid",
           "scramble_cells", "scrambled_digits", "scrambled_targets", "split_indices", "uniform_targets", "write_idx"]
