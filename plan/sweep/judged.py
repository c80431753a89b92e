"""A sweep of free play, judged (issue 22): per setting of a sweep, the agreement table of its runs.

A sweep's own summary (:mod:`plan.sweep.results`) holds what the runs' summary.json says: the reward,
the reward model's top probability, the judge's verdict. The thesis's reward studies (Sections 3.4.2,
3.4.3, 3.5.1, 3.5.2) ask more of the same runs: how often the judge recognizes the reward model's class
(agreement), how often the model is confident where the judge sees nothing (fooled), the judge's score,
and what the creations look like: the final RaIR, Tangram's compactness, ShapeGridWorld's stray cells.
Those come from :func:`plan.compare.agreement.run_row` on each finished run directory, grouped by
setting (:func:`judged_entries`); the thesis's own measure, the **cumulative reward** (the sum over
the run's steps of the reward it was planned for, Fig. 3.22), is added per run from steps.jsonl.

Settings are judged in the order of the sweep's axes; unfinished runs are left out (``n`` says how
many a setting has). Outputs for a page: :func:`entries_markdown` (a table), :func:`heatmap` (one
measure over two axes, Fig. 3.22), :func:`trajectories` (the mean reward per step of every setting,
Figs. 3.23/3.26/3.28) and :func:`montage` (the final creations captioned with the judge's verdict).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from flatplay import atomic, runs as rundirs
from flatplay.errors import FlatplayError, check
from plan.compare.agreement import FOOLED_PROB, group_summary, run_row
from plan.compare.statistics import Bootstrap
from plan.sweep.config import SweepConfig
from plan.sweep.settings import expand, runs

# entry key -> (heading, digits) of the judged measures, in table order (rates are 0/1 means per run)
COLUMNS: dict[str, tuple[str, int]] = {
    "agreement": ("agreed", 2),
    "fooled": ("fooled", 2),
    "judge_score": ("judge score", 3),
    "top_prob": ("final top prob", 3),
    "cumulative_reward": ("cumulative reward", 1),
    "rair": ("final RaIR", 3),
    "compactness": ("compactness", 2),
    "stray": ("stray cells", 1),
}


def _steps_of(run_dir: Path) -> list[dict[str, Any]]:
    steps = rundirs.read_steps(run_dir / rundirs.STEPS, strict=True)
    check(bool(steps), f"run {str(run_dir)!r} has no steps", FlatplayError)
    return steps


def judged_entries(cfg: SweepConfig, out: str | Path, boot: Bootstrap = Bootstrap(),
                   fooled_prob: float = FOOLED_PROB) -> list[dict[str, Any]]:
    """One entry per setting of ``cfg`` with finished runs under ``out``: the agreement group summary
    (:func:`plan.compare.agreement.group_summary`: ``n``, ``n_agreed``, ``n_fooled``, each measure's
    ``{"mean", "lo", "hi", "n"}``, ``runs``) plus ``setting`` (its id), ``labels`` (axis name ->
    value label), ``cumulative_reward`` (bootstrap mean over runs of the summed per-step reward),
    ``reward_steps`` and ``semantics_steps`` (the mean per-step reward and semantics term over the
    runs, for :func:`trajectories`) and ``steps`` (steps per run)."""
    out = Path(out)
    entries = []
    for setting in expand(cfg):
        dirs = [r.dir for r in runs(cfg, out, [setting]) if rundirs.read_summary(r.dir) is not None]
        if not dirs:
            continue
        rows = [run_row(d, fooled_prob) for d in dirs]
        steps = [_steps_of(d) for d in dirs]
        for row, s in zip(rows, steps):
            row["cumulative_reward"] = float(sum(float(rec["reward"]) for rec in s))
        entry = group_summary(setting.id, rows, boot)
        entry.update({"setting": setting.id, "labels": dict(setting.labels),
                      "cumulative_reward": boot.mean(np.array([r["cumulative_reward"] for r in rows])),
                      "steps": int(min(len(s) for s in steps))})
        n = entry["steps"]
        entry["reward_steps"] = np.mean([[float(rec["reward"]) for rec in s[:n]] for s in steps], axis=0).tolist()
        entry["semantics_steps"] = np.mean([[float(rec["terms"].get("semantics", math.nan)) for rec in s[:n]]
                                            for s in steps], axis=0).tolist()
        entries.append(entry)
    return entries


def _cell(stat: Any, digits: int) -> str:
    if not isinstance(stat, dict) or stat.get("mean") is None or math.isnan(stat["mean"]):
        return "-"
    return f"{stat['mean']:.{digits}f} [{stat['lo']:.{digits}f}, {stat['hi']:.{digits}f}]"


def columns(entries: Sequence[dict[str, Any]]) -> list[str]:
    """The :data:`COLUMNS` every entry has (compactness only on Tangram, stray cells only on
    ShapeGridWorld)."""
    return [k for k in COLUMNS if entries and all(isinstance(e.get(k), dict) for e in entries)]


def entries_markdown(entries: Sequence[dict[str, Any]], axes: Sequence[str] | None = None) -> str:
    """A markdown table, one line per setting: its axis values, runs, agreed and fooled counts, and
    every measure of :func:`columns` as mean [bootstrap interval]."""
    check(bool(entries), "no finished runs to tabulate", FlatplayError)
    axes = list(axes) if axes is not None else list(entries[0]["labels"])
    cols = [k for k in columns(entries) if k not in ("agreement", "fooled")]  # those two as counts
    head = "| " + " | ".join(axes) + " | runs | agreed | fooled | " + " | ".join(COLUMNS[k][0] for k in cols) + " |"
    lines = [head, "|" + "---|" * (len(axes) + 3 + len(cols))]
    for e in entries:
        cells = [e["labels"].get(a, "") for a in axes] + [str(e["n"]), f"{e['n_agreed']}", f"{e['n_fooled']}"]
        cells += [_cell(e[k], COLUMNS[k][1]) for k in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def value(entry: dict[str, Any], key: str) -> float:
    """The mean of measure ``key`` of an entry (NaN where it has none)."""
    stat = entry.get(key)
    return float(stat["mean"]) if isinstance(stat, dict) and stat.get("mean") is not None else math.nan


def best(entries: Sequence[dict[str, Any]], key: str) -> dict[str, Any]:
    """The entry with the highest mean of ``key`` (the first of equals, in sweep order)."""
    scored = [(value(e, key), i) for i, e in enumerate(entries) if not math.isnan(value(e, key))]
    check(bool(scored), f"no setting has a value of {key!r}", FlatplayError)
    return entries[max(scored, key=lambda t: (t[0], -t[1]))[1]]


# --- pictures ---------------------------------------------------------------------------------------
def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    return path


def heatmap(entries: Sequence[dict[str, Any]], rows: str, cols: str, panels: Sequence[tuple[str, str]],
            path: str | Path, title: str) -> Path:
    """One panel per ``(measure key, heading)``: the measure's mean over the grid of axis ``rows`` x
    axis ``cols`` (levels in sweep order), each cell annotated (Fig. 3.22 is the cumulative reward)."""
    r_levels = list(dict.fromkeys(e["labels"][rows] for e in entries))
    c_levels = list(dict.fromkeys(e["labels"][cols] for e in entries))
    fig = _figure(3.3 * len(panels) + 0.4, 3.2)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (key, heading) in zip(axes, panels):
        grid = np.full((len(r_levels), len(c_levels)), np.nan)
        for e in entries:
            grid[r_levels.index(e["labels"][rows]), c_levels.index(e["labels"][cols])] = value(e, key)
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        lo, hi = (np.nanmin(grid), np.nanmax(grid)) if np.isfinite(grid).any() else (0.0, 0.0)
        for (i, j), v in np.ndenumerate(grid):
            if not math.isnan(v):
                light = hi > lo and (v - lo) / (hi - lo) < 0.5  # white text on the dark half of viridis
                ax.text(j, i, f"{v:.2f}" if abs(v) < 10 else f"{v:.1f}", ha="center", va="center",
                        fontsize=8, color="white" if light else "black")
        ax.set_xticks(range(len(c_levels)), c_levels)
        ax.set_yticks(range(len(r_levels)), r_levels)
        ax.set_xlabel(cols)
        ax.set_ylabel(rows)
        ax.set_title(heading, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def bars(entries: Sequence[dict[str, Any]], axis: str, panels: Sequence[tuple[str, str]], path: str | Path,
         title: str) -> Path:
    """One panel per ``(measure key, heading)``: the measure's mean and bootstrap interval for each
    value of ``axis``, in sweep order."""
    labels = [e["labels"][axis] for e in entries]
    fig = _figure(2.9 * len(panels) + 0.4, 2.8)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    x = np.arange(len(entries))
    for ax, (key, heading) in zip(axes, panels):
        mean = np.array([value(e, key) for e in entries])
        lo = np.array([e[key]["lo"] if isinstance(e.get(key), dict) else np.nan for e in entries])
        hi = np.array([e[key]["hi"] if isinstance(e.get(key), dict) else np.nan for e in entries])
        ax.bar(x, mean, color="#4c72b0", alpha=0.8)
        ax.errorbar(x, mean, yerr=[mean - lo, hi - mean], fmt="none", ecolor="black", capsize=3, lw=1)
        ax.set_xticks(x, labels, rotation=30 if max(len(t) for t in labels) > 4 else 0, fontsize=8)
        ax.set_xlabel(axis)
        ax.set_title(heading, fontsize=9)
    fig.suptitle(title + " (bars: means over seeds; lines: 95% bootstrap intervals)", fontsize=9)
    return _save(fig, path)


def trajectories(entries: Sequence[dict[str, Any]], path: str | Path, title: str,
                 key: str = "semantics_steps", ylabel: str = "semantics entropy reward") -> Path:
    """The mean per-step ``key`` (``semantics_steps`` or ``reward_steps``) over each setting's runs,
    one line per setting (the thesis's Figs. 3.23, 3.26 and 3.28 plot these as costs)."""
    fig = _figure(6.4, 3.6)
    ax = fig.subplots()
    for e in entries:
        y = np.asarray(e[key], dtype=np.float64)
        ax.plot(np.arange(1, len(y) + 1), y, lw=1.2, label=", ".join(f"{k} {v}" for k, v in e["labels"].items()))
    ax.set_xlabel("env step")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def montage(entries: Sequence[dict[str, Any]], path: str | Path, title: str,
            fooled_prob: float = FOOLED_PROB) -> Path:
    """The final creations, one row per setting and one column per seed, each captioned with the
    reward model's class and the judge's verdict (:func:`plan.compare.recognizability.draw_montage`)."""
    from plan.compare.recognizability import draw_montage

    check(bool(entries), "no finished runs to draw", FlatplayError)
    groups = [{**e, "label": ", ".join(f"{k} {v}" for k, v in e["labels"].items())} for e in entries]
    return draw_montage({"groups": groups, "title": title, "steps": min(e["steps"] for e in entries),
                         "fooled_prob": fooled_prob}, path)


__all__ = ["COLUMNS", "bars", "best", "columns", "entries_markdown", "heatmap", "judged_entries",
           "montage", "trajectories", "value"]
