"""Diagnostic (issue 20): how far can the planner get when the semantic landscape is perfect?

Registers a reward term ``oracle`` whose reward is the silhouette judge's score of the best figure
(IoU under the best rigid alignment, flatplay/judges/tangram.py) and runs ``flatplay plan`` with it.
This is an upper bound for what any reward model can give the planner, never a shipped reward: the
reward models never see the judge (issue 20's rules), and semantic runs never use this term.

    python scripts/tangram_oracle.py --config configs/plan/demo_tangram.yaml \\
        --reward.semantics.weight 0 --reward.oracle.weight 1 --out runs/oracle/seed0
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from flatplay.judges import judge_for
from plan.config import TermConfig, register_term


class JudgeOracle:
    """Reward = the judge's best-figure score of each state (no images needed: it rasterises states)."""

    needs_images = False

    def __init__(self, core):
        self.judge = judge_for(core)

    def reset(self, initial_state=None, initial_image=None) -> None:
        pass

    def __call__(self, states: np.ndarray, images=None) -> np.ndarray:
        return np.asarray(self.judge.judge(np.asarray(states)).score, dtype=np.float64)


@dataclass
class OracleConfig(TermConfig):
    pass


register_term("oracle", OracleConfig, lambda cfg, ctx: JudgeOracle(ctx.core))

if __name__ == "__main__":
    from flatplay.cli import main

    sys.exit(main(["plan", *sys.argv[1:]]))
