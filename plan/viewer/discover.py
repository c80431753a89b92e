"""Finding what a viewer site shows: run directories, ``--seeds`` folders, sweeps and compare outputs.

What counts as what (docs/INTERFACES.md "Planner and run directories"):

- a *run directory* holds ``config.yaml`` and ``summary.json`` (a finished run) or ``steps.jsonl``
  (a run still going or interrupted);
- a *seeds folder* holds ``aggregate.json`` and ``seed_<k>/`` run directories (``flatplay plan --seeds``);
- a *sweep* holds ``sweep.csv`` and ``<setting id>/seed_<k>/`` run directories (``flatplay sweep``);
- a *compare output* holds ``metrics.json`` or ``metrics.csv`` (``flatplay compare``).

Folders are walked from each given DIR down (hidden folders, ``resume_cache/`` and sites written by
``flatplay view`` are skipped). Labels are paths relative to the parent of the DIR given, so that
nothing of the writing machine's absolute paths reaches a page.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from flatplay.errors import ConfigError
from flatplay.runs import SUMMARY, is_run_dir

SITE_MARKER = ".flatplay-view"  # written into every site; a folder holding it is never read as input
MAX_DEPTH = 6
SEED_DIR = re.compile(r"^seed_(\d+)$")


@dataclass
class Run:
    """One run directory. ``group``: the label of the seeds folder or sweep it belongs to (or None);
    ``setting``: the sweep setting id (the folder name under the sweep); ``seed`` from ``seed_<k>``."""

    path: Path
    label: str
    group: str | None = None
    group_kind: str | None = None  # "seeds" | "sweep"
    setting: str | None = None
    seed: int | None = None
    complete: bool = True
    id: str = ""


@dataclass
class Group:
    """A seeds folder or a sweep: its label, kind and its runs' labels."""

    path: Path
    label: str
    kind: str  # "seeds" | "sweep"
    runs: list[str] = field(default_factory=list)
    id: str = ""


@dataclass
class Compare:
    path: Path
    label: str
    id: str = ""


@dataclass
class Found:
    runs: list[Run] = field(default_factory=list)
    groups: list[Group] = field(default_factory=list)
    compares: list[Compare] = field(default_factory=list)
    problems: list[tuple[str, str]] = field(default_factory=list)  # (run name, what could not be read)

    def empty(self) -> bool:
        return not (self.runs or self.compares)


def is_run(d: Path) -> bool:
    return is_run_dir(d)


def is_compare(d: Path) -> bool:
    return (d / "metrics.json").is_file() or (d / "metrics.csv").is_file()


def is_site(d: Path) -> bool:
    return (d / SITE_MARKER).is_file()


def discover(dirs: list[str | Path], skip: Path | None = None) -> Found:
    """Everything the given folders hold; refuses (one line) a missing folder or one that holds nothing.

    ``skip``: a folder never to read (the site being written, when it lies inside an input).
    """
    found = Found()
    if not dirs:
        raise ConfigError("flatplay view needs at least one DIR (a run directory, a --seeds folder, a sweep "
                          "or a compare output)")
    for given in dirs:
        root = Path(given)
        if not root.exists():
            raise ConfigError(f"{given}: no such folder")
        if not root.is_dir():
            raise ConfigError(f"{given} is a file; give a run directory, a --seeds folder, a sweep or a "
                              f"compare output")
        resolved = root.resolve()
        base = resolved.name or "root"
        before = len(found.runs) + len(found.compares)
        _walk(resolved, base, found, None, 0, skip.resolve() if skip else None)
        if len(found.runs) + len(found.compares) == before:
            raise ConfigError(f"{given} holds no runs: no run directory (config.yaml with summary.json or "
                              f"steps.jsonl), --seeds folder, sweep or compare output (metrics.json) in it")
    _assign_ids(found)
    return found


def _walk(d: Path, label: str, found: Found, group: Group | None, depth: int, skip: Path | None) -> None:
    if skip is not None and d == skip:
        return
    if is_site(d):
        return
    if is_run(d):
        run = Run(path=d, label=label, complete=(d / SUMMARY).is_file())
        m = SEED_DIR.match(d.name)
        if m:
            run.seed = int(m.group(1))
        if group is not None:
            run.group, run.group_kind = group.label, group.kind
            if group.kind == "sweep":
                rel = d.relative_to(group.path).parts
                run.setting = rel[0] if len(rel) > 1 else None
            group.runs.append(label)
        found.runs.append(run)
        return
    if is_compare(d):
        found.compares.append(Compare(path=d, label=label))
        return
    if depth >= MAX_DEPTH:
        return
    if group is None and (d / "sweep.csv").is_file():
        group = Group(path=d, label=label, kind="sweep")
        found.groups.append(group)
    elif group is None and (d / "aggregate.json").is_file():
        group = Group(path=d, label=label, kind="seeds")
        found.groups.append(group)
    try:
        children = sorted((c for c in d.iterdir() if c.is_dir() and not c.name.startswith(".")),
                          key=lambda c: _natural(c.name))
    except PermissionError:
        return
    for child in children:
        if child.name == "resume_cache":
            continue
        _walk(child, f"{label}/{child.name}", found, group, depth + 1, skip)


def _natural(name: str) -> list:
    """Sort key that puts seed_2 before seed_10."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def slug(label: str) -> str:
    text = re.sub(r"[^A-Za-z0-9._-]+", "-", label).strip("-.")
    return text[:80] or "x"


def _assign_ids(found: Found) -> None:
    """File-system-safe unique ids (folder names inside the site) from the labels."""
    for items in (found.runs, found.groups, found.compares):
        seen: set[str] = set()
        for item in items:
            base = slug(item.label)
            ident, k = base, 2
            while ident in seen:
                ident, k = f"{base}-{k}", k + 1
            seen.add(ident)
            item.id = ident
