"""The Python parts of scripts/make_builtin.sh and scripts/make_tangram.sh (scripts/builtin_lib.sh).

    python scripts/builtin_compare.py held-out < validate.log   # one line of held-out numbers
    python scripts/builtin_compare.py diff NEW SHIPPED           # how a rebuild differs from the shipped file

``held-out`` reads the output of ``flatplay train validate`` and prints accuracy, TP entropy, FP
entropy and, where validation reports it, the FP mean top probability (or the whole output where
the numbers are missing). ``diff`` compares two exported models on a fixed image set chosen by the
shipped model's render env, rendered with its own env parameters:

* shapegrid: 1000 random arrangements and every labelled image of the training source registered to
  the model's grid; probabilities are the softmax of the logits (temperature 1);
* tangram: 500 random arrangements and the figures of the library; probabilities are those of the
  semantics reward with the model's defaults (tau 0.01).
"""

from __future__ import annotations

import re
import sys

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

        ds = grid_dataset(source, (meta.get("render") or {}).get("params"))
        sets[f"{source} images"] = np.concatenate(list(render_grid(core, ds.cells, ds.values)))
    return sets, _softmax, True


def _tangram_sets(core, meta):
    """500 random arrangements + the library figures; the semantics reward's probabilities."""
    import numpy as np

    from flatplay.figures import figure_names, figure_state
    from flatplay.rewards.semantics import SemanticsReward

    sets = {"random arrangements": core.render(core.reset(np.random.default_rng(0), 500)),
            "library figures": core.render(np.stack([figure_state(n, core) for n in figure_names()]))}
    return sets, lambda scorer, images: SemanticsReward(scorer).evaluate(None, images)["probs"], False


IMAGE_SETS = {"shapegrid": _shapegrid_sets, "tangram": _tangram_sets}


def diff(new_path: str, old_path: str) -> None:
    import numpy as np

    from flatplay.envs import make_core
    from flatplay.scorers import load_scorer

    new, old = load_scorer(new_path), load_scorer(old_path)
    render = old.meta.get("render") or {}
    if render.get("env") not in IMAGE_SETS:
        print(f"builtin: {new_path} differs from {old_path} (no render spec to compare outputs on)")
        return
    core = make_core(render["env"], **render.get("params", {}))
    sets, probs, with_mean = IMAGE_SETS[render["env"]](core, old.meta)
    same_arch = new.meta.get("architecture") == old.meta.get("architecture")
    print(f"builtin: {new_path} differs from {old_path}"
          + ("" if same_arch else f" (architecture {new.meta.get('architecture')} vs {old.meta.get('architecture')})"))
    for label, images in sets.items():
        p, q = probs(new, images), probs(old, images)
        d = np.abs(p - q)
        mean = f"mean {d.mean():.5f}, " if with_mean else ""
        print(f"  {label} ({len(images)}): max |p_new - p_shipped| {d.max():.4f}, {mean}"
              f"top class agrees on {np.mean(p.argmax(1) == q.argmax(1)):.1%}")


def main(argv: list[str]) -> int:
    if argv[:1] == ["held-out"] and len(argv) == 1:
        sys.stdout.write(held_out(sys.stdin.read()))
        return 0
    if argv[:1] == ["diff"] and len(argv) == 3:
        diff(argv[1], argv[2])
        return 0
    print("usage: builtin_compare.py held-out < LOG | diff NEW SHIPPED", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
