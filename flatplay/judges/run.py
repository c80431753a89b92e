"""Post hoc judging of a run directory (issue 12, Section 1: "every run directory can be judged
post hoc").

The run is read through :mod:`flatplay.runs`, the run directory's format (its config rebuilds the
env core, ``trajectory.npz`` holds every state); the reward model's top class comes from ``summary.json`` (``top_class``) or,
for a run that has none, from the last record of ``steps.jsonl``. A run is *agreed* when the
judge recognizes the reward model's top class in the final state.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.judges import judge_for
from flatplay import runs


def reward_model_top(run_dir: Path) -> tuple[dict[str, Any], str]:
    """``({"top_class", "top_prob"}, where)``: the reward model's verdict on the final state, from
    summary.json, else the last record of steps.jsonl (both None if neither has one)."""
    summary = runs.read_summary(run_dir)
    if summary is not None and summary.get("top_class") is not None:
        return {"top_class": str(summary["top_class"]), "top_prob": summary.get("top_prob")}, runs.SUMMARY
    records = runs.read_steps(run_dir / runs.STEPS)
    for record in reversed(records):
        if record.get("top_class") is not None:
            return {"top_class": str(record["top_class"]), "top_prob": record.get("top_prob")}, runs.STEPS
    return {"top_class": None, "top_prob": None}, ""


def steps_top_classes(run_dir: Path) -> dict[int, tuple[str, float | None]]:
    """step -> the reward model's ``(top class, top prob)``, from steps.jsonl."""
    return {int(r["step"]): (str(r["top_class"]), r.get("top_prob")) for r in runs.read_steps(run_dir / runs.STEPS)
            if "step" in r and r.get("top_class") is not None}


def judge_run(run_dir: str | Path, every: int | None = None) -> dict[str, Any]:
    """The judge's verdict on a finished run directory.

    Returns ``{"run", "env", "judge", "threshold", "judge_categories", "steps", "final",
    "top_class", "top_prob", "top_class_from", "agreed"}`` where ``final`` is the verdict on the
    last state (``{"step", "category", "score", "recognized"}``) and ``agreed`` says whether it
    recognizes the reward model's top class (None when the run records no top class). With
    ``every = k`` also ``"trajectory"``: the verdicts on states 0, k, 2k, ... and the last, each with
    the reward model's top class and probability at that step (from steps.jsonl) and whether they
    agree; the states themselves are ``"states"`` (``float64 [len(trajectory), D]``, not JSON: the
    CLI drops it).
    """
    if every is not None and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
        raise ConfigError(f"every must be a positive integer, got {every!r}")
    path = Path(run_dir)
    core = runs.run_core(path)
    states = np.asarray(runs.read_trajectory(path, core)["states"], dtype=np.float64)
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
        found = [classes.get(step, (None, None)) for step in picked]
        tops, probs = [c for c, _ in found], [p for _, p in found]
        if top["top_class"] is not None:
            tops[-1], probs[-1] = top["top_class"], top["top_prob"]
        hits = verdicts.recognizes(tops)
        out["trajectory"] = [{"step": step, **verdicts.record(i), "top_class": tops[i], "top_prob": probs[i],
                              "agreed": None if tops[i] is None else bool(hits[i])}
                             for i, step in enumerate(picked)]
        out["states"] = states[picked]
    return out


def false_positives(results: list[dict[str, Any]], min_prob: float) -> dict[str, np.ndarray]:
    """The judged states of ``results`` (:func:`judge_run` with ``every``) where the reward model was
    at least ``min_prob`` sure of a class that the judge does not recognize: the reward model's
    false positives, e.g. hard negatives for its next training (``ClipRendersDataModule(negatives=...)``).

    Returns arrays for one ``.npz``: ``states [M, D]``, ``run`` (index into ``results``), ``step``,
    ``top_class``, ``top_prob``, ``judge_score``, and ``env`` (the env name, one string). A state met
    twice (e.g. a run that stopped moving) is kept once. Refuses results of different envs."""
    check(0.0 <= min_prob <= 1.0, f"min_prob must lie in [0, 1], got {min_prob!r}")
    envs = sorted({r["env"] for r in results})
    check(len(envs) <= 1, f"false positives of different envs cannot share one file: {envs}")
    rows: list[tuple[int, dict[str, Any]]] = []
    states = []
    seen: set[bytes] = set()
    for k, r in enumerate(results):
        check("trajectory" in r, "false_positives needs results judged with every=K")
        for i, entry in enumerate(r["trajectory"]):
            prob = entry.get("top_prob")
            if entry["agreed"] is False and isinstance(prob, (int, float)) and prob >= min_prob:
                key = np.ascontiguousarray(r["states"][i]).tobytes()
                if key not in seen:
                    seen.add(key)
                    rows.append((k, entry))
                    states.append(r["states"][i])
    dim = results[0]["states"].shape[-1] if results else 0
    return {"states": np.array(states, dtype=np.float64).reshape(len(states), dim),
            "run": np.array([k for k, _ in rows], dtype=np.int64),
            "step": np.array([e["step"] for _, e in rows], dtype=np.int64),
            "top_class": np.array([e["top_class"] for _, e in rows], dtype=str),
            "top_prob": np.array([float(e["top_prob"]) for _, e in rows], dtype=np.float64),
            "judge_score": np.array([float(e["score"]) for _, e in rows], dtype=np.float64),
            "env": np.array(envs[0] if envs else "")}
