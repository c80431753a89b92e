"""What a sweep writes: sweep.csv (one row per run), summary.csv / summary.md (one row per setting)
and best.yaml (the best setting as a ready plan config).

Per setting and metric over its seeds: the mean with a percentile bootstrap interval (the project's
``mean_ci``, resampling seeds), the number of runs with a value, and for yes/no metrics (reached, a
judge's verdict) the success count; text metrics (top class) give their most frequent value. Runs
that failed count in ``failed`` and contribute no metric values.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from flatplay import atomic
from plan.compare.statistics import mean_ci
from plan.sweep.config import RankKey, SweepConfig, metric_path
from plan.sweep.settings import Run, Setting

SWEEP_CSV, SUMMARY_CSV, SUMMARY_MD, BEST_YAML = "sweep.csv", "summary.csv", "summary.md", "best.yaml"


@dataclass
class Row:
    """One run's line of sweep.csv."""

    run: Run
    metrics: dict[str, Any] = field(default_factory=dict)
    seconds: float | None = None
    error: str | None = None


def metric_value(summary: dict[str, Any], name: str) -> Any:
    """The value of metric ``name`` in a run's summary.json (None where it has none)."""
    value: Any = summary
    for part in metric_path(name).split("."):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


def row_from_summary(run: Run, summary: dict[str, Any], metrics: list[str]) -> Row:
    return Row(run, {m: metric_value(summary, m) for m in metrics}, float(summary.get("seconds", float("nan"))))


def cell(value: Any) -> str:
    """A CSV cell: yes/no as 1/0, floats in full precision (identical runs give identical text)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True)
    return str(value)


def short(value: Any) -> str:
    """A value as the per-run progress line shows it."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return _num(value)
    return cell(value)


def axis_names(settings: list[Setting]) -> list[str]:
    return list(settings[0].labels) if settings else []


def write_sweep_csv(out: Path, rows: list[Row], metrics: list[str], axes: list[str]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["setting", "seed", *axes, *metrics, "seconds", "error"])
    for r in rows:
        w.writerow([r.run.setting.id, r.run.seed, *[r.run.setting.labels[a] for a in axes],
                    *[cell(r.metrics.get(m)) for m in metrics],
                    "" if r.seconds is None else f"{r.seconds:.3f}", r.error or ""])
    atomic.write_text(out / SWEEP_CSV, buf.getvalue())


def read_sweep_csv(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


# --- per setting ---------------------------------------------------------------------------------


def is_number(v: Any) -> bool:
    return isinstance(v, (bool, int, float)) and not (isinstance(v, float) and math.isnan(v))


def summarize_setting(cfg: SweepConfig, setting: Setting, rows: list[Row]) -> dict[str, Any]:
    """Means with bootstrap intervals over seeds, success counts, most frequent text values."""
    ok = [r for r in rows if r.error is None]
    entry: dict[str, Any] = {"setting": setting.id, "labels": dict(setting.labels), "runs": len(rows),
                             "failed": len(rows) - len(ok), "metrics": {}}
    b = cfg.bootstrap
    for m in cfg.metrics:
        values = [r.metrics.get(m) for r in ok]
        present = [v for v in values if v is not None]
        stats: dict[str, Any] = {"n": len(present)}
        if present and all(isinstance(v, bool) for v in present):
            stats["count"] = sum(bool(v) for v in present)
        if present and all(is_number(v) for v in present):
            stats.update(mean_ci([float(v) for v in present], seed=b.seed, n_boot=b.n, level=b.level))
        elif present:
            texts = [cell(v) for v in present]
            mode = max(sorted(set(texts)), key=texts.count)
            stats.update({"mode": mode, "mode_count": texts.count(mode)})
        entry["metrics"][m] = stats
    secs = [r.seconds for r in ok if r.seconds is not None]
    entry["seconds"] = sum(secs) / len(secs) if secs else None
    return entry


def summarize(cfg: SweepConfig, settings: list[Setting], rows: list[Row]) -> list[dict[str, Any]]:
    by_id: dict[str, list[Row]] = {s.id: [] for s in settings}
    for r in rows:
        by_id.setdefault(r.run.setting.id, []).append(r)
    return [summarize_setting(cfg, s, by_id[s.id]) for s in settings]


def rank(entries: list[dict[str, Any]], keys: list[RankKey]) -> list[dict[str, Any]]:
    """Settings best first by the ranking keys (means; a setting without a value ranks last)."""

    def sort_key(e):
        out = []
        for k in keys:
            mean = e["metrics"].get(k.metric, {}).get("mean")
            if mean is None or math.isnan(mean):
                out.append(math.inf)
            else:
                out.append(-mean if k.mode == "max" else mean)
        return tuple(out)

    return sorted(entries, key=sort_key)


def write_summary_csv(out: Path, entries: list[dict[str, Any]], metrics: list[str], axes: list[str]) -> None:
    cols: list[str] = []
    for m in metrics:
        kinds = set().union(*(e["metrics"][m].keys() for e in entries)) if entries else set()
        cols += [f"{m}_{k}" for k in ("mean", "lo", "hi", "count", "mode", "mode_count", "n")
                 if k in kinds or k == "n"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["setting", *axes, "runs", "failed", *cols, "seconds_mean"])
    for e in entries:
        vals = []
        for c in cols:
            m, k = _split_col(c, metrics)
            vals.append(cell(e["metrics"][m].get(k)))
        w.writerow([e["setting"], *[e["labels"][a] for a in axes], e["runs"], e["failed"], *vals,
                    "" if e["seconds"] is None else f"{e['seconds']:.3f}"])
    atomic.write_text(out / SUMMARY_CSV, buf.getvalue())


def _split_col(col: str, metrics: list[str]) -> tuple[str, str]:
    for m in sorted(metrics, key=len, reverse=True):
        if col.startswith(m + "_"):
            return m, col[len(m) + 1:]
    raise KeyError(col)


def fmt_stats(stats: dict[str, Any]) -> str:
    """``9/10`` for yes/no metrics, ``45.2 [40.1, 50.3] (n=9)`` for numbers, ``house (7/10)`` for text."""
    n = stats.get("n", 0)
    if not n:
        return "-"
    if "count" in stats:
        return f"{stats['count']}/{n}"
    if "mean" in stats:
        return f"{_num(stats['mean'])} [{_num(stats['lo'])}, {_num(stats['hi'])}] (n={n})"
    return f"{stats['mode']} ({stats['mode_count']}/{n})"


def _num(x: float) -> str:
    if x is None or math.isnan(x):
        return "nan"
    return f"{x:.4g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def summary_table(entries: list[dict[str, Any]], metrics: list[str], axes: list[str]) -> str:
    """A markdown table, one line per setting in the given order."""
    head = [*axes, *metrics, "failed", "s/run"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in entries:
        cells = [e["labels"][a] for a in axes] + [fmt_stats(e["metrics"][m]) for m in metrics]
        cells += [str(e["failed"]), "-" if e["seconds"] is None else f"{e['seconds']:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_summary_md(out: Path, cfg: SweepConfig, entries: list[dict[str, Any]], axes: list[str],
                     n_seeds: int, best: dict[str, Any] | None) -> str:
    ranked = rank(entries, cfg.ranking())
    order = ", ".join(f"{k.metric} ({'higher' if k.mode == 'max' else 'lower'} first)" for k in cfg.ranking())
    level = f"{cfg.bootstrap.level:.0%}"
    text = [f"# {cfg.title or 'Sweep'}", "",
            f"Base plan config `{cfg.base}`; {len(entries)} settings x {n_seeds} seeds. "
            f"Yes/no metrics: runs with yes / runs with a value; numbers: mean over seeds "
            f"[{level} bootstrap interval over seeds] (n = runs with a value). Ranked by {order}.", ""]
    if best is not None:
        text += [f"Best setting: `{best['setting']}` (written to `{BEST_YAML}`).", ""]
    text.append(summary_table(ranked, cfg.metrics, axes))
    md = "\n".join(text)
    atomic.write_text(out / SUMMARY_MD, md)
    return md


def write_best(out: Path, cfg: SweepConfig, entry: dict[str, Any], plan_config: dict[str, Any]) -> None:
    """The best setting as a plan config ``flatplay plan --config best.yaml`` runs as it is."""
    stats = "; ".join(f"{m} {fmt_stats(entry['metrics'][m])}" for m in cfg.metrics)
    header = (f"# Best setting of the sweep in {out} ({entry['setting']}): {stats}.\n"
              f"# Base {cfg.base}; run it with: flatplay plan --config {out / BEST_YAML} --seeds 0-9\n")
    atomic.write_text(out / BEST_YAML, header + yaml.safe_dump(plan_config, sort_keys=False))


def pivot_table(entries: list[dict[str, Any]], rows: str, cols: str, metric: str,
                fixed: dict[str, str] | None = None) -> str:
    """A markdown table of one metric: axis ``rows`` down, axis ``cols`` across, the settings whose
    other axes have the ``fixed`` labels (docs/section33.md's aggregation x horizon tables)."""
    fixed = fixed or {}
    sel = [e for e in entries if all(e["labels"].get(k) == v for k, v in fixed.items())]
    row_labels = list(dict.fromkeys(e["labels"][rows] for e in sel))
    col_labels = list(dict.fromkeys(e["labels"][cols] for e in sel))
    cell_of = {(e["labels"][rows], e["labels"][cols]): fmt_stats(e["metrics"][metric]) for e in sel}
    lines = [f"| {rows} \\ {cols} | " + " | ".join(col_labels) + " |", "|---|" + "---|" * len(col_labels)]
    for r in row_labels:
        lines.append(f"| {r} | " + " | ".join(cell_of.get((r, c), "") for c in col_labels) + " |")
    return "\n".join(lines) + "\n"


def read_entries(cfg: SweepConfig, out: Path) -> list[dict[str, Any]]:
    """The per-setting summaries of a finished sweep directory, recomputed from its run directories
    (the finished runs of every setting the config names)."""
    from plan.sweep.settings import expand, runs as make_runs
    from plan.sweep.worker import SUMMARY, read_summary

    settings = expand(cfg)
    rows = [row_from_summary(r, read_summary(r.dir), cfg.metrics)
            for r in make_runs(cfg, out, settings) if (r.dir / SUMMARY).exists()]
    return summarize(cfg, settings, rows)
