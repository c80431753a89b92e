"""Calibration of the judges' thresholds, and the numbers that validate them (issue 12, Section 1).

For a judge's configuration (its key: env, judge kind, options, the env parameters it reads) the
threshold is the Youden-optimal separation (:func:`flatplay.judges.base.youden_threshold`) between

* true creations, counted when the judge names their category and the score passes
  (ShapeGridWorld: every held-out registered digit; Tangram: every library figure, turned, mirrored
  and shifted at random), and
* random arrangements of the env's reset distribution (``core.reset``), counted when the score
  passes,

both drawn from the calibration core (:meth:`Judge.calibration_core`) with a fixed seed. The entry
records the threshold with what it was measured on: accuracy and recognized rate on the true
creations, recognized rate on the random arrangements, and robustness checks that do not move the
threshold (ShapeGridWorld: digits with k cells moved to random free cells; Tangram: figures with
one piece moved away).

``python -m flatplay.judges.calibrate`` calibrates the shipped configurations (the default
ShapeGridWorld grid, the default Tangram) and writes ``flatplay/judges/calibration.json``;
:func:`flatplay.judges.judge_for` reads it, and calibrates in memory a configuration it lacks.
With ``--out FILE`` (e.g. for a ``$FLATPLAY_FIGURES`` library) the entries go to FILE instead, and
``FLATPLAY_CALIBRATION=FILE`` makes every judge consult FILE first.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from flatplay import atomic
from flatplay.envs import make_core
from flatplay.errors import ConfigError, check
from flatplay.judges.base import Judge, youden_threshold
from flatplay.judges.shapegrid import ChamferJudge

CALIBRATION_FILE = Path(__file__).parent / "calibration.json"
#: Another calibration file (one ``--out`` wrote) that :func:`stored_entry` consults first: the
#: judges of a configuration nobody shipped (e.g. a ``$FLATPLAY_FIGURES`` library) then skip the
#: in-memory calibration.
CALIBRATION_ENV = "FLATPLAY_CALIBRATION"
N_RANDOM = 1000
SEED = 0


def _rate(mask: np.ndarray) -> float:
    return float(np.mean(mask)) if len(mask) else 0.0


def _stats(scores: np.ndarray) -> dict[str, float]:
    q = np.quantile(scores, [0.0, 0.01, 0.5, 0.99, 1.0])
    return {"min": float(q[0]), "q01": float(q[1]), "median": float(q[2]), "q99": float(q[3]), "max": float(q[4])}


def calibrate(judge: Judge, *, seed: int = SEED, n_random: int = N_RANDOM, checks: bool = True) -> dict[str, Any]:
    """The calibration entry of ``judge``'s configuration (see the module docstring); the judge
    itself is not changed (``judge.set_calibration(entry)`` applies it). ``checks=False`` skips the
    robustness checks (they do not move the threshold)."""
    core = judge.calibration_core()
    cal = judge.rebuilt(core)
    rng_true, rng_random, rng_check = (np.random.default_rng([seed, k]) for k in range(3))
    sets = cal.validation_sets(core, rng_true)
    true_states = np.concatenate([s for s, _ in sets.values()])
    labels = [name for _, names in sets.values() for name in names]
    random_states = core.reset(rng_random, n_random)
    tv, rv = cal.judge(true_states), cal.judge(random_states)
    correct = np.array([c == lab for c, lab in zip(tv.category, labels)])
    threshold, youden = youden_threshold(tv.score, correct, rv.score, max_random=cal.max_random)
    entry: dict[str, Any] = {
        "key": judge.key(), "threshold": threshold, "youden": youden, "seed": seed,
        "true": {"n": len(labels), "accuracy": _rate(correct),
                 "recognized": _rate(correct & (tv.score >= threshold)), "score": _stats(tv.score)},
        "random": {"n": n_random, "recognized": _rate(rv.score >= threshold), "score": _stats(rv.score)},
    }
    if cal.max_random is not None:
        entry["max_random"] = cal.max_random
    if len(sets) > 1:  # per source of true creations (e.g. held-out MNIST and scikit-learn digits)
        start, entry["true_by_set"] = 0, {}
        for name, (_, names) in sets.items():
            part = slice(start, start + len(names))
            start += len(names)
            entry["true_by_set"][name] = {"n": len(names), "accuracy": _rate(correct[part]),
                                          "recognized": _rate(correct[part] & (tv.score[part] >= threshold))}
    if checks:
        entry["checks"] = robustness(cal, core, true_states, labels, threshold, rng_check)
    return entry


def robustness(judge: Judge, core: Any, states: np.ndarray, labels: list[str], threshold: float,
               rng: np.random.Generator) -> dict[str, Any]:
    """Recognized rates of damaged true creations (they do not move the threshold): what the
    threshold means for a creation that is almost there."""
    out = {}
    for name, damaged in judge.damaged_creations(core, states, rng).items():
        v = judge.judge(damaged)
        hit = np.array([c == lab for c, lab in zip(v.category, labels)])
        out[name] = {"accuracy": _rate(hit), "recognized": _rate(hit & (v.score >= threshold))}
    return out


# --- the stored file -----------------------------------------------------------------------------------
def load_entries(path: Path = CALIBRATION_FILE) -> list[dict[str, Any]]:
    """The stored calibration entries (none if the file does not exist)."""
    if not path.is_file():
        return []
    return list(json.loads(path.read_text(encoding="utf-8")).get("entries", []))


def stored_entry(key: dict[str, Any], path: Path | None = None) -> dict[str, Any] | None:
    """The stored entry whose key equals ``key`` exactly, or None: in ``path``, or (default) in the
    file ``$FLATPLAY_CALIBRATION`` names, if set, and then in the shipped file. A named file that
    cannot be read is one ConfigError line."""
    wanted = json.dumps(key, sort_keys=True)
    extra = os.environ.get(CALIBRATION_ENV)
    if path is not None:
        paths = [Path(path)]
    else:
        paths = [CALIBRATION_FILE]
        if extra:
            check(Path(extra).is_file(), f"{CALIBRATION_ENV}={extra}: no such calibration file "
                                         "(python -m flatplay.judges.calibrate --out FILE writes one)")
            paths.insert(0, Path(extra))
    for source in paths:
        try:
            entries = load_entries(source)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise ConfigError(f"cannot read the calibration file {source}: {e}") from None
        for entry in entries:
            if isinstance(entry, dict) and json.dumps(entry.get("key"), sort_keys=True) == wanted:
                return entry
    return None


def shipped_judges() -> list[Judge]:
    """The configurations whose calibration ships: the default ShapeGridWorld and Tangram (what
    every config in configs/plan uses)."""
    from flatplay.judges import judge_class  # the package imports this module


    return [judge_class(name)(make_core(name)) for name in ("shapegrid", "tangram")]


def summary_line(entry: dict[str, Any]) -> str:
    key, t, r = entry["key"], entry["true"], entry["random"]
    checks = "; ".join(f"{name}: {c['recognized']:.3f}" for name, c in entry.get("checks", {}).items())
    by_set = "".join(f" [{name} (n={b['n']}): accuracy {b['accuracy']:.3f}, recognized {b['recognized']:.3f}]"
                     for name, b in entry.get("true_by_set", {}).items())
    templates = f", templates {key['templates']}" if "templates" in key else ""
    return (f"{key['env']} ({key['judge']}{templates}): threshold {entry['threshold']:.4f}; true creations "
            f"(n={t['n']}) accuracy {t['accuracy']:.3f}, recognized {t['recognized']:.3f}{by_set}; random "
            f"(n={r['n']}) recognized {r['recognized']:.3f}; damaged, recognized: {checks}")


class _MeasuredOnBoth(ChamferJudge):
    """A single-source judge validated on both held-out sets (for ``--compare``)."""

    def validation_sets(self, core: Any, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, list[str]]]:
        both = ChamferJudge(core, templates="digits+mnist", k=self.k, points=self.points,
                            val_fraction=self.val_fraction, split_seed=self.split_seed)
        return both.validation_sets(core, rng)


def main(argv: list[str] | None = None) -> int:
    """``python -m flatplay.judges.calibrate``: calibrate the shipped judges and write their entries."""
    parser = argparse.ArgumentParser(prog="python -m flatplay.judges.calibrate", description=main.__doc__)
    parser.add_argument("--out", default=str(CALIBRATION_FILE), help="the calibration JSON to write")
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--n-random", type=int, default=N_RANDOM, help="random arrangements per env")
    parser.add_argument("--glyphs", action="store_true",
                        help="also measure (not store) the ShapeGridWorld judge with font templates")
    parser.add_argument("--compare", action="store_true",
                        help="also measure (not store) the ShapeGridWorld judge with each single template source "
                             "(scikit-learn's digits alone, MNIST alone), validated on both held-out sets")
    parser.add_argument("--only", choices=["shapegrid", "tangram"],
                        help="calibrate this env's judge only; the other entries are kept as --out (or else "
                             "the stored calibration) has them")
    args = parser.parse_args(argv)
    if args.glyphs:
        entry = calibrate(ChamferJudge(make_core("shapegrid"), templates="glyphs"), seed=args.seed,
                          n_random=args.n_random)
        print("not stored: " + summary_line(entry), flush=True)
    if args.compare:
        for templates in ("digits:train", "mnist"):
            judge = _MeasuredOnBoth(make_core("shapegrid"), templates=templates)
            print("not stored: " + summary_line(calibrate(judge, seed=args.seed, n_random=args.n_random)),
                  flush=True)
    entries = []
    for judge in shipped_judges():
        if args.only and judge.core.name != args.only:
            kept = stored_entry(judge.key(), Path(args.out)) or stored_entry(judge.key())
            if kept is not None:
                entries.append(kept)
                continue
        entry = calibrate(judge, seed=args.seed, n_random=args.n_random)
        print(summary_line(entry), flush=True)
        entries.append(entry)
    atomic.write_json(args.out, {"made_by": "python -m flatplay.judges.calibrate", "entries": entries})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
