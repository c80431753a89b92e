"""The Python parts of scripts/make_builtin.sh and scripts/make_tangram.sh (scripts/builtin_lib.sh).

    python scripts/builtin_compare.py held-out < validate.log   # one line of held-out numbers
    python scripts/builtin_compare.py diff NEW SHIPPED           # how a rebuild differs from the shipped file
    python scripts/builtin_compare.py check NAME NEW SHIPPED     # is the rebuild what builds.json promises?
    python scripts/builtin_compare.py record NAME FILE           # write this machine into builds.json

``held-out`` reads the output of ``flatplay train validate`` and prints accuracy, TP entropy, FP
entropy and, where validation reports it, the FP mean top probability (or the whole output where
the numbers are missing). ``diff`` compares two exported models on a fixed image set chosen by the
shipped model's render env, rendered with its own env parameters:

* shapegrid: 1000 random arrangements and every labelled image of the training source registered to
  the model's grid; probabilities are the softmax of the logits (temperature 1);
* tangram: 500 random arrangements and the figures of the library; probabilities are those of the
  semantics reward with the model's defaults (tau 0.01).

What a rebuild promises (issue 23) is written in ``flatplay/scorers/builtin/builds.json``: for each
shipped model its SHA-256 and the build it came from (the CPU as /proc/cpuinfo names it, the library
versions, the pinned math settings of scripts/builtin_lib.sh). ``check`` compares a rebuild with the
shipped file:

* byte-identical: passes (``identical``);
* different on the recorded CPU with the recorded versions: fails, since there the rebuild is
  promised byte for byte;
* different on another CPU (or other library versions): passes when the outputs agree within the
  measured bounds of ``builds.json`` ("cross_cpu_bounds": top-class agreement on the labelled images,
  mean |p_new - p_shipped| on the labelled images and on random arrangements), fails otherwise.

Training is chaotic: one different rounding in the first step grows into different weights, so
bit identity across CPUs holds only where every instruction-set dispatch is pinned (builtin_lib.sh
pins ATen, oneDNN, MKL, NumPy and OpenCV to AVX2 code paths) and the libraries make the same choices
on both CPUs; where they do not (cache-size blocking, a vendor branch in MKL), the bound is what the
check can honestly promise.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILDS = ROOT / "flatplay" / "scorers" / "builtin" / "builds.json"
# the environment variables of scripts/builtin_lib.sh that pin the CPU's math (recorded per build)
MATH_PINS = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS",
             "NPY_DISABLE_CPU_FEATURES", "OPENCV_CPU_DISABLE", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
             "OPENBLAS_NUM_THREADS", "PYTHONHASHSEED")
CPU_KEYS = ("vendor_id", "cpu family", "model", "model name")
VERSIONED = ("torch", "numpy", "lightning", "open_clip", "cv2", "safetensors")

# (metric, label, required): the numbers of `flatplay train validate` on the held-out split
HELD_OUT = [("val/tp_acc", "accuracy", True), ("val/tp_entropy", "TP entropy", True),
            ("val/fp_entropy", "FP entropy", True), ("val/fp_top_prob", "FP top prob", False)]


def held_out(text: str) -> str:
    found = dict(re.findall(r"(val/\w+)\s+[│|]?\s*([-0-9.eE]+)", text))
    if not all(k in found for k, _, required in HELD_OUT if required):
        return text
    return "  held-out: " + ", ".join(f"{label} {float(found[k]):.3f}" for k, label, _ in HELD_OUT
                                      if k in found) + "\n"


def _softmax(scorer, images):
    import numpy as np

    z = scorer.logits(images).astype(np.float64)
    z -= z.max(1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(1, keepdims=True)


def _shapegrid_sets(core, meta):
    """1000 random arrangements + the training source's images; softmax probabilities, with the mean."""
    import numpy as np

    sets = {"random arrangements": core.render(core.reset(np.random.default_rng(0), 1000))}
    source = (meta.get("train_config") or {}).get("data", {}).get("source")
    if source:
        from flatplay.data.grid import grid_dataset, render_grid

        # MNIST: its first 2000 training images (all 22,699 would be 3.4 GB of renders)
        ds = grid_dataset(source, (meta.get("render") or {}).get("params"),
                          first=2000 if source.startswith("mnist:") else None)
        sets[f"{source} images"] = np.concatenate(list(render_grid(core, ds.cells, ds.values)))
    return sets, _softmax


def _tangram_sets(core, meta):
    """500 random arrangements + the library figures; the semantics reward's probabilities."""
    import numpy as np

    from flatplay.figures import figure_names, figure_state
    from flatplay.rewards.semantics import SemanticsReward

    sets = {"random arrangements": core.render(core.reset(np.random.default_rng(0), 500)),
            "library figures": core.render(np.stack([figure_state(n, core) for n in figure_names()]))}
    return sets, lambda scorer, images: SemanticsReward(scorer).evaluate(None, images)["probs"]


IMAGE_SETS = {"shapegrid": _shapegrid_sets, "tangram": _tangram_sets}


def diff(new_path: str, old_path: str) -> tuple[str | None, dict[str, dict[str, float]] | None]:
    """Print how two exported models differ on the fixed image sets; return the shipped model's render
    env and the numbers per set (``max``, ``mean``: |p_new - p_shipped|; ``agree``: top-class
    agreement), or ``(env, None)`` without sets."""
    import numpy as np

    from flatplay.envs import make_core
    from flatplay.scorers import load_scorer

    new, old = load_scorer(new_path), load_scorer(old_path)
    render = old.meta.get("render") or {}
    if render.get("env") not in IMAGE_SETS:
        print(f"builtin: {new_path} differs from {old_path} (no render spec to compare outputs on)")
        return render.get("env"), None
    if list(new.categories) != list(old.categories):
        print(f"builtin: {new_path} differs from {old_path} (categories {list(new.categories)} vs "
              f"{list(old.categories)}: no outputs to compare)")
        return render.get("env"), None
    core = make_core(render["env"], **render.get("params", {}))
    sets, probs = IMAGE_SETS[render["env"]](core, old.meta)
    same_arch = new.meta.get("architecture") == old.meta.get("architecture")
    print(f"builtin: {new_path} differs from {old_path}"
          + ("" if same_arch else f" (architecture {new.meta.get('architecture')} vs {old.meta.get('architecture')})"))
    numbers = {}
    for label, images in sets.items():
        p, q = probs(new, images), probs(old, images)
        d, agree = np.abs(p - q), float(np.mean(p.argmax(1) == q.argmax(1)))
        numbers["random" if label == "random arrangements" else "labelled"] = {
            "max": float(d.max()), "mean": float(d.mean()), "agree": agree}
        print(f"  {label} ({len(images)}): max |p_new - p_shipped| {d.max():.4f}, mean {d.mean():.5f}, "
              f"top class agrees on {agree:.1%}")
    return render["env"], numbers


# --- what a rebuild promises: builds.json --------------------------------------------------------
def this_build() -> dict:
    """The machine and software a model is built with: CPU (/proc/cpuinfo's first processor),
    library versions and the pinned math settings of the environment."""
    cpu = {"machine": platform.machine()}
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").split("\n\n")[0]
        fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
        cpu.update({k: fields[k0].strip() for k0 in fields for k in CPU_KEYS if k0.strip() == k})
    except OSError:
        pass
    versions = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            versions[name] = __import__(name).__version__
        except (ImportError, AttributeError):
            versions[name] = None
    return {"cpu": cpu, "versions": versions, "math": {k: os.environ.get(k) for k in MATH_PINS}}


def read_builds() -> dict:
    try:
        return json.loads(BUILDS.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {"models": {}, "cross_cpu_bounds": {}}


def record(name: str, path: str) -> None:
    """Write ``path`` as builtin ``name``'s shipped build (SHA-256, size, this machine) into builds.json."""
    data = Path(path).read_bytes()
    builds = read_builds()
    builds.setdefault("models", {})[name] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
                                             **this_build()}
    from flatplay import atomic

    atomic.write_text(BUILDS, json.dumps(builds, indent=2, sort_keys=True) + "\n")
    print(f"builtin:{name}: recorded in {BUILDS.relative_to(ROOT)} (built on {build_label(builds['models'][name])})")


def build_label(build: dict) -> str:
    if build.get("cpu") is None:
        return "an unrecorded CPU"
    cpu = build.get("cpu") or {}
    v = build.get("versions") or {}
    return f"{cpu.get('model name', '?')} ({cpu.get('vendor_id', '?')} family {cpu.get('cpu family', '?')} " \
           f"model {cpu.get('model', '?')}), torch {v.get('torch', '?')}, numpy {v.get('numpy', '?')}"


def verdict(identical: bool, same_build: bool, numbers: dict | None, bounds: dict | None) -> tuple[bool, str]:
    """``(passes, reason)`` for a rebuild: identical bytes pass; on the recorded CPU and versions only
    identical bytes pass; elsewhere outputs within ``bounds`` pass (none recorded or no numbers: fail)."""
    if identical:
        return True, "identical"
    if same_build:
        return False, "differs on the CPU and versions it was built with, where it is promised byte for byte"
    if not numbers:
        return False, "differs, and its outputs cannot be compared with the shipped file's"
    if not bounds:
        return False, "differs, and no cross-CPU bound is recorded for it"
    failed = []
    lab, rnd = numbers.get("labelled", {}), numbers.get("random", {})
    if lab.get("agree", 0.0) < bounds["labelled_agree_min"]:
        failed.append(f"labelled top-class agreement {lab.get('agree', 0.0):.3f} < {bounds['labelled_agree_min']}")
    if lab.get("mean", 1.0) > bounds["labelled_mean_max"]:
        failed.append(f"labelled mean |dp| {lab.get('mean', 1.0):.5f} > {bounds['labelled_mean_max']}")
    if rnd.get("mean", 1.0) > bounds["random_mean_max"]:
        failed.append(f"random mean |dp| {rnd.get('mean', 1.0):.5f} > {bounds['random_mean_max']}")
    if failed:
        return False, "differs beyond the cross-CPU bound: " + "; ".join(failed)
    return True, ("differs, within the cross-CPU bound (labelled top-class agreement >= "
                  f"{bounds['labelled_agree_min']}, mean |dp| <= {bounds['labelled_mean_max']} labelled, "
                  f"<= {bounds['random_mean_max']} random): byte identity is promised only on the CPU it was built with")


def check(name: str, new_path: str, shipped_path: str) -> bool:
    """Print and return whether the rebuild ``new_path`` of builtin ``name`` keeps what builds.json promises."""
    builds = read_builds()
    shipped = (builds.get("models") or {}).get(name)
    new_bytes, old_bytes = Path(new_path).read_bytes(), Path(shipped_path).read_bytes()
    if new_bytes == old_bytes:
        print(f"builtin:{name}: identical to {shipped_path} ({len(new_bytes)} bytes)")
        return True
    here = this_build()
    if shipped is None:
        print(f"builtin:{name}: {BUILDS.name} has no entry for it (make_builtin.sh --install records one)")
        same_build = False
    else:
        if shipped.get("sha256") != hashlib.sha256(old_bytes).hexdigest():
            print(f"builtin:{name}: note: {shipped_path} is not the file {BUILDS.name} records")
        # an unrecorded build (cpu null: made before builds.json) is never "the same build"
        same_build = shipped.get("cpu") == here["cpu"] and shipped.get("versions") == here["versions"]
        print(f"builtin:{name}: shipped file built on {build_label(shipped)}; this machine {build_label(here)}")
    render_env, numbers = diff(new_path, shipped_path)
    ok, why = verdict(False, same_build, numbers, (builds.get("cross_cpu_bounds") or {}).get(render_env))
    print(f"builtin:{name}: {why}")
    return ok


def main(argv: list[str]) -> int:
    if argv[:1] == ["held-out"] and len(argv) == 1:
        sys.stdout.write(held_out(sys.stdin.read()))
        return 0
    if argv[:1] == ["diff"] and len(argv) == 3:
        diff(argv[1], argv[2])
        return 0
    if argv[:1] == ["check"] and len(argv) == 4:
        return 0 if check(*argv[1:]) else 1
    if argv[:1] == ["record"] and len(argv) == 3:
        record(*argv[1:])
        return 0
    print("usage: builtin_compare.py held-out < LOG | diff NEW SHIPPED | check NAME NEW SHIPPED | record NAME FILE",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    from flatplay.errors import FlatplayError

    try:
        sys.exit(main(sys.argv[1:]))
    except (FlatplayError, OSError, json.JSONDecodeError) as e:  # a missing or damaged model or builds.json
        print(f"builtin_compare.py: error: {e}", file=sys.stderr)
        sys.exit(2)
