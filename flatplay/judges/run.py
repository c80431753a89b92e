"""Post hoc judging of a run directory (issue 12, Section 1: "every run directory can be judged
post hoc").

The run is read through :mod:`plan.rundir` (this module, unlike the rest of
:mod:`flatplay.judges`, builds on the planner package) (its config rebuilds the env core, ``trajectory.npz``
holds every state); the reward model's top class comes from ``summary.json`` (``top_class``) or,
for a run that has none, from the last record of ``steps.jsonl``. A run is *agreed* when the
judge recognizes the reward model's top class in the final state.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flatplay.errors import ConfigError, FlatplayError
from flatplay.judges import judge_for
from plan import rundir


def reward_model_top(run_dir: Path) -> tuple[dict[str, Any], str]:
    """``({"top_class", "top_prob"}, where)``: the reward model's verdict on the final state, from
    summary.json, else the last record of steps.jsonl (both None if neither has one)."""
    summary_file = run_dir / rundir.SUMMARY
    if summary_file.is_file():
        try:
            summary = json.loads(summary_file.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise FlatplayError(f"{summary_file} is not readable JSON") from None
        if isinstance(summary, dict) and summary.get("top_class") is not None:
            return {"top_class": str(summary["top_class"]), "top_prob": summary.get("top_prob")}, rundir.SUMMARY
    records = rundir.read_steps(run_dir / rundir.STEPS)
    for record in reversed(records):
        if record.get("top_class") is not None:
            return {"top_class": str(record["top_class"]), "top_prob": record.get("top_prob")}, rundir.STEPS
    return {"top_class": None, "top_prob": None}, ""


def steps_top_classes(run_dir: Path) -> dict[int, str]:
    """step -> the reward model's top class, from steps.jsonl."""
    return {int(r["step"]): str(r["top_class"]) for r in rundir.read_steps(run_dir / rundir.STEPS)
            if "step" in r and r.get("top_class") is not None}


def judge_run(run_dir: str | Path, every: int | None = None) -> dict[str, Any]:
    """The judge's verdict on a finished run directory.

    Returns ``{"run", "env", "judge", "threshold", "judge_categories", "steps", "final",
    "top_class", "top_prob", "top_class_from", "agreed"}`` where ``final`` is the verdict on the
    last state (``{"step", "category", "score", "recognized"}``) and ``agreed`` says whether it
    recognizes the reward model's top class (None when the run records no top class). With
    ``every = k`` also ``"trajectory"``: the verdicts on states 0, k, 2k, ... and the last, each with
    the reward model's top class at that step (from steps.jsonl) and whether they agree.
    """
    if every is not None and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
        raise ConfigError(f"every must be a positive integer, got {every!r}")
    path = Path(run_dir)
    cfg = rundir.read_config(path)
    core = rundir.core_of(cfg, path / rundir.CONFIG)
    states = np.asarray(rundir.read_trajectory(path)["states"], dtype=np.float64)
    judge = judge_for(core)
    if judge is None:
        raise FlatplayError(f"run {str(path)!r}: {core.title} has no judge")
    top, where = reward_model_top(path)
    last = len(states) - 1
    picked = [last] if every is None else sorted(set(range(0, last + 1, every)) | {last})
    verdicts = judge.judge(states[picked])
    final = {"step": last, **verdicts.record(len(picked) - 1)}
    agreed = None if top["top_class"] is None else bool(verdicts.recognizes(
        [None] * (len(picked) - 1) + [top["top_class"]])[-1])
    out: dict[str, Any] = {"run": str(path), "env": core.name, "judge": judge.kind,
                           "threshold": judge.plain_threshold(), "judge_categories": list(judge.categories),
                           "steps": last, "final": final, **top, "top_class_from": where, "agreed": agreed}
    if every is not None:
        classes = steps_top_classes(path)
        tops = [classes.get(step) for step in picked]
        tops[-1] = top["top_class"] if top["top_class"] is not None else tops[-1]
        hits = verdicts.recognizes(tops)
        out["trajectory"] = [{"step": step, **verdicts.record(i), "top_class": tops[i],
                              "agreed": None if tops[i] is None else bool(hits[i])}
                             for i, step in enumerate(picked)]
    return out
