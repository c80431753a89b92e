#!/usr/bin/env bash
# Regenerate the Table E.1 study end to end (Appendix E, Section 3.4.7), on two data sets side by side:
#   A. scikit-learn's digits (bundled): 12 compact flatnets, lambda (the entropy-regularization strength
#      kappa of (3.2)) in 0, 0.2, ..., 1.0, each with 0 and 10000 uniform-labelled random arrangements
#      (configs/train/flatnet_15.yaml + overrides), EPOCHS (default 6) epochs each -> runs/table_e1/;
#   B. real MNIST (issue 21; ../shared/data/mnist, all 22,699 training images we have): one config per
#      distinct row of Table E.1 with the thesis's own arch (flatnetlite for Flatnet 0 and 1, flatnet for
#      the rest; Flatnet 12 has the settings of Flatnet 6), configs/train/flatnet_mnist_NN.yaml, 2 epochs
#      -> runs/table_e1_mnist/flatnet_mnist_NN/study/; trained are the runs that
#      configs/compare/table_e1_mnist.yaml lists (rows commented out there are not run);
#   then compare each half (configs/compare/table_e1.yaml, configs/compare/table_e1_mnist.yaml) and
#   write docs/table_e1.md with the two side by side.
# Trained checkpoints are kept; a rerun trains only what is missing (FORCE=1 retrains).
# The hand-written section '## What it shows' of docs/table_e1.md is kept across reruns.
# Sized for 2 CPU cores: THREADS (default 1) torch threads per run; JOBS (default 1) MNIST runs at once
# (each logs to runs/table_e1_mnist/NAME.log). Only one half: PART=digits or PART=mnist (PART=page: only
# the page, from the comparisons there are); the page is
# written whenever the MNIST comparison exists (without the digits comparison it keeps its digits
# section from the run before and says so).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
EPOCHS=${EPOCHS:-6}
JOBS=${JOBS:-1}
PART=${PART:-all}
export OMP_NUM_THREADS=${THREADS:-1} MKL_NUM_THREADS=${THREADS:-1}
LAMBDAS="0.0 0.2 0.4 0.6 0.8 1.0"
RANDOM_SIZES="0 10000"

if [[ $PART == all || $PART == digits ]]; then
for r in $RANDOM_SIZES; do
  for l in $LAMBDAS; do
    name="flatnet_l${l}_r${r}"
    ckpt="runs/table_e1/${name}/study/checkpoints/last.ckpt"
    if [[ -f "$ckpt" && -z "${FORCE:-}" ]]; then echo "have $ckpt"; continue; fi
    echo "train $name (lambda $l, random $r, $EPOCHS epochs)"
    rm -rf "runs/table_e1/${name}/study"
    $PY -m train.cli fit --config configs/train/flatnet_15.yaml \
      --model.init_args.arch compact --model.init_args.kappa "$l" --data.init_args.random_size "$r" \
      --trainer.max_epochs "$EPOCHS" --trainer.enable_progress_bar false \
      --trainer.logger.init_args.save_dir runs/table_e1 --trainer.logger.init_args.name "$name" \
      --trainer.logger.init_args.version study
  done
done
$PY -m flatplay.cli compare --config configs/compare/table_e1.yaml --out runs/compare/table_e1
fi

# one MNIST run: its config writes runs/table_e1_mnist/NAME/study/ (the logger section); wall and CPU
# seconds go to runs/table_e1_mnist/NAME/study/time.txt
train_mnist() {
  local name; name=$(basename "$1" .yaml)
  local dir="runs/table_e1_mnist/${name}/study" log="runs/table_e1_mnist/${name}.log"
  rm -rf "$dir"; mkdir -p runs/table_e1_mnist
  echo "train $name ($1)"
  local TIMEFORMAT="%R s wall, %U s user + %S s system" rc=0
  { time "$PY" -m train.cli fit --config "$1" --trainer.enable_progress_bar false >"$log" 2>&1; } \
    2>"runs/table_e1_mnist/${name}.time" || rc=$?
  if (( rc )); then echo "FAILED $name; the end of $log:"; tail -20 "$log"; return 1; fi
  mv "runs/table_e1_mnist/${name}.time" "$dir/time.txt"
  echo "trained $name: $(cat "$dir/time.txt")"
}
export -f train_mnist
export PY

if [[ $PART == all || $PART == mnist ]]; then
# the runs that configs/compare/table_e1_mnist.yaml compares, in its order (each spec
# runs/table_e1_mnist/NAME/study/checkpoints/last.ckpt is trained by configs/train/NAME.yaml)
pending=()
for name in $(grep -v '^ *#' configs/compare/table_e1_mnist.yaml | grep -o 'runs/table_e1_mnist/flatnet_mnist_[0-9]*/study' | cut -d/ -f3); do
  cfg="configs/train/${name}.yaml"
  ckpt="runs/table_e1_mnist/${name}/study/checkpoints/last.ckpt"
  if [[ -f "$ckpt" && -z "${FORCE:-}" ]]; then echo "have $ckpt"; continue; fi
  pending+=("$cfg")
done
if (( ${#pending[@]} )); then
  printf '%s\n' "${pending[@]}" | xargs -P "$JOBS" -I{} bash -c 'train_mnist "$1"' _ {}
fi
$PY -m flatplay.cli compare --config configs/compare/table_e1_mnist.yaml --out runs/compare/table_e1_mnist
fi

if [[ ! -f runs/compare/table_e1_mnist/metrics.json ]]; then
  echo "docs/table_e1.md not written: it needs runs/compare/table_e1_mnist (run with PART=all or PART=mnist)"; exit 0
fi
# without runs/compare/table_e1 (PART=mnist before the digits half was ever run here) the page keeps its
# scikit-learn digits section from the run before, says so, and reads that section's table for the
# side-by-side view
$PY - <<'PY'
"""docs/table_e1.md: both halves side by side, then each half's results table, resolution table and the
effect of each factor, from runs/compare/table_e1 (scikit-learn's digits) and runs/compare/table_e1_mnist."""
import csv, json, re, shutil
from pathlib import Path
import numpy as np
import yaml
from flatplay import atomic
from plan.compare import report

DIGITS, MNIST = Path("runs/compare/table_e1"), Path("runs/compare/table_e1_mnist")
PAGE = Path("docs/table_e1.md")
old = PAGE.read_text() if PAGE.exists() else ""
mnist = json.load(open(MNIST / "metrics.json"))
digits = json.load(open(DIGITS / "metrics.json")) if (DIGITS / "metrics.json").exists() else None
KEYS = {"FP entropy": lambda m: m["false_positive"]["entropy"]["mean"],
        "TP entropy": lambda m: m["true_positive"]["entropy"]["mean"],
        "TP accuracy": lambda m: m["true_positive"]["accuracy"]["mean"],
        "gap FP-TP": lambda m: m["gap"]["mean"],
        "roughness": lambda m: m["noise"]["roughness"]["mean"],
        "flip rate": lambda m: m["noise"]["flip_rate"]["mean"],
        "pref. entropy": lambda m: m["class_preference"]["entropy"]}
D_HEAD = "## scikit-learn's digits (compact flatnet, 6 epochs)\n"
M_HEAD = "## MNIST (Table E.1 rows: flatnet / flatnetlite, 2 epochs)\n"
KEPT = ("(Not regenerated by the last run of scripts/table_e1_study.sh: runs/compare/table_e1 was missing "
        "there, so this section, its pictures and the digits columns above are those of the run before.)\n\n")


def lam_r(label):
    lam, r = re.search(r"lambda ([\d.]+), R (\d+)", label).groups()
    return float(lam), int(r)


def kept_digits_section(text):
    """The scikit-learn digits section of the page as it was (this layout or the one before issue 21)."""
    if D_HEAD in text:
        body = text[text.index(D_HEAD) + len(D_HEAD):text.index(M_HEAD) if M_HEAD in text else None]
    elif "## Results" in text:
        end = text.index("## What it shows") if "## What it shows" in text else None
        body = "\n" + text[text.index("## Results"):end].replace("\n## ", "\n### ").replace("## Results", "### Results")
    else:
        return "\nNo results yet: run scripts/table_e1_study.sh with PART=all.\n\n"
    return "\n" + KEPT + body.lstrip("\n").replace(KEPT, "")


def models_from_table(section):
    """Pseudo model docs (means only) from a results table in markdown (plan.compare.report.results_table)."""
    out = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 7 or not re.match(r"lambda [\d.]+, R \d+", cells[0]):
            continue
        v = [float(c.split()[0]) for c in cells[1:7]]
        pref = float(cells[9]) if len(cells) > 9 else float("nan")
        out.append({"label": cells[0], "false_positive": {"entropy": {"mean": v[0]}},
                    "true_positive": {"entropy": {"mean": v[1]}, "accuracy": {"mean": v[2]}}, "gap": {"mean": v[3]},
                    "noise": {"roughness": {"mean": v[4]}, "flip_rate": {"mean": v[5]}},
                    "class_preference": {"entropy": pref}})
    return out


SPECS = {e["label"]: e["spec"] for e in yaml.safe_load(open("configs/compare/table_e1_mnist.yaml"))["models"]}


def mnist_run(m):
    """The train config and run folder of an MNIST model (its spec in the compare config names them)."""
    name = Path(SPECS[m["label"]]).parts[-4]
    return name, yaml.safe_load(open(f"configs/train/{name}.yaml")), Path("runs/table_e1_mnist") / name / "study"


def corr(pairs):
    if len(pairs) < 3:
        return "-"
    x, y = np.array(pairs, dtype=float).T
    return f"{np.corrcoef(x, y)[0, 1]:+.2f}" if np.std(y) > 0 and np.std(x) > 0 else "-"


def effects(rows, extra=()):
    """rows: (lambda, R, model doc); corr. with lambda at R 0 and R 10000 (3 or more lambdas), mean
    R 10000 - R 0 over the lambdas both have, and ``extra`` columns (title, function of a key function)."""
    head = "| metric | corr. with lambda (R 0) | corr. with lambda (R 10000) | mean R 10000 - R 0 |" \
        + "".join(f" {t} |" for t, _ in extra)
    lines = [head, "|---|---|---|---|" + "---|" * len(extra)]
    for k, f in KEYS.items():
        cells = [corr([(lam, f(m)) for lam, rr, m in rows if rr == r]) for r in (0, 10000)]
        pairs = {(lam, rr): f(m) for lam, rr, m in rows}
        both = [lam for lam, rr, _ in rows if rr == 0 and (lam, 10000) in pairs]
        diff = f"{np.mean([pairs[(lam, 10000)] - pairs[(lam, 0)] for lam in both]):+.3f}" if both else "-"
        lines.append(f"| {k} | {cells[0]} | {cells[1]} | {diff} |" + "".join(f" {g(f)} |" for _, g in extra))
    return "\n".join(lines) + "\n"


def cell(m, k):
    return "-" if m is None else f"{KEYS[k](m):.{4 if k == 'roughness' else 3}f}"


# --- the scikit-learn digits half -------------------------------------------------------------------
if digits is not None:
    d_models = digits["models"]
    d_section = f"""
![FP vs TP entropy, digits (Fig. 3.15)](table_e1_fp_tp.png)
![Entropy along random rollouts, digits (Fig. E.1/E.2)](table_e1_trajectories.png)

{report.results_table(digits)}
Resolution (Fig. 3.1): accuracy / mean top probability per grid size

{report.resolution_table(digits)}
Effect of each factor

{effects([(*lam_r(m["label"]), m) for m in digits["models"]])}
"""
else:
    d_section = kept_digits_section(old)
    d_models = models_from_table(d_section)
d_rows = [(*lam_r(m["label"]), m) for m in d_models]
d_by = {(lam, r): m for lam, r, m in d_rows}

# --- the MNIST half: arch, epochs, times and the validation metrics of every run ----------------------
m_rows = []
train_lines = ["| model | arch | lambda | R | epochs | train wall / CPU s | t10k accuracy | t10k TP entropy | FP entropy (1000 random) |",
               "|---|---|---|---|---|---|---|---|---|"]
for m in mnist["models"]:
    lam, r = lam_r(m["label"])
    name, cfg, run = mnist_run(m)
    arch = cfg["model"]["init_args"]["arch"]
    m_rows.append((lam, r, arch, m))
    t = (run / "time.txt").read_text().split() if (run / "time.txt").exists() else []
    times = f"{float(t[0]):.0f} / {float(t[3]) + float(t[7]):.0f}" if len(t) >= 8 else "-"
    val = {}
    if (run / "metrics.csv").exists():
        for row in csv.DictReader(open(run / "metrics.csv")):
            val.update({k: v for k, v in row.items() if k.startswith("val/") and v})
    fmt = lambda k: f"{float(val[k]):.3f}" if k in val else "-"
    train_lines.append(f"| {m['label']} | {arch} | {lam} | {r} | {cfg['trainer']['max_epochs']} | {times} | "
                       f"{fmt('val/tp_acc')} | {fmt('val/tp_entropy')} | {fmt('val/fp_entropy')} |")

# --- side by side: one line per (lambda, R) of either half --------------------------------------------
cols = ["FP entropy", "TP entropy", "TP accuracy", "roughness", "flip rate"]
side = ["| lambda | R | digits: " + " | digits: ".join(cols) + " | MNIST model | MNIST: " + " | MNIST: ".join(cols) + " |",
        "|---|---|" + "---|" * (2 * len(cols) + 1)]
for lam, r in sorted(set(d_by) | {(lam, r) for lam, r, _, _ in m_rows}, key=lambda x: (x[1], x[0])):
    dm = d_by.get((lam, r))
    for arch, mm in [(a, m) for l2, r2, a, m in m_rows if (l2, r2) == (lam, r)] or [(None, None)]:
        name = "-" if mm is None else f"{mm['label'].split(':')[0]} ({arch})"
        side.append(f"| {lam} | {r} | " + " | ".join(cell(dm, k) for k in cols) + f" | {name} | "
                    + " | ".join(cell(mm, k) for k in cols) + " |")

flat = [(lam, r, m) for lam, r, a, m in m_rows if a == "flatnet"]
lite = {lam: m for lam, r, a, m in m_rows if a == "flatnetlite" and r == 0}
flat0 = {lam: m for lam, r, m in flat if r == 0}
big = {lam: m for lam, r, m in flat if r > 10000}
r_big = max([r for _, r, _ in flat if r > 10000] or [22699])


def mean_diff(a, b):
    return lambda f: (f"{np.mean([f(a[lam]) - f(b[lam]) for lam in a if lam in b]):+.3f}"
                      if any(lam in b for lam in a) else "-")


def step_02(f):
    """lambda 0.2 - lambda 0 at R 0, averaged over the archs that have both (Flatnet 1 - 0, 2 - 15)."""
    by = {}
    for lam, r, a, m in m_rows:
        if r == 0:
            by.setdefault(a, {})[lam] = m
    d = [f(v[0.2]) - f(v[0.0]) for v in by.values() if 0.0 in v and 0.2 in v]
    return f"{np.mean(d):+.3f}" if d else "-"


m_extra = [("lambda 0.2 - 0 (R 0, same arch)", step_02), (f"R {r_big} - R 0 (same lambda)", mean_diff(big, flat0)),
           ("flatnetlite - flatnet (same lambda, R 0)", mean_diff(lite, flat0))]


# --- the figure of both halves (Fig. 3.15; the Fig. E.1 / E.2 models) ---------------------------------
def side_figure(path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    halves = [("scikit-learn digits, compact", [(l, r, "compact", m) for l, r, m in d_rows]),
              ("MNIST, flatnet / flatnetlite", m_rows)]
    fig, axes = plt.subplots(2, 3, figsize=(13.5, 8.2), layout="constrained")
    for row, (title, rows) in enumerate(halves):
        ax = axes[row, 0]
        ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
        for lam, r, arch, m in rows:
            ax.scatter(KEYS["TP entropy"](m), KEYS["FP entropy"](m), marker={0: "o", 10000: "s"}.get(r, "D"),
                       c=[plt.get_cmap("viridis")(lam)], s=40,
                       edgecolors="red" if arch == "flatnetlite" else "black", linewidths=0.9)
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("TP entropy (held-out digits)")
        ax.set_ylabel("FP entropy (random arrangements)")
        ax.set_title(f"{title} (Fig. 3.15)\no R 0, s R 10000, D R {r_big}; colour lambda 0 (purple) - 1 (yellow); "
                     "red edge flatnetlite", fontsize=8)
        for col, lam0 in enumerate((0.0, 0.4), 1):
            ax = axes[row, col]
            with_rollouts = [(l, a, m) for l, r, a, m in rows if r == 0 and "entropy" in m["noise"]]
            pick = [(a, m) for l, a, m in with_rollouts if l == lam0]
            if not pick and col == 2 and with_rollouts:  # no lambda 0.4 here: the most regularized R 0 model
                top = max(l for l, _, _ in with_rollouts if l > 0) if any(l > 0 for l, _, _ in with_rollouts) else None
                pick = [(a, m) for l, a, m in with_rollouts if l == top]
            pick = [m for a, m in sorted(pick, key=lambda am: am[0] == "flatnetlite")]  # the thesis's flatnet first
            if not pick:
                ax.text(0.5, 0.5, f"{title}:\nno lambda {lam0}, R 0 model with rollouts here\n(see this half's own pictures)", ha="center",
                        va="center", fontsize=8)
                ax.axis("off")
                continue
            m = pick[0]
            h = np.asarray(m["noise"]["entropy"])
            for line in h:
                ax.plot(line, lw=0.7, alpha=0.35)
            ax.plot(h.mean(0), color="black", lw=1.6)
            ax.set_ylim(0, 1.02)
            ax.set_title(f"{title}: {m['label']}\nentropy along random rollouts (roughness "
                         f"{m['noise']['roughness']['mean']:.4f})", fontsize=8)
            ax.set_xlabel("random rollout step")
            ax.set_ylabel("entropy H / log 10")
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)


side_figure(Path("docs/table_e1_side_by_side.png"))
copies = [(MNIST, "table_e1_mnist")] + ([(DIGITS, "table_e1")] if digits is not None else [])
for src_dir, prefix in copies:
    for src, dst in (("fp_vs_tp.png", "fp_tp.png"), ("entropy_trajectories.png", "trajectories.png")):
        shutil.copyfile(src_dir / src, Path("docs") / f"{prefix}_{dst}")


def samples(s):
    return (f"{s['n_random_drawn']} random arrangements (false positives), {s['n_true_drawn']} held-out registered "
            f"digits (true positives), {len(s['rollout_starts'])} random rollouts of {s['rollout_steps']} steps")


d_samples = samples(digits["samples"]) if digits is not None else "as in its section below"
text = f"""# Table E.1 study: entropy regularization and random data, on scikit-learn's digits and on MNIST

Regenerate everything on this page with `bash scripts/table_e1_study.sh` (it trains what is missing,
then runs `flatplay compare --config configs/compare/table_e1.yaml --out runs/compare/table_e1` and
`flatplay compare --config configs/compare/table_e1_mnist.yaml --out runs/compare/table_e1_mnist`).

- **scikit-learn's digits** (bundled, 1,797 images): 12 compact flatnets, lambda 0 ... 1.0 by 0.2, each
  with R 0 and 10000 uniform-labelled random arrangements, 6 epochs (`configs/train/flatnet_15.yaml`
  with overrides). Held out: the 20 % validation split (`split_indices`, seed 0) that training
  leaves out. Samples: {d_samples}.
- **MNIST** (issue 21; `mnist:../shared/data/mnist`, all 22,699 training images we have): the rows of
  Table E.1 that `configs/compare/table_e1_mnist.yaml` lists, each with the thesis's own arch
  (flatnetlite for Flatnet 0 and 1, flatnet for the rest), Adam lr 0.001, batch 128, 2 epochs, one
  config per row (`configs/train/flatnet_mnist_*.yaml`, all 14 distinct rows; R 22699 stands for the
  table's 60000, "all training images"; Flatnet 12 has the settings of Flatnet 6). Held out: the MNIST
  test set (t10k), never trained on; compare draws its true positives from the 2,000 t10k images that
  `split_indices(10000, 0.2, seed 0)` holds out, the training table's validation columns use all 10,000.
  Samples: {samples(mnist["samples"])}.

Both on the default ShapeGridWorld (28 x 28 grid, 8 px circles, inverted, 20 pixels); rollouts move one
pixel one cell per step. Entropies are normalised (1 = uniform over the 10 digits); brackets are 95 %
bootstrap intervals. Full reports with all plots: `runs/compare/table_e1/report.md`,
`runs/compare/table_e1_mnist/report.md`.

## Side by side

![FP vs TP entropy (Fig. 3.15) and entropy along random rollouts (Fig. E.1 / E.2) on both data sets](table_e1_side_by_side.png)

{chr(10).join(side)}

{D_HEAD}{d_section.rstrip()}

{M_HEAD}
![FP vs TP entropy, MNIST (Fig. 3.15)](table_e1_mnist_fp_tp.png)
![Entropy along random rollouts, MNIST (Fig. E.1/E.2)](table_e1_mnist_trajectories.png)

Training (wall and CPU seconds of `flatplay train`, one torch thread (`THREADS=1`), beside other jobs on the same machine (the machine and the totals: the last section);
validation after the last epoch on all 10,000 t10k images and on 1,000 random arrangements):

{chr(10).join(train_lines)}

{report.results_table(mnist)}
Resolution (Fig. 3.1): accuracy / mean top probability per grid size

{report.resolution_table(mnist)}
Effect of each factor (flatnet rows; a correlation needs 3 or more lambdas; the last three columns
compare single rows: Table E.1's pairs)

{effects(flat, m_extra)}"""
notes = old[old.find("## What it shows"):] if "## What it shows" in old else ""  # hand-written, kept
atomic.write_text(PAGE, text + ("\n" + notes if notes else ""))
print("wrote docs/table_e1.md")
PY
