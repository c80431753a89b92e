"""The sections of a comparison config (configs/compare/*.yaml) that name what to compare.

The sample counts (:class:`plan.compare.samples.SampleSettings`) and the interval settings
(:class:`plan.compare.statistics.Bootstrap`) live beside the code that uses them; the command line
(:mod:`plan.compare.cli`) puts every section together.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

from flatplay.errors import check


@dataclasses.dataclass
class ModelEntry:
    """One model under comparison (``models[]``): a ``load_scorer`` spec, a label and
    semantics-reward settings (tau, alpha_l, beta_i, prompts; :class:`SemanticsReward`)."""

    spec: str
    label: Optional[str] = None
    categories: Optional[list[str]] = None
    reward: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class EnvSection:
    """``env``: the environment to measure in; ``name: null`` takes the render spec of the first
    model that has one."""

    name: Optional[str] = None
    params: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class ImageSetEntry:
    """A user image folder (``image_sets[]``, Section 3.4.8): ``kind`` "true_positive" or
    "adversarial"; ``name`` defaults to the folder name, ``label`` is the class of every image."""

    path: str
    kind: str = "adversarial"
    name: Optional[str] = None
    label: Optional[str] = None


@dataclasses.dataclass
class ResolutionSection:
    """``resolution``: grid sizes of the resolution study (Fig. 3.1); ``[]`` skips it."""

    sizes: list[int] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        ok = isinstance(self.sizes, list) and all(
            isinstance(g, int) and not isinstance(g, bool) and 2 <= g <= MAX_GRID for g in self.sizes)
        check(ok, f"resolution.sizes must be grid sizes in [2, {MAX_GRID}], got {self.sizes!r}")


MAX_GRID = 512  # cells per side in the resolution study
