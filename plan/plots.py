"""Figures of free-play runs: images, the animation, reward terms over time with labelled milestone
snapshots (like Fig. 3.25), and the multi-seed aggregate (mean cost trajectories with a band, and a
histogram of final top classes like Fig. H.1). Every file goes through :mod:`flatplay.atomic`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import imageio.v2 as imageio
import numpy as np

from flatplay import atomic
from flatplay.errors import check


def _pyplot():
    """matplotlib's pyplot on the Agg backend, imported on first use: matplotlib is the heaviest
    import of a run and only the finished run's figures need it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_png(path: str | Path, image: np.ndarray) -> None:
    with atomic.atomic_path(path) as tmp:
        imageio.imwrite(tmp, np.asarray(image, dtype=np.uint8), format="PNG")


def write_animation(path: str | Path, core: Any, states: np.ndarray, max_frames: int = 200, fps: int = 10) -> None:
    """animation.gif of the states (at most ``max_frames`` evenly spaced, always the first and last)."""
    check(fps >= 1, f"run.animation_fps must be >= 1 (frames per second), got {fps}")
    idx = np.unique(np.linspace(0, len(states) - 1, min(max_frames, len(states))).round().astype(int))
    frames = core.render(np.asarray(states)[idx])
    with atomic.atomic_path(path) as tmp:
        imageio.mimsave(tmp, list(frames), format="GIF", duration=1.0 / fps, loop=0)


def milestones(n_steps: int, n: int = 6) -> list[int]:
    """Evenly spaced step indices from the first to the last state (at most ``n``)."""
    return sorted(set(np.linspace(0, n_steps, min(n, n_steps + 1)).round().astype(int).tolist()))


def plot_rewards(path: str | Path, records: Sequence[dict[str, Any]], core: Any, states: np.ndarray) -> None:
    """rewards.png: one row per reward term over time (Fig. 3.25), then labelled snapshots."""
    plt = _pyplot()
    names = list(records[0]["terms"])
    steps = [r["step"] for r in records]
    marks = milestones(len(states) - 1)
    n_rows = len(names) + 1
    fig = plt.figure(figsize=(max(8, 1.6 * len(marks)), 2.0 * n_rows + 0.4), constrained_layout=True)
    grid = fig.add_gridspec(n_rows, len(marks))
    for row, name in enumerate(names):
        ax = fig.add_subplot(grid[row, :])
        values = [r["terms"][name] for r in records]
        ax.plot(steps, values, lw=1.5)
        ax.scatter(marks, [values[steps.index(m)] for m in marks if m in steps], color="k", s=12, zorder=3)
        ax.set_ylabel(f"{name}\nreward")
        ax.grid(alpha=0.3)
        if row == len(names) - 1:
            ax.set_xlabel("env step")
    images = core.render(np.asarray(states)[marks])
    for col, (m, img) in enumerate(zip(marks, images)):
        ax = fig.add_subplot(grid[-1, col])
        ax.imshow(img)
        ax.set_xticks([])
        ax.set_yticks([])
        rec = records[steps.index(m)] if m in steps else {}
        label = f"t={m}"
        if rec.get("top_class") is not None:
            label += f"\n{rec['top_class']} ({rec['top_prob']:.2f})"
        ax.set_title(label, fontsize=8)
    _save(fig, path)


def plot_aggregate(path: str | Path, runs: Sequence[Sequence[dict[str, Any]]], top_classes: Sequence[str | None],
                   title: str = "") -> None:
    """aggregate.png over seeds: mean cost (-reward) per term with a +-1 std band, and a histogram of
    the final top classes (Fig. H.1)."""
    plt = _pyplot()
    names = list(runs[0][0]["terms"]) + ["total"]
    has_classes = any(c is not None for c in top_classes)
    n_cols = len(names) + int(has_classes)
    fig, axes = plt.subplots(1, n_cols, figsize=(4 * n_cols, 3.2), constrained_layout=True, squeeze=False)
    length = max(len(r) for r in runs)
    for ax, name in zip(axes[0], names):
        cost = np.full((len(runs), length), np.nan)
        for i, recs in enumerate(runs):
            vals = [-(r["reward"] if name == "total" else r["terms"][name]) for r in recs]
            cost[i, :len(vals)] = vals
            cost[i, len(vals):] = vals[-1]  # a run that stopped early keeps its last cost
        mean, std = cost.mean(axis=0), cost.std(axis=0)
        x = np.arange(length)
        ax.plot(x, mean, lw=1.5)
        ax.fill_between(x, mean - std, mean + std, alpha=0.25)
        ax.set_title(f"{name} cost (mean of {len(runs)} seeds)", fontsize=9)
        ax.set_xlabel("env step")
        ax.grid(alpha=0.3)
    if has_classes:
        ax = axes[0][-1]
        labels, counts = np.unique([str(c) for c in top_classes if c is not None], return_counts=True)
        order = np.argsort(-counts, kind="stable")
        ax.bar([labels[i] for i in order], counts[order])
        ax.set_title("final top classes", fontsize=9)
        ax.set_ylabel("runs")
        ax.tick_params(axis="x", rotation=60, labelsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)


def _save(fig, path: str | Path) -> None:
    plt = _pyplot()
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
