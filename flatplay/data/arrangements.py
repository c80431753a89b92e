"""Random arrangements: false-positive images drawn from an environment's own reset distribution.

Appendix E augments the digit data with "random arrangements of pixels, target-labeled with a
uniform distribution" (Table E.1: R = 0, 10000 or 60000 of them). Here they come from the reset
distribution of the environment the model will play in (any env of the table, through
:func:`flatplay.envs.make_core`), so they look exactly like what the planner shows the model.
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np

from flatplay.envs import make_core


def uniform_targets(n: int, num_classes: int) -> np.ndarray:
    """``float32 [n, C]`` with every entry ``1 / C``: the target of a random image (Appendix E)."""
    return np.full((n, num_classes), 1.0 / num_classes, dtype=np.float32)


def render_in_chunks(core, states: np.ndarray, chunk: int = 512) -> Iterator[np.ndarray]:
    """Render ``states [n, D]`` ``chunk`` at a time (keeps memory flat for large R)."""
    for start in range(0, len(states), chunk):
        yield core.render(states[start:start + chunk])


def random_arrangements(env: str, params: dict[str, Any] | None, n: int, num_classes: int,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [n, h, w, 3], targets float32 [n, C])``: R random renders, uniform targets."""
    core = make_core(env, **(params or {}))
    states = core.reset(np.random.default_rng(seed), n)
    images = core.render(states) if n else np.zeros((0, *core.image_shape), np.uint8)
    return images, uniform_targets(n, num_classes)
