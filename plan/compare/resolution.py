"""The resolution study (Fig. 3.1, Section 3.1.1): the same held-out images registered at several
grid sizes and drawn, scored by every model.

It needs an environment drawn on a cell grid that images can be registered to (``width``,
``height``, ``size`` px per cell, ``n_pixels`` objects and ``render_cells``: ShapeGridWorld); any
other env is refused with one line.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from flatplay.data.grid import split_cells
from flatplay.envs import make_core
from flatplay.errors import check
from plan.compare.measures import label_indices, set_summary
from plan.compare.models import ScoredModel, score_images
from plan.compare.samples import SampleSettings
from plan.compare.statistics import Bootstrap

GRID_PARAMS = ("width", "height", "size", "n_pixels", "color")


def check_grid(core) -> None:
    """Refuse (ConfigError, one line) an env whose images cannot be registered to a cell grid."""
    params = core.params_dict()
    check(all(k in params for k in GRID_PARAMS) and callable(getattr(core, "render_cells", None)),
          f"resolution.sizes needs an env drawn on a cell grid ({', '.join(GRID_PARAMS)}, render_cells), "
          f"which {core.title} is not; set resolution.sizes to []")


def grid_core(core, g: int):
    """``core`` rebuilt as a ``g x g`` grid whose image keeps about its size (cells of
    ``round(width * size / g)`` px) with at most ``g * g`` objects and no initial arrangement."""
    base = core.params_dict()
    px = base["width"] * base["size"]
    params = {**base, "width": g, "height": g, "size": max(1, round(px / g)),
              "n_pixels": min(base["n_pixels"], g * g), "initial_cells": None, "initial_values": None,
              "control_boundaries": None}
    return make_core(core.name, **params)


def resolution_study(models: Sequence[ScoredModel], core, sizes: Sequence[int], settings: SampleSettings,
                     seed: int, boot: Bootstrap = Bootstrap(), *,
                     tick: Callable[[int], None] | None = None) -> dict[str, list[dict]]:
    """The same held-out creations registered at several grid sizes (Fig. 3.1, Section 3.1.1).

    For each size ``g`` the grid of ``core`` is rebuilt by :func:`grid_core`; the same ``n_true``
    held-out images (:func:`flatplay.data.grid.split_cells`, the split training validates on, picked
    with ``seed``) are registered to it (A.1.1) and drawn, only the lit cells. Returns
    ``{label: [{"size", "accuracy", "top_prob", "entropy"}, ...]}``.
    """
    check_grid(core)
    check(all(int(g) >= 2 for g in sizes), f"resolution.sizes must all be >= 2, got {list(sizes)}")
    rows: dict[str, list[dict]] = {m.label: [] for m in models}
    picked = None
    for g in sizes:
        core_g = grid_core(core, int(g))
        cells, values, names = split_cells(core_g, "heldout", **settings.held_out())
        if picked is None:
            rng = np.random.default_rng([seed, 4])
            picked = np.sort(rng.choice(len(names), size=min(settings.n_true, len(names)), replace=False))
        images = core_g.render_cells(cells[picked], values[picked] if core_g.params_dict()["color"] else None)
        for model in models:
            model.reset(None, images[0])
        scores = score_images(models, images)
        for model, s in zip(models, scores):
            labels = label_indices([names[i] for i in picked], model.categories)
            rows[model.label].append({"size": int(g), **set_summary(s["probs"], labels, boot)})
        if tick is not None:
            tick(len(picked))
    return rows
