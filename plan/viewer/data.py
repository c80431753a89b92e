"""What a viewer page shows of a run: its fields (summary, setting, config differences), its step
records and its config, with every absolute path of the writing machine taken out.

Fields are flat ``{dotted key: scalar}``: ``summary.json`` flattened (``terms.semantics``,
``judge.category``, ...; lists such as ``final_state`` are left out), plus ``name``, ``group``,
``setting``, ``seed``, ``status``, ``env``, ``evals_per_s`` and ``config.<key>`` for every config
entry that differs between the runs of one site (what a sweep varies, and so what to sort by).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

from plan.viewer.discover import Run

# fields shown first (in this order) in the sort/filter menus; the rest follow alphabetically
FIRST_FIELDS = ("name", "group", "setting", "seed", "status", "env", "steps", "reward", "top_class",
                "top_prob", "entropy", "judge.verdict", "judge.category", "judge.score", "judge.recognized",
                "judge.agreed",
                "rair", "evals_per_s", "evaluations", "unique_evaluations", "seconds")


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


# --- absolute paths ---------------------------------------------------------------------------------
_ABS = re.compile(r"(?:^|(?<=[:=\s'\"(]))(/[^\s:'\"()]+|[A-Za-z]:\\[^\s'\"()]*)")


def shorten_path(text: str, cwd: Path | None = None) -> str:
    """``text`` with every absolute path in it made relative to ``cwd`` (when inside it) or cut to
    ``…/parent/name``; e.g. ``openclip:local-dir:/home/u/clip`` -> ``openclip:local-dir:…/u/clip``."""
    cwd = Path.cwd() if cwd is None else cwd

    def repl(m: re.Match) -> str:
        p = m.group(1)
        if p.startswith("/"):
            rel = os.path.relpath(p, cwd)
            if not rel.startswith(".."):
                return rel
        parts = [x for x in re.split(r"[\\/]", p) if x]
        return "…/" + "/".join(parts[-2:])
    return _ABS.sub(repl, text)


def sanitize(obj: Any, cwd: Path | None = None) -> Any:
    """``obj`` (nested dicts/lists) with :func:`shorten_path` applied to every string."""
    if isinstance(obj, str):
        return shorten_path(obj, cwd)
    if isinstance(obj, dict):
        return {str(k): sanitize(v, cwd) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [sanitize(v, cwd) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no NaN/inf
    return obj


# --- fields -----------------------------------------------------------------------------------------
def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts -> ``{dotted key: scalar}``; lists are left out (they do not sort)."""
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif obj is None or isinstance(obj, (str, bool, int, float)):
        if prefix:
            out[prefix] = obj
    return out


def number(value: Any) -> float:
    """``value`` if it is a finite number, else 0 (a damaged step record may hold anything)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    return value if ok else 0


def section(config: dict[str, Any], key: str) -> dict[str, Any]:
    """``config[key]`` when it is a mapping, else ``{}`` (a damaged config.yaml may hold anything)."""
    value = config.get(key)
    return value if isinstance(value, dict) else {}


def run_fields(run: Run, summary: dict[str, Any] | None, steps: list[dict[str, Any]],
               config: dict[str, Any]) -> dict[str, Any]:
    """The flat fields of one run (before the config differences are added)."""
    fields: dict[str, Any] = {"name": run.label, "group": run.group, "setting": run.setting,
                              "seed": run.seed, "status": "finished" if run.complete else "incomplete",
                              "env": section(config, "env").get("name")}
    if fields["seed"] is None:
        fields["seed"] = section(config, "run").get("seed")
    if summary:
        fields.update({k: v for k, v in flatten(summary).items() if k not in fields or fields[k] is None})
    elif steps:  # an unfinished run: what its last step says
        last = steps[-1]
        fields.update({k: v for k, v in flatten({key: last.get(key) for key in
                                                 ("reward", "terms", "weights", "top_class", "top_prob",
                                                  "entropy", "rair")}).items()})
        fields["steps"] = last.get("step")
        fields["evaluations"] = sum(number(r.get("evaluations")) for r in steps)
        fields["planning_seconds"] = sum(number(r.get("seconds")) for r in steps)
    evaluations, seconds = fields.get("evaluations"), fields.get("planning_seconds")
    if isinstance(evaluations, (int, float)) and isinstance(seconds, (int, float)) and seconds > 0:
        fields["evals_per_s"] = evaluations / seconds
    return sanitize(fields)


def differing_config(configs: list[dict[str, Any]]) -> list[str]:
    """Dotted config keys whose value differs between the given configs (``run.seed`` excluded: it
    is the ``seed`` field)."""
    flats = [flatten(c) for c in configs]
    keys: list[str] = []
    for f in flats:
        keys += [k for k in f if k not in keys]
    out = []
    for k in keys:
        values = {json.dumps(f.get(k), sort_keys=True) for f in flats}
        if len(values) > 1 and k != "run.seed":
            out.append(k)
    return out


def field_order(all_fields: list[dict[str, Any]]) -> list[str]:
    keys: set[str] = set()
    for f in all_fields:
        keys |= {k for k, v in f.items() if v is not None}
    first = [k for k in FIRST_FIELDS if k in keys]
    config = sorted(k for k in keys if k.startswith("config."))
    rest = sorted(keys - set(first) - set(config))
    return first + config + rest


def is_numeric(values: list[Any]) -> bool:
    present = [v for v in values if v is not None]
    return bool(present) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present)


def judge_text(summary: dict[str, Any] | None) -> str | None:
    """One line for the judge's verdict in summary.json (issue 12), whatever its exact keys."""
    judge = (summary or {}).get("judge")
    if judge is None:
        return None
    if not isinstance(judge, dict):
        return str(judge)
    if isinstance(judge.get("verdict"), str) and judge["verdict"]:
        return judge["verdict"]
    cat = judge.get("category", judge.get("label"))
    score = judge.get("score")
    text = str(cat) if cat is not None else "judged"
    if isinstance(score, (int, float)) and not isinstance(score, bool):
        text += f" ({score:.2f})"
    if "recognized" in judge:
        text += ", recognized" if judge["recognized"] else ", not recognized"
    if "agreed" in judge:
        text += ", agreed" if judge["agreed"] else ", not agreed"
    return text


def step_rows(steps: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The per-step numbers a run page shows (everything scalar of each record, terms flattened);
    ``action`` is kept as a short list."""
    rows = []
    for r in steps:
        row = flatten({k: v for k, v in r.items() if k != "action"})
        if isinstance(r.get("action"), list):
            row["action"] = [round(a, 4) if number(a) == a else None for a in r["action"]]
        evals, secs = r.get("evaluations"), r.get("seconds")
        if isinstance(evals, (int, float)) and isinstance(secs, (int, float)) and secs > 0:
            row["evals_per_s"] = evals / secs
        rows.append(row)
    return sanitize(rows)
