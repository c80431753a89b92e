"""Per-step images of a run for the step slider: every state of ``trajectory.npz`` (or of
``resume.npz`` for a run that has not finished; :func:`flatplay.runs.read_states`) rendered with the
env core of its config and packed
into one sprite sheet ``frames.png`` (one file per run instead of one per step keeps a site of
hundreds of runs small and quick to copy).

At most :data:`MAX_FRAMES` states are drawn (evenly spaced, always the first and the last); a longer
run's slider shows the nearest drawn state at or before each step. Tiles are shrunk so that the sheet
stays within :data:`MAX_SIDE` pixels a side.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
from PIL import Image

from flatplay import atomic

MAX_FRAMES = 1024
MAX_SIDE = 8192
CHUNK = 64


def frame_indices(n_states: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Which states are drawn: all of them, or ``max_frames`` evenly spaced ones (first and last kept)."""
    if n_states <= max_frames:
        return np.arange(n_states)
    return np.unique(np.linspace(0, n_states - 1, max_frames).round().astype(int))


def write_frames(path: Path, core: Any, states: np.ndarray) -> dict[str, Any]:
    """Render ``states`` (read and checked by :func:`flatplay.runs.read_states`) with the run's env
    core into the sprite sheet ``path``.

    Returns the layout the run page's script reads: ``{"file", "cols", "rows", "tile": [w, h],
    "steps": [state index of each tile]}``.
    """
    idx = frame_indices(len(states))
    cols = int(math.ceil(math.sqrt(len(idx))))
    rows = int(math.ceil(len(idx) / cols))
    first = np.asarray(core.render(states[idx[:1]]))[0]
    h, w = first.shape[:2]
    scale = min(1.0, MAX_SIDE / (cols * w), MAX_SIDE / (rows * h))
    tw, th = max(1, int(w * scale)), max(1, int(h * scale))
    sheet = np.full((rows * th, cols * tw, 3), 255, dtype=np.uint8)
    for start in range(0, len(idx), CHUNK):
        images = np.asarray(core.render(states[idx[start:start + CHUNK]]), dtype=np.uint8)
        for k, img in enumerate(images):
            tile = _resize(img, tw, th)
            r, c = divmod(start + k, cols)
            sheet[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = tile[..., :3]
    with atomic.atomic_path(path) as tmp:
        imageio.imwrite(tmp, sheet, format="PNG")
    return {"file": path.name, "cols": cols, "rows": rows, "tile": [tw, th], "native": [int(w), int(h)],
            "steps": idx.tolist()}


def _resize(img: np.ndarray, w: int, h: int) -> np.ndarray:
    if img.shape[1] == w and img.shape[0] == h:
        return img
    return np.asarray(Image.fromarray(img[..., :3]).resize((w, h), Image.BILINEAR))
