"""Writing a viewer site: ``build_site(dirs, out)``.

The site is written into a temporary folder beside ``out`` (every file through :mod:`flatplay.atomic`)
and then renamed to ``out``, so ``out`` is either the old site or the new complete one; an ``out``
that is a file, or a non-empty folder that is not a site written by ``flatplay view``, is refused.

Layout::

    out/index.html                 grid of every run (sort, filter), links to comparisons and groups
    out/assets/                    viewer.css, grid.js, run.js, table.js (no network, no CDN)
    out/runs/<id>/index.html       run page: step slider over frames.png, rewards plot, config
    out/runs/<id>/{final.png,animation.gif,rewards.png,frames.png}
    out/compare/<id>/index.html    metrics table (metrics.csv) and plots of a compare output
    out/groups/<id>/index.html     a --seeds folder (aggregate.png) or a sweep (sweep.csv)
    out/.flatplay-view             marker: what wrote the site (a later run may replace it)
"""

from __future__ import annotations

import csv
import shutil
import tempfile
from pathlib import Path
from typing import Any

import yaml
from PIL import Image, UnidentifiedImageError

from flatplay import atomic, runs as R
from flatplay.errors import ConfigError, FlatplayError
from flatplay.images import read_image
from plan.viewer import data as D
from plan.viewer import pages
from plan.viewer.discover import SITE_MARKER, Found, discover
from plan.viewer.frames import write_frames

STATIC = Path(__file__).resolve().parent / "static"
ASSETS = ("viewer.css", "grid.js", "run.js", "table.js")
THUMB = 120  # grid thumbnail height in CSS pixels (viewer.css .thumbs)
RUN_FILES = {"final": R.FINAL, "animation": R.ANIMATION, "rewards": R.REWARDS}


def check_out(out: Path) -> None:
    """Refuse an ``--out`` that cannot become a site (one line): a place no folder can be made
    (:func:`flatplay.atomic.check_output_folder`), a file, a folder of other files."""
    atomic.check_output_folder(out, what="--out")
    if out.is_file() or (out.exists() and not out.is_dir()):
        raise ConfigError(f"--out {out} is a file; give a folder for the site")
    if out.is_dir() and any(out.iterdir()) and not (out / SITE_MARKER).is_file():
        raise ConfigError(f"--out {out} is a folder that holds other files; give a new or empty folder "
                          f"(or a site written by flatplay view)")


def build_site(dirs: list[str | Path], out: str | Path, title: str = "flatplay runs") -> dict[str, Any]:
    """Write the site for ``dirs`` into ``out``; returns ``{"runs", "groups", "compares", "index"}``."""
    out = Path(out)
    check_out(out)
    found = discover(dirs, skip=out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _write(found, tmp, title)
        _swap(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return {"runs": len(found.runs), "groups": len(found.groups), "compares": len(found.compares),
            "index": out / "index.html", "problems": found.problems}


def _swap(tmp: Path, out: Path) -> None:
    """Put the finished site ``tmp`` in place of ``out`` (renames only)."""
    if not out.exists():
        tmp.rename(out)
        return
    if not any(out.iterdir()):
        out.rmdir()
        tmp.rename(out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
    old.rmdir()
    out.rename(old)
    tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)


def _copy(src: Path, dst: Path) -> bool:
    if not src.is_file():
        return False
    with atomic.atomic_path(dst) as t:
        shutil.copyfile(src, t)
    return True


def _image_size(path: Path) -> tuple[int, int] | None:
    try:
        with Image.open(path) as im:
            return im.size
    except (OSError, UnidentifiedImageError):
        return None


def _write(found: Found, site: Path, title: str) -> None:
    for name in ASSETS:
        _copy(STATIC / name, site / "assets" / name)
    runs = [_run_entry(run) for run in found.runs]
    for run, entry in zip(found.runs, runs):
        entry["_run"] = run
    configs = [e.pop("_config") for e in runs]
    varying = D.differing_config(configs) if len(configs) > 1 else []
    for entry, cfg in zip(runs, configs):
        flat = D.flatten(cfg)
        entry["fields"].update(D.sanitize({f"config.{k}": flat.get(k) for k in varying}))
    order = D.field_order([e["fields"] for e in runs])
    fields = [{"key": k, "numeric": D.is_numeric([e["fields"].get(k) for e in runs])} for k in order]
    for k, entry in enumerate(runs):
        run = entry.pop("_run")
        d = site / "runs" / entry["id"]
        _write_run_files(run.path, d, entry)
        html = pages.run_page(entry, runs[k - 1] if k else None, runs[k + 1] if k + 1 < len(runs) else None)
        atomic.write_text(d / "index.html", html)
    found.problems = [(e["fields"]["name"], p) for e in runs for p in e["problems"]]
    for entry in runs:  # the grid's paths are relative to the site root
        for key in RUN_FILES:
            if entry.get(key):
                entry[key] = f"runs/{entry['id']}/{entry[key]}"
    groups = [_group_page(g, site, runs) for g in found.groups]
    compares = [_compare_page(c, site) for c in found.compares]
    atomic.write_text(site / "index.html", pages.index_page(title, runs, fields, groups, compares))
    atomic.write_json(site / SITE_MARKER, {"written_by": "flatplay view", "runs": len(runs),
                                           "groups": len(groups), "compares": len(compares)})


def _attempt(problems: list[str], read, *args, default: Any = None, **kwargs) -> Any:
    """``read(*args, **kwargs)``, or ``default`` with the reader's one-line refusal added to ``problems``
    (a damaged file is shown on the run's page, not rendered as if fine)."""
    try:
        return read(*args, **kwargs)
    except FlatplayError as e:
        problems.append(D.shorten_path(str(e)))
        return default


def _run_entry(run) -> dict[str, Any]:
    """A run's fields, steps and config, each read by :mod:`flatplay.runs` (``problems``: what could
    not be read)."""
    problems: list[str] = []
    summary = _attempt(problems, R.read_summary, run.path)
    steps = _attempt(problems, R.read_steps, run.path / R.STEPS, True, default=[])
    config = _attempt(problems, R.read_config_data, run.path, default={})
    fields = D.run_fields(run, summary, steps, config)
    judge = D.judge_text(summary)
    return {"id": run.id, "href": f"runs/{run.id}/index.html", "fields": fields,
            "judge": D.shorten_path(judge) if judge else None,
            "steps": D.step_rows(steps), "_config": config, "problems": problems}


def _write_run_files(src: Path, d: Path, entry: dict[str, Any]) -> None:
    """Copy the run's images into the site, render its step frames and note what is there."""
    problems = entry["problems"]
    for key, name in RUN_FILES.items():
        ok = (src / name).is_file() and _attempt(problems, read_image, src / name, what=name) is not None
        entry[key] = name if ok and _copy(src / name, d / name) else None
    if entry.get("final"):
        size = _image_size(d / R.FINAL)
        if size:  # thumbnails keep their aspect ratio at a fixed height
            entry["thumb"] = (int(round(THUMB * size[0] / max(size[1], 1))), THUMB)
            entry["pixelated"] = size[1] < THUMB  # blocky when enlarged, smooth when shrunk
    config = _attempt([], R.read_config_data, src, default={})  # its problem is noted already
    text = yaml.safe_dump(D.sanitize(config), sort_keys=False) if config else ""
    entry["config_text"] = text or "(config.yaml could not be read)"
    core = _attempt(problems, R.core_of, config, src / R.CONFIG) if config else None
    states = _attempt(problems, R.read_states, src, core) if core is not None else None
    last_step = int(max((D.number(r.get("step")) for r in entry["steps"]), default=0))
    entry["n_steps"] = max(len(states) - 1 if states is not None else 0, last_step) \
        if (states is not None or entry["steps"]) else None
    entry["frames"] = None
    if states is None:
        entry["frames_note"] = ("per-step images are not available (see the problems above)" if problems
                                else "no trajectory.npz: per-step images are not available")
        return
    try:
        entry["frames"] = write_frames(d / "frames.png", core, states)
    except (FlatplayError, TypeError, ValueError) as e:  # states this core cannot draw
        entry["frames_note"] = D.shorten_path(f"per-step images are not available: {e}")


def _read_csv(path: Path) -> list[dict[str, Any]]:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, csv.Error):
        return []
    return [{k: D.sanitize(_number(v)) for k, v in r.items() if k is not None} for r in rows]


def _number(text: str | None) -> Any:
    if text is None or text == "":
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _pngs(src: Path, dst: Path) -> list[str]:
    """Copy the plots of a compare output or group (``*.png`` and ``plots/*.png``); their site paths."""
    names = []
    for p in sorted(src.glob("*.png")) + sorted(src.glob("plots/*.png")):
        rel = p.relative_to(src).as_posix()
        if _copy(p, dst / rel):
            names.append(rel)
    return names


def _compare_page(c, site: Path) -> dict[str, Any]:
    d = site / "compare" / c.id
    rows = _read_csv(c.path / "metrics.csv")
    if not rows:  # no CSV: the models' labels from metrics.json at least
        doc = D.read_json(c.path / "metrics.json") or {}
        rows = [{"model": m.get("label")} for m in doc.get("models", []) if isinstance(m, dict)]
    images = _pngs(c.path, d)
    report = c.path / "report.md"
    text = D.shorten_path(report.read_text(encoding="utf-8")) if report.is_file() else None
    atomic.write_text(d / "index.html", pages.files_page("comparison", c.label, [("metrics", rows)], images, text))
    return {"label": c.label, "href": f"compare/{c.id}/index.html"}


def _group_page(g, site: Path, runs: list[dict[str, Any]]) -> dict[str, Any]:
    d = site / "groups" / g.id
    tables = []
    for name in ("summary.csv", "sweep.csv"):  # flatplay sweep: per setting, per (setting, seed)
        if (g.path / name).is_file():
            tables.append((name, _read_csv(g.path / name)))
    agg = D.read_json(g.path / "aggregate.json")
    if isinstance(agg, dict) and isinstance(agg.get("seeds"), list):
        cols = {k: v for k, v in agg.items() if isinstance(v, list) and len(v) == len(agg["seeds"])}
        tables.append(("aggregate.json", D.sanitize([{k: v[i] for k, v in cols.items()}
                                                      for i in range(len(agg["seeds"]))])))
    images = _pngs(g.path, d)
    members = [r for r in runs if r["fields"].get("group") == g.label]
    kind = "sweep" if g.kind == "sweep" else "seeds"
    atomic.write_text(d / "index.html", pages.files_page(kind, g.label, tables, images, None, members))
    return {"label": g.label, "kind": kind, "href": f"groups/{g.id}/index.html", "runs": [r["id"] for r in members]}


def describe(result: dict[str, Any]) -> str:
    parts = [f"{result['runs']} run{'s' if result['runs'] != 1 else ''}"]
    if result["groups"]:
        parts.append(f"{result['groups']} group{'s' if result['groups'] != 1 else ''}")
    if result["compares"]:
        parts.append(f"{result['compares']} comparison{'s' if result['compares'] != 1 else ''}")
    return ", ".join(parts)
