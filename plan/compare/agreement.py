"""The thesis's question as a table (issue 12, Section 3; Chapter 1 and Section 3.2): does free play
with a reward model build what an independent observer recognizes as the model's class, or a false
positive only the model "sees"?

Per finished run directory of free play with a semantics reward (:func:`run_row`): the judge's
verdict on the final state (:func:`flatplay.judges.run.judge_run`) and the reward model's final top
class and probability (summary.json). A run is

* **agreed** when the judge recognizes the reward model's top class (its best category is that class
  and its score passes the calibrated threshold), and
* **fooled** when the reward model is confident, top probability >= ``fooled_prob`` (0.9), but the
  judge does not recognize its class: the planner found an input the model reads as a class and an
  observer does not.

Per group of runs (one reward model, the same planner settings, the same seeds; :func:`group_summary`):
the agreement rate, the mean judge score (the score of the judge's best category: how much the
creation looks like any category at all), the mean final top probability and the fooled rate, each
with a percentile bootstrap interval (:class:`plan.compare.statistics.Bootstrap`, runs resampled as a
whole). Every group after the first also gets its difference to the first, seed by seed
(:func:`paired_difference`): free play from the same seed starts from the same random state
(``core.reset`` with ``[run.seed, 0]``), so the difference is paired.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from flatplay.errors import FlatplayError, check
from flatplay import runs
from flatplay.judges.run import judge_run
from flatplay.rewards.regularity import Regularity
from plan import rundir
from plan.compare.statistics import Bootstrap

FOOLED_PROB = 0.9  # "the planner fooled the model": top probability at least this, not recognized

# table measure -> (row field, heading, format digits)
MEASURES: dict[str, tuple[str, str, int]] = {
    "agreement": ("agreed", "agreement rate", 2),
    "judge_score": ("judge_score", "judge score", 3),
    "top_prob": ("top_prob", "final top prob", 3),
    "fooled": ("fooled", "fooled rate (top prob >= {p:g}, not recognized)", 2),
    "rair": ("rair", "final RaIR", 3),
    "compactness": ("compactness", "compactness (hull / piece area)", 2),
    "stray": ("stray", "stray cells (none within 3)", 1),
}
# measures a row has only for some envs: a table shows them when every run of it has them
OPTIONAL = ("rair", "compactness", "stray")


def is_fooled(top_prob: float | None, agreed: bool, fooled_prob: float = FOOLED_PROB) -> bool:
    """The reward model is confident (``top_prob >= fooled_prob``) and the judge does not recognize
    its top class."""
    return top_prob is not None and float(top_prob) >= fooled_prob and not agreed


def run_row(run_dir: str | Path, fooled_prob: float = FOOLED_PROB) -> dict[str, Any]:
    """One finished free-play run as a table row: ``{"run", "seed", "steps", "top_class",
    "top_prob", "judge_category", "judge_score", "recognized", "agreed", "fooled", "rair"[,
    "compactness"][, "stray"]}`` (see the module docstring). ``rair`` is the normalised RaIR of the final state
    with the env's own settings (``core.rair_defaults()``, the same for every run whatever its reward),
    ``compactness`` the env's ``core.compactness`` of it where the env has one (Tangram: convex hull
    area over piece area), ``stray`` its ``core.stray_cells`` where the env has them (ShapeGridWorld:
    lit cells with no other lit cell within 3 cells). A run without a reward-model top class (no semantics term) is refused."""
    path = Path(run_dir)
    verdict = judge_run(path)
    check(verdict["top_class"] is not None and verdict["top_prob"] is not None,
          f"run {str(path)!r} records no reward-model top class (the agreement table needs free play with a "
          "semantics reward)", FlatplayError)
    agreed = bool(verdict["agreed"])
    top_prob = float(verdict["top_prob"])
    final = verdict["final"]
    core = runs.run_core(path)
    last = np.asarray(runs.read_trajectory(path, core)["states"], dtype=np.float64)[-1:]
    row = {"run": str(path), "seed": int(rundir.read_config(path).run.seed), "steps": int(verdict["steps"]),
           "top_class": verdict["top_class"], "top_prob": top_prob, "judge_category": final["category"],
           "judge_score": float(final["score"]), "recognized": bool(final["recognized"]), "agreed": agreed,
           "fooled": is_fooled(top_prob, agreed, fooled_prob),
           "rair": float(Regularity(core, **core.rair_defaults())(last)[0])}
    if hasattr(core, "compactness"):
        row["compactness"] = float(core.compactness(last)[0])
    if hasattr(core, "stray_cells"):
        row["stray"] = int(core.stray_cells(last)[0])
    return row


def measures(rows: Sequence[dict[str, Any]]) -> dict[str, tuple[str, str, int]]:
    """The :data:`MEASURES` every row has (the :data:`OPTIONAL` ones only where all rows have them)."""
    return {k: v for k, v in MEASURES.items() if k not in OPTIONAL or all(v[0] in r for r in rows)}


def _values(rows: Sequence[dict[str, Any]], field: str) -> np.ndarray:
    return np.array([float(r[field]) for r in rows], dtype=np.float64)


def group_summary(label: str, rows: Sequence[dict[str, Any]], boot: Bootstrap = Bootstrap()) -> dict[str, Any]:
    """``{"label", "n", "n_agreed", "n_fooled", <measure>: {"mean", "lo", "hi", "n"}, "runs"}`` of
    one group of runs (:data:`MEASURES`; rates are means of 0/1 per run)."""
    check(len(rows) > 0, f"agreement group {label!r} has no runs", FlatplayError)
    out: dict[str, Any] = {"label": label, "n": len(rows), "n_agreed": int(sum(r["agreed"] for r in rows)),
                           "n_fooled": int(sum(r["fooled"] for r in rows))}
    for name, (field, _, _) in measures(rows).items():
        out[name] = boot.mean(_values(rows, field))
    out["runs"] = [dict(r) for r in rows]
    return out


def paired_difference(base: Sequence[dict[str, Any]], other: Sequence[dict[str, Any]],
                      boot: Bootstrap = Bootstrap()) -> dict[str, Any] | None:
    """``other - base`` per measure over the seeds both groups played, seed by seed, with a bootstrap
    interval of the mean difference: ``{"seeds": [...], <measure>: {"mean", "lo", "hi", "n"}}``;
    None when they share no seed."""
    by_seed = {r["seed"]: r for r in base}
    seeds = sorted(s for s in {r["seed"] for r in other} if s in by_seed)
    if not seeds:
        return None
    mine = {r["seed"]: r for r in other}
    out: dict[str, Any] = {"seeds": seeds}
    for name, (field, _, _) in measures([*base, *other]).items():
        out[name] = boot.mean(np.array([float(mine[s][field]) - float(by_seed[s][field]) for s in seeds]))
    return out


def agreement_table(groups: Sequence[tuple[str, Sequence[str | Path]]], boot: Bootstrap = Bootstrap(),
                    fooled_prob: float = FOOLED_PROB) -> dict[str, Any]:
    """The agreement document of ``groups`` (``(label, run directories)``, the first is the reference
    of the differences): ``{"fooled_prob", "bootstrap", "groups": [group_summary ...],
    "differences": [{"label", "against", ...paired_difference} ...]}``."""
    check(0.0 < fooled_prob <= 1.0, f"fooled_prob must lie in (0, 1], got {fooled_prob}", FlatplayError)
    rows = [(label, [run_row(d, fooled_prob) for d in dirs]) for label, dirs in groups]
    summaries = [group_summary(label, r, boot) for label, r in rows]
    differences = []
    for label, r in rows[1:]:
        diff = paired_difference(rows[0][1], r, boot)
        if diff is not None:
            differences.append({"label": label, "against": rows[0][0], **diff})
    return {"fooled_prob": fooled_prob, "bootstrap": dataclasses.asdict(boot), "groups": summaries,
            "differences": differences}


# --- markdown ---------------------------------------------------------------------------------------
def _ci(d: dict[str, Any], digits: int, signed: bool = False) -> str:
    if d is None or d.get("mean") is None or math.isnan(d["mean"]):
        return "-"
    sign = "+" if signed else ""
    return f"{d['mean']:{sign}.{digits}f} [{d['lo']:{sign}.{digits}f}, {d['hi']:{sign}.{digits}f}]"


def table_markdown(doc: dict[str, Any], title: str | None = None) -> str:
    """The markdown table of one agreement document: one line per group (counts, means and
    intervals), then one line per paired difference to the first group."""
    shown = {k: v for k, v in MEASURES.items() if all(k in g for g in doc["groups"])}
    heads = [h.format(p=doc["fooled_prob"]) for _, h, _ in shown.values()]
    lines = [f"**{title}**\n" if title else "",
             "| reward model | runs | agreed | " + " | ".join(heads) + " |",
             "|---|---|---|" + "---|" * len(heads)]
    for g in doc["groups"]:
        cells = [_ci(g[name], digits) for name, (_, _, digits) in shown.items()]
        lines.append(f"| {g['label']} | {g['n']} | {g['n_agreed']} of {g['n']} (fooled {g['n_fooled']}) | "
                     + " | ".join(cells) + " |")
    for d in doc["differences"]:
        cells = [_ci(d.get(name), digits, signed=True) for name, (_, _, digits) in shown.items()]
        lines.append(f"| {d['label']} - {d['against']} (paired by seed) | {len(d['seeds'])} | | "
                     + " | ".join(cells) + " |")
    level = doc["bootstrap"]["level"]
    lines.append(f"\nBrackets: {level:.0%} percentile bootstrap intervals ({doc['bootstrap']['n']} resamples "
                 "of the runs).")
    return "\n".join(line for line in lines if line != "") + "\n"


def runs_markdown(doc: dict[str, Any]) -> str:
    """Per run: seed, the reward model's verdict, the judge's verdict."""
    lines = ["| reward model | seed | model: top class (prob) | judge: best category (score) | recognized | agreed |",
             "|---|---|---|---|---|---|"]
    for g in doc["groups"]:
        for r in g["runs"]:
            lines.append(f"| {g['label']} | {r['seed']} | {r['top_class']} ({r['top_prob']:.3f}) | "
                         f"{r['judge_category']} ({r['judge_score']:.3f}) | {'yes' if r['recognized'] else 'no'} | "
                         f"{'yes' if r['agreed'] else ('no, fooled' if r['fooled'] else 'no')} |")
    return "\n".join(lines) + "\n"
