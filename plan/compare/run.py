"""One comparison: draw the samples, run every measurement for every model and assemble the metrics
document (what ``metrics.json`` holds; :mod:`plan.compare.report` writes it out).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Sequence

from plan.compare.config import ImageSetEntry
from plan.compare.measures import measure
from plan.compare.models import ScoredModel
from plan.compare.posthoc import posthoc_scores
from plan.compare.resolution import resolution_study
from plan.compare.samples import SampleSettings, load_image_folder, make_samples
from plan.compare.statistics import Bootstrap

FORMAT, VERSION = "flatplay-compare", 1


class Progress:
    """A tqdm bar over the stages of the comparison (or nothing when disabled)."""

    def __init__(self, total: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm  # only when a bar is shown

            self.bar = tqdm(total=total, desc="compare", unit="stage", file=sys.stderr)

    def stage(self, name: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(name)

    def done(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_compare(models: Sequence[ScoredModel], core, *, samples: SampleSettings = SampleSettings(),
                image_sets: Sequence[ImageSetEntry] = (), resolution: Sequence[int] = (),
                posthoc: Sequence[str] = (), boot: Bootstrap = Bootstrap(), seed: int = 0,
                progress: bool = False, env_name: str | None = None) -> dict:
    """Run every measurement for ``models`` in ``core``; returns the metrics document (metrics.json).

    Everything random is drawn from ``seed`` (samples) and ``boot.seed`` (intervals), so the same
    config gives the same document.
    """
    bar = Progress(3 + bool(resolution) + len(posthoc), progress)
    try:
        bar.stage("samples")
        sets = [load_image_folder(s.path, s.kind, core.image_shape[:2], s.name, s.label) for s in image_sets]
        smp = make_samples(core, samples, seed, sets)
        bar.done()
        bar.stage("scoring")
        per_model = measure(models, core, smp, boot)
        bar.done()
        if resolution:
            bar.stage("resolution")
            res = resolution_study(models, core, list(resolution), samples, seed, boot)
            for entry in per_model:
                entry["resolution"] = res[entry["label"]]
            bar.done()
        runs = []
        for run_dir in posthoc:
            bar.stage(f"posthoc {Path(run_dir).name}")
            runs.append({"run": str(run_dir), "models": posthoc_scores(models, run_dir)})
            bar.done()
        bar.stage("done")
        bar.done()
    finally:
        bar.close()
    return {
        "format": FORMAT, "version": VERSION,
        "env": {"name": env_name or core.name, "params": core.params_dict()},
        "seed": seed, "bootstrap": dataclasses.asdict(boot), "samples": {
            **dataclasses.asdict(samples),
            "n_random_drawn": int(len(smp.random_states)), "n_true_drawn": int(len(smp.true_states)),
            "rollout_starts": smp.rollout_names,
            "image_sets": {s.name: {"kind": s.kind, "n": int(len(s.images))} for s in smp.image_sets}},
        "models": per_model,
        "posthoc": runs,
    }
