"""The library of named Tangram figures (targets for the closeness reward (3.1), true positives, data).

Figures live in the package data file ``flatplay/data/files/figures.json`` as seven piece poses
``(x, y, angle, flipped)`` each (the order of :data:`flatplay.envs.geometry.PIECE_NAMES`; angle in
units of pi). They were designed on a lattice of 1/16 canvas units with every piece at a multiple of
45 degrees and snapped to exact poses with :func:`flatplay.envs.geometry.pose_from_vertices`; the
tests check that every figure lies in the canvas and is overlap-free.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from flatplay.errors import ConfigError

FIGURES_FILE = Path(__file__).parent / "data" / "files" / "figures.json"


@functools.lru_cache(maxsize=1)
def _library() -> dict[str, Any]:
    with open(FIGURES_FILE, encoding="utf-8") as f:
        data = json.load(f)
    return data["figures"]


def figure_names() -> list[str]:
    """Names of all figures in the library, in file order."""
    return list(_library())


def _entry(name: str) -> dict[str, Any]:
    lib = _library()
    if name not in lib:
        raise ConfigError(f"figure must be one of {list(lib)}, got {name!r}")
    return lib[name]


def figure_poses(name: str) -> np.ndarray:
    """The seven poses ``[7, 4]`` of figure ``name``."""
    return np.array(_entry(name)["poses"], dtype=np.float64)


def figure_state(name: str, core=None) -> np.ndarray:
    """Figure ``name`` as a Tangram state ``[30]``.

    The agent part ``(current, t)`` is ``(0, 0)``, or, given a ``TangramCore``, that core's first
    movable piece and 0, so the state can be fed to that core directly (e.g. as a reset state).
    """
    state = np.zeros(30)
    state[:28] = figure_poses(name).reshape(-1)
    if core is not None:
        state[28] = core.movable[0]
    return state


def augment_figure(state: np.ndarray, rng: np.random.Generator, max_shift: float, max_rotation: float) -> np.ndarray:
    """A whole-figure augmentation of a Tangram state ``[30]``: every pivot is rotated by one small
    angle drawn from ``[-max_rotation, max_rotation]`` (units of pi, about the figure's mean pivot)
    and shifted by one offset drawn from ``[-max_shift, max_shift]^2``; every piece's angle turns
    with it, so the figure stays rigid (and overlap-free)."""
    out = np.array(state, dtype=np.float64)
    pieces = out[:28].reshape(7, 4)
    theta = rng.uniform(-max_rotation, max_rotation)
    c, s = math.cos(math.pi * theta), math.sin(math.pi * theta)
    centre = pieces[:, :2].mean(axis=0)
    rel = pieces[:, :2] - centre
    pieces[:, :2] = centre + rel @ np.array([[c, s], [-s, c]]) + rng.uniform(-max_shift, max_shift, size=2)
    pieces[:, 2] += theta
    out[:28] = pieces.reshape(-1)
    return out
