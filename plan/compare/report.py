"""The comparison report: metrics.json, metrics.csv, report.md and plots, all written atomically
(:mod:`flatplay.atomic`) from the metrics document of :func:`plan.compare.run.run_compare`.

Plots follow the thesis figures: entropy trajectories over the random rollouts (Fig. E.1/E.2, Fig.
3.4), false- vs true-positive mean entropy (Fig. 3.15: points above the diagonal discern random
arrangements from creations), class preference on random arrangements (Fig. H.1), accuracy per grid
size (Fig. 3.1) and post hoc reward trajectories (Section 3.4).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from flatplay import atomic

PLOTS = {"trajectories": "entropy_trajectories.png", "fp_tp": "fp_vs_tp.png",
         "preference": "class_preference.png", "resolution": "resolution.png", "posthoc": "posthoc.png"}


# --- table ---------------------------------------------------------------------------------------


def summary_row(m: dict) -> dict[str, Any]:
    """The scalar metrics of one model (one CSV row / table line)."""
    n, fp, tp, pref = m["noise"], m["false_positive"], m["true_positive"], m["class_preference"]
    row = {"model": m["label"], "n_classes": len(m["categories"])}
    for key, d in (("fp_entropy", fp["entropy"]), ("tp_entropy", tp["entropy"]),
                   ("tp_accuracy", tp.get("accuracy")), ("gap", m["gap"]),
                   ("roughness", n["roughness"]), ("flip_rate", n["flip_rate"]),
                   ("lost_step", n["lost_step"])):
        d = d or {"mean": float("nan"), "lo": float("nan"), "hi": float("nan")}
        row[key], row[f"{key}_lo"], row[f"{key}_hi"] = d["mean"], d["lo"], d["hi"]
    row["never_lost"] = n["never_lost"]
    row["preference_entropy"] = pref["entropy"]
    row["largest_share"] = pref["largest_share"]
    row["preferred"] = pref["preferred"]
    for s, d in (m.get("image_sets") or {}).items():
        row[f"{s}_entropy"] = d["entropy"]["mean"]
    return row


def to_csv(doc: dict) -> str:
    """metrics.csv: one row of :func:`summary_row` per model (NaN as an empty cell)."""
    rows = [summary_row(m) for m in doc["models"]]
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv_value(v) for k, v in r.items()})
    return buf.getvalue()


def _csv_value(v):
    return "" if isinstance(v, float) and math.isnan(v) else v


def _ci(d: dict | None, digits: int = 3) -> str:
    if not d or d.get("mean") is None or math.isnan(d["mean"]):
        return "-"
    return f"{d['mean']:.{digits}f} [{d['lo']:.{digits}f}, {d['hi']:.{digits}f}]"


def results_table(doc: dict) -> str:
    """The markdown results table: one line per model, means with bootstrap intervals."""
    head = ["model", "FP entropy", "TP entropy", "TP accuracy", "gap FP-TP", "roughness",
            "flip rate", "class lost at", "never lost", "pref. entropy", "largest share"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in doc["models"]:
        n, pref = m["noise"], m["class_preference"]
        cells = [m["label"], _ci(m["false_positive"]["entropy"]), _ci(m["true_positive"]["entropy"]),
                 _ci(m["true_positive"].get("accuracy")), _ci(m["gap"]), _ci(n["roughness"], 4),
                 _ci(n["flip_rate"]), _ci(n["lost_step"], 1), f"{n['never_lost']:.2f}",
                 f"{pref['entropy']:.3f}", f"{pref['largest_share']:.2f} ({pref['preferred']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def resolution_table(doc: dict) -> str:
    """The markdown table of the resolution study (accuracy / top probability per grid size), or ""."""
    models = [m for m in doc["models"] if m.get("resolution")]
    if not models:
        return ""
    sizes = [r["size"] for r in models[0]["resolution"]]
    lines = ["| model | " + " | ".join(f"{g}x{g} acc / top p" for g in sizes) + " |",
             "|---|" + "---|" * len(sizes)]
    for m in models:
        cells = [f"{r.get('accuracy', {}).get('mean', float('nan')):.2f} / {r['top_prob']['mean']:.2f}"
                 for r in m["resolution"]]
        lines.append(f"| {m['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _judged(verdict: dict | None) -> str:
    """The judge's verdict in a table cell (issue 12: ``recognized as c`` or the closest category)."""
    if not verdict:
        return "-"
    seen = "recognized as" if verdict["recognized"] else "not recognized, closest"
    return f"{seen} {verdict['category']} ({verdict['score']:.3f})"


def _agreed(agreed: bool | None) -> str:
    return "-" if agreed is None else ("yes" if agreed else "no")


def report_markdown(doc: dict, title: str, plots: dict[str, str]) -> str:
    """report.md: what was sampled, the results table, image sets, resolution, post hoc runs, plots."""
    smp = doc["samples"]
    boot = doc["bootstrap"]
    parts = [
        f"# {title}\n",
        f"Environment `{doc['env']['name']}`, seed {doc['seed']}: {smp['n_random_drawn']} random "
        f"arrangements (false positives), {smp['n_true_drawn']} true creations, "
        f"{len(smp['rollout_starts'])} random rollouts of {smp['rollout_steps']} steps. Entropies are "
        f"normalised (H / log C: 1 = uniform). Brackets: {boot['level']:.0%} bootstrap intervals "
        f"({boot['n']} resamples). Higher FP entropy and a larger gap FP - TP are better (Section 3.4.8); "
        "lower roughness and flip rate mean a smoother reward (Section 3.2.1).\n",
        "## Results\n", results_table(doc),
    ]
    sets = sorted({s for m in doc["models"] for s in (m.get("image_sets") or {})})
    if sets:
        parts += ["\n## User image sets\n", "| model | " + " | ".join(sets) + " |",
                  "|---|" + "---|" * len(sets)]
        for m in doc["models"]:
            cells = []
            for s in sets:
                d = m["image_sets"].get(s)
                cells.append("-" if d is None else f"H {_ci(d['entropy'])}" +
                             (f", acc {_ci(d['accuracy'])}" if "accuracy" in d else ""))
            parts.append(f"| {m['label']} | " + " | ".join(cells) + " |")
        parts.append("")
    res = resolution_table(doc)
    if res:
        parts += ["\n## Resolution (Fig. 3.1)\n", res]
    for run in doc.get("posthoc") or []:
        parts += [f"\n## Post hoc scoring of `{run['run']}`\n",
                  "| model | cumulative reward | final top class | judge on the final state | agreed |",
                  "|---|---|---|---|---|"]
        parts += [f"| {r['label']} | {r['cumulative_reward']:.3f} | {r['top_class'][-1]} | {_judged(r.get('judge'))} | "
                  f"{_agreed(r.get('judge_agreed'))} |" for r in run["models"]]
        agreed = [r["judge_agreed"] for r in run["models"] if r.get("judge_agreed") is not None]
        if agreed:
            parts.append(f"\nThe judge (flatplay.judges) recognizes the final top class of {sum(agreed)} of "
                         f"{len(agreed)} models.")
    parts.append("\n## Plots\n")
    parts += [f"![{k}]({v})" for k, v in plots.items()]
    return "\n".join(parts) + "\n"


# --- plots ---------------------------------------------------------------------------------------


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)


def _grid(n: int):
    import matplotlib.pyplot as plt

    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.9 * rows), squeeze=False,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, axes.ravel()


def plot_trajectories(doc: dict, path: Path) -> None:
    """Fig. E.1/E.2: normalised entropy along each random rollout (faint) and the mean (bold)."""
    fig, axes = _grid(len(doc["models"]))
    for ax, m in zip(axes, doc["models"]):
        h = np.asarray(m["noise"]["entropy"])
        for row in h:
            ax.plot(row, lw=0.7, alpha=0.35)
        ax.plot(h.mean(0), color="black", lw=1.6, label="mean")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{m['label']} (roughness {m['noise']['roughness']['mean']:.3f})", fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("entropy H / log C")
    _save(fig, path)


def plot_fp_tp(doc: dict, path: Path) -> None:
    """Fig. 3.15: mean FP entropy against mean TP entropy per model; above the diagonal is better."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.6, 4.4))
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
    markers = "osD^vP*Xph<>"
    colors = plt.get_cmap("tab10").colors
    for k, m in enumerate(doc["models"]):
        tp, fp = m["true_positive"]["entropy"], m["false_positive"]["entropy"]
        ax.errorbar(tp["mean"], fp["mean"], xerr=[[tp["mean"] - tp["lo"]], [tp["hi"] - tp["mean"]]],
                    yerr=[[fp["mean"] - fp["lo"]], [fp["hi"] - fp["mean"]]], fmt=markers[k % len(markers)],
                    color=colors[k % len(colors)], ms=5, capsize=2,
                    label=m["label"])
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("true-positive entropy (creations)")
    ax.set_ylabel("false-positive entropy (random)")
    ax.legend(fontsize=7, loc="lower right")
    _save(fig, path)


def plot_preference(doc: dict, path: Path) -> None:
    """Fig. H.1: how often each class is the top class on random arrangements."""
    fig, axes = _grid(len(doc["models"]))
    for ax, m in zip(axes, doc["models"]):
        counts = m["class_preference"]["counts"]
        ax.bar(range(len(counts)), list(counts.values()), color="tab:blue")
        ax.set_xticks(range(len(counts)), list(counts.keys()), rotation=90 if len(counts) > 12 else 0,
                      fontsize=7)
        ax.set_title(f"{m['label']} (pref. entropy {m['class_preference']['entropy']:.2f})", fontsize=9)
        ax.set_ylabel("top class count")
    _save(fig, path)


def plot_resolution(doc: dict, path: Path) -> None:
    """Fig. 3.1: accuracy and top probability per grid size."""
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.4, 3.2))
    for m in doc["models"]:
        rows = m.get("resolution") or []
        sizes = [r["size"] for r in rows]
        a1.plot(sizes, [r.get("accuracy", {}).get("mean", np.nan) for r in rows], "o-", label=m["label"])
        a2.plot(sizes, [r["top_prob"]["mean"] for r in rows], "o-", label=m["label"])
    a1.set_xlabel("grid size")
    a1.set_ylabel("accuracy")
    a2.set_xlabel("grid size")
    a2.set_ylabel("mean top probability")
    a1.legend(fontsize=7)
    _save(fig, path)


def plot_posthoc(doc: dict, path: Path) -> None:
    """Section 3.4: each model's reward along the same saved runs."""
    runs = doc.get("posthoc") or []
    fig, axes = _grid(len(runs))
    for ax, run in zip(axes, runs):
        for r in run["models"]:
            ax.plot(r["reward"], lw=1.0, label=r["label"])
        ax.set_title(Path(run["run"]).name, fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("semantics reward")
        ax.legend(fontsize=7)
    _save(fig, path)


def write_plots(doc: dict, out: Path) -> dict[str, str]:
    """Draw every plot that has data into ``out``: ``{key: file name}`` (:data:`PLOTS`)."""
    import matplotlib

    matplotlib.use("Agg")
    plots = {"trajectories": plot_trajectories, "fp_tp": plot_fp_tp, "preference": plot_preference}
    if any(m.get("resolution") for m in doc["models"]):
        plots["resolution"] = plot_resolution
    if doc.get("posthoc"):
        plots["posthoc"] = plot_posthoc
    written = {}
    for key, fn in plots.items():
        fn(doc, out / PLOTS[key])
        written[key] = PLOTS[key]
    return written


def write_report(doc: dict, out: str | Path, *, title: str = "Model comparison", plots: bool = True,
                 table_md: str | Path | None = None) -> None:
    """Write metrics.json, metrics.csv, report.md (and the plots) into ``out``; with ``table_md``
    also the results table alone (docs/table_e1.md)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_json(out / "metrics.json", doc)
    atomic.write_text(out / "metrics.csv", to_csv(doc))
    written = write_plots(doc, out) if plots else {}
    atomic.write_text(out / "report.md", report_markdown(doc, title, written))
    if table_md is not None:
        atomic.write_text(table_md, f"# {title}\n\n" + results_table(doc))
