"""Plots of a sweep: each numeric metric against each axis (``plots/<metric>.png``).

One panel per axis. The x positions are the axis's values in sweep order (numbers on a numeric
scale, other values evenly spaced). Each line is one value of the first other axis, averaged over
the remaining axes and the seeds (the mean of every run with those two values), with its bootstrap
interval as a band; with one axis, or random/quasi samples, it is the mean over all other values. Per-setting means are drawn as dots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from plan.compare.statistics import mean_ci
from plan.sweep.config import SweepConfig, value_label
from plan.sweep.results import Row, is_number


def numeric_metrics(cfg: SweepConfig, rows: list[Row]) -> list[str]:
    out = []
    for m in cfg.metrics:
        values = [r.metrics.get(m) for r in rows if r.error is None and r.metrics.get(m) is not None]
        if values and all(is_number(v) for v in values):
            out.append(m)
    return out


def plot_sweep(out_dir: Path, cfg: SweepConfig, rows: list[Row]) -> list[Path]:
    """Write ``<metric>.png`` for every numeric metric; returns the paths written."""
    if not cfg.axes:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flatplay import atomic

    ok = [r for r in rows if r.error is None]
    paths = []
    for metric in numeric_metrics(cfg, rows):
        n = len(cfg.axes)
        fig, axs = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
        for i, axis in enumerate(cfg.axes):
            _panel(axs[0][i], cfg, ok, metric, i)
        fig.suptitle(f"{metric}" + (f": {cfg.title}" if cfg.title else ""), fontsize=10)
        fig.tight_layout()
        path = out_dir / f"{_safe(metric)}.png"
        with atomic.atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _panel(ax, cfg: SweepConfig, rows: list[Row], metric: str, i: int) -> None:
    axis = cfg.axes[i]
    name = axis.label
    xs_labels = _axis_levels(cfg, rows, i)
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v, _ in xs_labels)
    pos = {lab: (float(v) if numeric else k) for k, (v, lab) in enumerate(xs_labels)}
    others = [a.label for j, a in enumerate(cfg.axes) if j != i]
    group_by = others[0] if others and cfg.search.kind == "grid" else None
    groups = _levels(rows, group_by) if group_by else [None]
    b = cfg.bootstrap
    for g in groups:
        sel = [r for r in rows if group_by is None or r.run.setting.labels[group_by] == g]
        x, mean, lo, hi = [], [], [], []
        for _, lab in xs_labels:
            vals = [float(r.metrics[metric]) for r in sel
                    if r.run.setting.labels[name] == lab and r.metrics.get(metric) is not None]
            if not vals:
                continue
            s = mean_ci(vals, seed=b.seed, n_boot=b.n, level=b.level)
            x.append(pos[lab])
            mean.append(s["mean"])
            lo.append(s["lo"])
            hi.append(s["hi"])
        label = f"{group_by} {g}" if group_by else None
        line, = ax.plot(x, mean, marker="o", ms=3, label=label)
        ax.fill_between(x, lo, hi, alpha=0.15, color=line.get_color())
    # per-setting means (all other axes fixed) as dots
    per: dict[str, list[float]] = {}
    for r in rows:
        if r.metrics.get(metric) is not None:
            per.setdefault(r.run.setting.id, []).append(float(r.metrics[metric]))
    setting_x = {r.run.setting.id: pos[r.run.setting.labels[name]] for r in rows}
    ax.scatter([setting_x[s] for s in per], [sum(v) / len(v) for v in per.values()], s=6, c="k", alpha=0.3)
    ax.set_xlabel(name)
    ax.set_ylabel(metric)
    if not numeric:
        ax.set_xticks(list(pos.values()))
        ax.set_xticklabels(list(pos), rotation=30, ha="right", fontsize=8)
    elif axis.log:
        ax.set_xscale("log")
    if group_by and len(groups) <= 8:
        ax.legend(fontsize=7)


def _axis_levels(cfg: SweepConfig, rows: list[Row], i: int) -> list[tuple[Any, str]]:
    """(value, label) of an axis in sweep order: its values list, or the sampled values sorted."""
    axis = cfg.axes[i]
    if axis.values is not None:
        vals = [(v if not isinstance(v, dict) else value_label(axis, v), value_label(axis, v)) for v in axis.values]
        seen = {r.run.setting.labels[axis.label] for r in rows}
        return [(v, lab) for v, lab in vals if lab in seen]
    levels = {r.run.setting.labels[axis.label]: r.run.setting.values[axis.label] for r in rows}
    return sorted(((v, lab) for lab, v in levels.items()), key=lambda t: t[0])


def _levels(rows: list[Row], name: str) -> list[str]:
    out: list[str] = []
    for r in rows:
        lab = r.run.setting.labels[name]
        if lab not in out:
            out.append(lab)
    return out


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name) or "metric"


__all__ = ["plot_sweep", "numeric_metrics"]
