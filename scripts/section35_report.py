"""docs/section35.md from the Section 3.4/3.5 sweeps (issue 22; run by scripts/section35_study.sh).

    python scripts/section35_report.py [--sweeps runs/sweep] [--noise runs/compare/section35_noise]
                                       [--doc docs/section35.md]

Every finished run of the five sweeps is judged (plan.sweep.judged: agreement, fooled, judge score,
cumulative reward, final RaIR, compactness / stray cells); the page gets the "what the thesis found /
what we find" table, one section per study with its table, heatmaps or bars, mean reward trajectories
and a montage captioned with the judge's verdict (PNGs next to the page as section35_*.png), the
reward noise of configs/compare/section35_noise.yaml, and the wall time of each sweep. The
hand-written section '## What it shows' of an existing page is kept.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flatplay import atomic  # noqa: E402
from flatplay.errors import FlatplayError  # noqa: E402
from plan.compare.statistics import Bootstrap  # noqa: E402
from plan.sweep import judged as J  # noqa: E402
from plan.sweep.cli import parse  # noqa: E402

STUDIES = {  # sweep name -> (section title, thesis section)
    "section35_regularization": ("Regularization strengths alpha_l x beta_i (Tangram)", "3.5.1, Figs. 3.22-3.24"),
    "section35_temperature": ("Temperature tau (Tangram)", "3.4.3, Fig. 3.8"),
    "section35_categories": ("The number of categories and redundant labels (Tangram)", "3.4.2, Fig. 3.7; Chapter 4"),
    "section35_rair_tangram": ("RaIR weight lambda on Tangram", "3.5.2, Figs. 3.25-3.27"),
    "section35_rair_shapegrid": ("RaIR weight lambda on ShapeGridWorld", "3.5.2, Figs. 3.28-3.29"),
}
PANELS = [("cumulative_reward", "mean cumulative reward"), ("agreement", "agreement rate"),
          ("judge_score", "mean judge score"), ("fooled", "fooled rate")]
KEPT = "## What it shows"


def load(sweeps: Path) -> dict[str, tuple]:
    """name -> (config, judged entries) for every sweep with finished runs."""
    out = {}
    for name in STUDIES:
        cfg, _ = parse(["--config", str(ROOT / "configs" / "sweep" / f"{name}.yaml")])
        if not (sweeps / name).is_dir():
            continue
        entries = J.judged_entries(cfg, sweeps / name, Bootstrap(n=cfg.bootstrap.n, level=cfg.bootstrap.level,
                                                                   seed=cfg.bootstrap.seed))
        if entries:
            out[name] = (cfg, entries)
    return out


def setting_text(e: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in e["labels"].items())


def rate(e: dict) -> str:
    return f"{e['n_agreed']}/{e['n']} agreed, {e['n_fooled']} fooled, judge {J.value(e, 'judge_score'):.3f}"


def find(entries: list[dict], **labels: str) -> dict | None:
    return next((e for e in entries if all(e["labels"].get(k) == v for k, v in labels.items())), None)


def findings(studies: dict[str, tuple], noise: dict[str, dict]) -> list[str]:
    """The table at the top: the thesis's claim and what the sweeps measured, in numbers."""
    seeds = sorted({e["n"] for _, entries in studies.values() for e in entries})
    per = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    rows = [f"| study | the thesis found | we find ({per} seeds per setting; judged) |", "|---|---|---|"]

    def best_line(entries):
        by_reward, by_agree, by_judge = (J.best(entries, k) for k in ("cumulative_reward", "agreement", "judge_score"))
        agreed = (f"most agreed: {setting_text(by_agree)} ({rate(by_agree)})" if by_agree["n_agreed"] else
                  "no setting agreed in any run")
        return (f"highest cumulative reward: {setting_text(by_reward)} ({J.value(by_reward, 'cumulative_reward'):.1f}; "
                f"{rate(by_reward)}); {agreed}; highest judge score: {setting_text(by_judge)} ({rate(by_judge)})")

    if "section35_regularization" in studies:
        e = studies["section35_regularization"][1]
        ref = find(e, alpha_l="0.3", beta_i="0.3")
        tail = f"; (0.3, 0.3): {rate(ref)}, cumulative reward {J.value(ref, 'cumulative_reward'):.1f}" if ref else ""
        rows.append("| regularization strengths (3.5.1) | (alpha_l, beta_i) = (0.3, 0.3) best by mean cumulative "
                    "reward; beta_i 0.5 flattens the cost trajectories | " + best_line(e) + tail + " |")
    if "section35_temperature" in studies:
        e = studies["section35_temperature"][1]
        extra = ""
        if noise:
            taus = sorted((v["tau"], k) for k, v in noise.items() if "tau" in v)
            if taus:
                lo, hi = taus[0][1], taus[-1][1]
                extra = (f"; noise along random rollouts: roughness {noise[lo]['roughness']:.3f} at {lo} vs "
                         f"{noise[hi]['roughness']:.3f} at {hi}, FP entropy {noise[lo]['fp']:.3f} vs {noise[hi]['fp']:.3f}")
        rows.append("| temperature (3.4.3) | 0.01-0.02 best; lower is noisier, higher flattens the landscape | "
                    + best_line(e) + extra + " |")
    if "section35_categories" in studies:
        e = studies["section35_categories"][1]
        rows.append("| number of categories, redundant labels (3.4.2, Ch. 4) | a moderate number (10-20) best: too few "
                    "give class preference on random images, too many more distractions | " + best_line(e) + " |")
    for name, env in (("section35_rair_tangram", "Tangram"), ("section35_rair_shapegrid", "ShapeGridWorld")):
        if name not in studies:
            continue
        e = studies[name][1]
        look = "compactness" if env == "Tangram" else "stray"
        word = "compactness (hull / piece area)" if look == "compactness" else "stray cells"
        parts = [f"lambda {x['labels']['lambda']}: {rate(x)}, {word} {J.value(x, look):.2f}, cumulative reward "
                 f"{J.value(x, 'cumulative_reward'):.1f}" for x in e]
        claim = ("RaIR coalesces the arrangement: more recognizable creations, slightly lower cumulative reward; "
                 "lambda matters less than RaIR's presence" if env == "Tangram" else
                 "neater, with fewer random pixels, but no more expressive; effect marginal")
        rows.append(f"| RaIR on {env} (3.5.2) | {claim} | " + "; ".join(parts) + " |")
    return rows


def noise_table(path: Path) -> tuple[list[str], dict[str, dict]]:
    file = path / "metrics.json"
    if not file.exists():
        return ["(no comparison found at " + str(path) + ")"], {}
    doc = json.loads(file.read_text())
    lines = ["| setting | FP entropy (random) | TP entropy (library figures) | TP accuracy | roughness | flip rate |",
             "|---|---|---|---|---|---|"]
    values = {}

    def ci(d, digits=3):
        return f"{d['mean']:.{digits}f} [{d['lo']:.{digits}f}, {d['hi']:.{digits}f}]"

    for m in doc["models"]:
        lines.append(f"| {m['label']} | {ci(m['false_positive']['entropy'])} | {ci(m['true_positive']['entropy'])} | "
                     f"{ci(m['true_positive']['accuracy'], 2)} | {ci(m['noise']['roughness'])} | {ci(m['noise']['flip_rate'])} |")
        v = {"fp": m["false_positive"]["entropy"]["mean"], "roughness": m["noise"]["roughness"]["mean"]}
        if m["label"].startswith("tau "):
            v["tau"] = float(m["label"].split()[1])
        values[m["label"]] = v
    s = doc["samples"]
    lines.append(f"\n{s['n_random']} random arrangements, {s['n_true']} library figures, {s['n_rollouts']} random "
                 f"rollouts of {s['rollout_steps']} steps (one piece moved per step) from the figures; brackets: 95% "
                 "bootstrap intervals.")
    return lines, values


def timing(sweeps: Path) -> list[str]:
    file = sweeps / "section35_timing.jsonl"
    lines = ["| sweep | runs played | wall time | runs per second | workers | machine | finished |",
             "|---|---|---|---|---|---|---|"]
    if not file.exists():
        return lines + ["| (no timing recorded) | | | | | | |"]
    latest = {}
    for line in file.read_text().splitlines():
        rec = json.loads(line)
        if rec["played"] > 0:  # a rerun that played nothing keeps the time of the run that did
            latest.setdefault(rec["study"], []).append(rec)
    for name in STUDIES:
        for rec in latest.get(name, []):
            rps = rec["played"] / rec["seconds"] if rec["seconds"] else math.nan
            lines.append(f"| {name} | {rec['played']} | {rec['seconds'] / 60:.1f} min | {rps:.3f} | "
                         f"{rec['workers']} {rec['executor']} | {rec.get('cpu', '-')} | {rec['at']} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sweeps", default="runs/sweep", help="folder holding the five sweep directories")
    ap.add_argument("--noise", default="runs/compare/section35_noise", help="the flatplay compare output")
    ap.add_argument("--doc", default="docs/section35.md", help="the page to write (PNGs go next to it)")
    args = ap.parse_args(argv)
    sweeps, doc = Path(args.sweeps), Path(args.doc)
    try:
        studies = load(sweeps)
    except FlatplayError as e:
        print(f"section35_report: error: {e}", file=sys.stderr)
        return 2
    if not studies:
        print(f"section35_report: error: no finished sweep runs under {sweeps}", file=sys.stderr)
        return 2
    kept = ""
    if doc.exists() and KEPT in doc.read_text():
        kept = doc.read_text().split(KEPT, 1)[1].split("\n## ", 1)[0]
    noise_lines, noise = noise_table(Path(args.noise))
    stem = doc.with_suffix("")
    text = ["# The thesis's reward studies as judged sweeps (Sections 3.4.2, 3.4.3, 3.5.1, 3.5.2)", "",
            "Regenerated by `bash scripts/section35_study.sh` (sweep configs `configs/sweep/section35_*.yaml`, "
            f"run directories in `{sweeps}/`, the noise comparison `configs/compare/section35_noise.yaml`). The "
            "same sweeps run unchanged on a Ray cluster: `EXECUTOR=ray ADDRESS=auto bash scripts/section35_study.sh`. "
            "A rerun (or a run after an interruption) plays only the runs that are missing.", "",
            "```bash", "bash scripts/section35_study.sh   # the five sweeps, the noise comparison and this page", "```", "",
            "Reward models: the shipped `builtin:tangram` (Tangram) and `builtin:digits` (ShapeGridWorld, the "
            "MNIST model). Neither is final: the Tangram-figures issue (20) and the MNIST issue (21) are still "
            "open, so these are the current builtins, and the studies should be rerun on whatever those issues ship. "
            "Every setting is the shipped demo's planner and steps (`configs/plan/demo_tangram.yaml`: horizon 8, 64 "
            "trajectories, 100 steps; `configs/plan/demo.yaml`: 120 steps) with one reward setting changed, 10 seeds. "
            "Every final creation is judged by the env's independent judge (`flatplay judge`): **agreed** = the judge "
            "recognizes the reward model's top class; **fooled** = top probability >= 0.9 and not agreed; the judge "
            "score is the score of the judge's best category. **Cumulative reward** is the thesis's Fig. 3.22 "
            "measure: the sum over the 100 (120) steps of the reward the run was planned for (with RaIR, semantics + "
            "lambda RaIR). Brackets: 95% percentile bootstrap intervals over the seeds.", "",
            "## What the thesis found / what we find", "", *findings(studies, noise), "",
            KEPT + (kept if kept else "\n\n(to be written from the tables below)\n"), ""]
    for name, (title, where) in STUDIES.items():
        if name not in studies:
            continue
        cfg, entries = studies[name]
        axes = [a.label for a in cfg.axes]
        text += [f"## {title} (Section {where})", "", f"`configs/sweep/{name}.yaml`, {sum(e['n'] for e in entries)} runs.", "",
                 J.entries_markdown(entries, axes)]
        tag = name.replace("section35_", "")
        if len(axes) == 2:
            J.heatmap(entries, axes[0], axes[1], PANELS, f"{stem}_{tag}.png", cfg.title)
        else:
            extra = [("compactness", "compactness (hull / piece area)")] if "compactness" in J.columns(entries) else []
            extra += [("stray", "stray cells")] if "stray" in J.columns(entries) else []
            J.bars(entries, axes[0], PANELS + extra, f"{stem}_{tag}.png", cfg.title)
        J.trajectories(entries, f"{stem}_{tag}_steps.png", cfg.title + ": mean over seeds per step")
        J.montage(entries, f"{stem}_{tag}_montage.png", cfg.title)
        text += [f"![{title}]({stem.name}_{tag}.png)", "",
                 "Mean semantics entropy reward per step (the thesis plots the cost, its negative):", "",
                 f"![trajectories]({stem.name}_{tag}_steps.png)", "",
                 "Final creations, captioned with the reward model's class and the judge's verdict:", "",
                 f"![montage]({stem.name}_{tag}_montage.png)", ""]
        if name == "section35_temperature" or name == "section35_categories":
            text += ["Reward noise of the same settings along random rollouts and on random arrangements "
                     "(`flatplay compare --config configs/compare/section35_noise.yaml`) is in the section below.", ""]
    text += ["## Reward noise by temperature and category set (Sections 3.2.1, 3.4.2, 3.4.3)", "", *noise_lines, "",
             "## Wall time on this machine", "",
             "Each sweep's wall time as `scripts/section35_study.sh` measured it (local workers, one torch thread "
             "each, under nice 10; a sweep that had nothing left to play is not listed):", "", *timing(sweeps), ""]
    atomic.write_text(doc, "\n".join(text))
    print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
