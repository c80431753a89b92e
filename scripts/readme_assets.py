"""Regenerate the README's demo numbers and pictures after a retrain (issue 16): one command.

    bash scripts/readme_assets.sh [--seeds 0-4] [--out runs/readme] [--docs docs] [--no-run]

1. Runs ``flatplay demo --seed S --out OUT/seed_S`` for every seed (its own process, as a user runs
   it; one torch/BLAS thread, so the runs are the same on every machine of a kind) and times each.
2. Judges each run with the independent judge (:func:`flatplay.judges.run.judge_run`, what
   ``flatplay judge`` prints): the judge's category, score and verdict on the final state, and
   whether it recognizes the reward model's top class there (``agreed``).
3. Writes ``DOCS/demo_seeds.png``: the final images side by side, each captioned with the reward
   model's top class and probability and the judge's verdict; ``DOCS/demo_rewards.png``: the first
   seed's ``rewards.png``; ``DOCS/demo_numbers.md``: the table of the numbers the README quotes
   (per seed: class, probability, judge category / score / recognized, agreed, wall seconds).
   It prints the same table.

``--no-run`` redraws from run directories already in ``--out``. Every file goes through
:mod:`flatplay.atomic`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from any folder: the repository's own packages
    sys.path.insert(0, str(ROOT))

from flatplay import atomic  # noqa: E402
from flatplay.errors import FlatplayError  # noqa: E402

THREADS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
TIMES = "wall_seconds.json"  # OUT/seed_S/: how long the demo command took


def run_demo(seed: int, out: Path) -> float:
    """``flatplay demo --seed seed --out out`` in its own process; its wall seconds."""
    env = {**os.environ, **THREADS, "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "flatplay.cli", "demo", "--seed", str(seed), "--out", str(out)],
                          cwd=ROOT, env=env)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise FlatplayError(f"flatplay demo --seed {seed} failed (exit {proc.returncode})")
    atomic.write_json(out / TIMES, {"seed": seed, "wall_seconds": round(seconds, 2), "threads": 1})
    return seconds


def collect(seed: int, run_dir: Path) -> dict:
    """The numbers of one finished demo run: the reward model's and the judge's verdicts, seconds."""
    from flatplay.judges.run import judge_run

    if not (run_dir / "summary.json").is_file():
        raise FlatplayError(f"{run_dir} holds no finished run (no summary.json); run without --no-run")
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    verdict = judge_run(run_dir)
    times = run_dir / TIMES
    wall = json.loads(times.read_text(encoding="utf-8"))["wall_seconds"] if times.is_file() else None
    final = verdict["final"]
    return {"seed": seed, "top_class": verdict["top_class"], "top_prob": verdict["top_prob"],
            "judge": verdict["judge"], "judge_category": final["category"], "judge_score": final["score"],
            "recognized": bool(final["recognized"]), "threshold": verdict["threshold"],
            "agreed": verdict["agreed"], "steps": summary.get("steps"), "wall_seconds": wall,
            "play_seconds": summary.get("seconds"),
            "run": str(run_dir)}


def caption(row: dict) -> str:
    judged = f"judge: '{row['judge_category']}' {row['judge_score']:.2f}"
    verdict = "agrees" if row["agreed"] else ("not recognized" if not row["recognized"] else "disagrees")
    return f"seed {row['seed']}\nmodel: '{row['top_class']}' p={row['top_prob']:.3f}\n{judged}\n({verdict})"


def draw_seeds(path: Path, rows: list[dict], out: Path) -> None:
    """The final images side by side, each captioned with the model's and the judge's verdicts."""
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rows), figsize=(2.3 * len(rows), 3.3), squeeze=False)
    for ax, row in zip(axes[0], rows):
        ax.imshow(imageio.imread(out / f"seed_{row['seed']}" / "final.png"))
        ax.set_xticks([])
        ax.set_yticks([])
        for side in ax.spines.values():
            side.set_color("#2a7" if row["agreed"] else "#c33")
            side.set_linewidth(2.5)
        ax.set_title(caption(row), fontsize=9, loc="center")
    fig.suptitle("flatplay demo: reward model (builtin:digits) vs independent judge", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93))  # room for the title above the captions
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def numbers_table(rows: list[dict]) -> str:
    head = ["| seed | model: top class | p | judge: category | judge score | recognized | agreed | play s | wall s |",
            "|---|---|---|---|---|---|---|---|---|"]
    body = [f"| {r['seed']} | {r['top_class']} | {r['top_prob']:.3f} | {r['judge_category']} | "
            f"{r['judge_score']:.3f} | {'yes' if r['recognized'] else 'no'} | {'yes' if r['agreed'] else 'no'} | "
            f"{_seconds(r['play_seconds'])} | {_seconds(r['wall_seconds'])} |" for r in rows]
    return "\n".join(head + body)


def _seconds(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def numbers_doc(rows: list[dict]) -> str:
    agreed = sum(bool(r["agreed"]) for r in rows)
    plays = [r["play_seconds"] for r in rows if r["play_seconds"] is not None]
    walls = [r["wall_seconds"] for r in rows if r["wall_seconds"] is not None]
    span = f"{min(plays):.0f}-{max(plays):.0f} s of play" if plays else "untimed"
    if walls:
        span += f", {min(walls):.0f}-{max(walls):.0f} s for the whole command"
    from flatplay import short

    warning = [f"**Short mode ({short.ENV_VAR} was set): smoke-test numbers, not the README's.**", ""] \
        if short.enabled() else []
    return "\n".join([
        "# Demo numbers (regenerated by `bash scripts/readme_assets.sh`)", "", *warning,
        f"`flatplay demo --seed S` for seeds {', '.join(str(r['seed']) for r in rows)} "
        f"(configs/plan/demo.yaml, {rows[0]['steps']} steps, one torch thread), judged by the independent "
        f"{rows[0]['judge']} judge (threshold {rows[0]['threshold']:.3f}, docs/recognizability.md). "
        f"Judge and reward model agree on {agreed} of {len(rows)} runs; a run takes {span} "
        f"({os.cpu_count()} CPU cores, {platform.machine()}; times depend on the load). play s: the run's "
        "own time (summary.json seconds); wall s: the whole `flatplay demo` process (imports, judge, "
        "figures).", "",
        numbers_table(rows), "",
        "Pictures: docs/demo_seeds.png (final states, captioned), docs/demo_rewards.png (seed "
        f"{rows[0]['seed']}'s rewards.png).", ""])


def main(argv: list[str] | None = None) -> int:
    from plan.cli import parse_seeds

    parser = argparse.ArgumentParser(prog="scripts/readme_assets.sh", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="0-4", help="demo seeds (0-4 or 1,4,7; default 0-4)")
    parser.add_argument("--out", default="runs/readme", help="run directories OUT/seed_S (default runs/readme)")
    parser.add_argument("--docs", default=str(ROOT / "docs"), help="where the pictures and numbers go (default docs/)")
    parser.add_argument("--no-run", action="store_true", help="redraw from the runs already in --out")
    args = parser.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    out, docs = Path(args.out), Path(args.docs)
    if not args.no_run:
        for seed in seeds:
            seconds = run_demo(seed, out / f"seed_{seed}")
            print(f"readme_assets: seed {seed}: {seconds:.1f} s", flush=True)
    rows = [collect(seed, out / f"seed_{seed}") for seed in seeds]
    docs.mkdir(parents=True, exist_ok=True)
    draw_seeds(docs / "demo_seeds.png", rows, out)
    atomic.write_bytes(docs / "demo_rewards.png", (out / f"seed_{seeds[0]}" / "rewards.png").read_bytes())
    atomic.write_text(docs / "demo_numbers.md", numbers_doc(rows))
    atomic.write_json(out / "readme_numbers.json", rows)
    print(numbers_table(rows))
    print(f"readme_assets: wrote {docs / 'demo_seeds.png'}, {docs / 'demo_rewards.png'}, {docs / 'demo_numbers.md'}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except FlatplayError as e:
        print(f"readme_assets: error: {e}", file=sys.stderr)
        sys.exit(2)
