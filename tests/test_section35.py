"""Issue 22: the thesis's reward studies as judged sweeps (configs/sweep/section35_*.yaml,
plan.sweep.judged, scripts/section35_report.py) and the stray-cell metric of ShapeGridWorld."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatplay.envs import make_core
from flatplay.errors import FlatplayError
from plan.cli import parse as plan_parse
from plan.config import to_dict as plan_to_dict
from plan.sweep import judged as J
from plan.sweep.cli import main as sweep_main, parse
from plan.sweep.settings import expand, resolve_settings
from helpers_scripts import SHARED_MNIST

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ["section35_regularization", "section35_temperature", "section35_categories",
           "section35_rair_tangram", "section35_rair_shapegrid"]


# --- stray cells on hand-made states ---------------------------------------------------------------
def grid_state(core, cells):
    """A ShapeGridWorld state with the pixels on ``cells`` (20 (x, y) pairs), focus 0, t 0."""
    cells = np.asarray(cells, dtype=np.float64)
    assert cells.shape == (core.n_objects, 2)
    return np.concatenate([cells.reshape(-1), [0.0, 0.0]])


def test_stray_cells_by_hand():
    core = make_core("shapegrid")  # 28 x 28, 20 pixels
    stroke = [(x, 10) for x in range(2, 21)]                  # 19 neighbours in a row
    assert core.stray_cells(grid_state(core, stroke + [(27, 27)])) == 1        # one far pixel
    assert core.stray_cells(grid_state(core, stroke + [(23, 10)])) == 0        # 3 cells from the stroke's end: kept
    assert core.stray_cells(grid_state(core, stroke + [(24, 10)])) == 1        # 4 cells: stray
    assert core.stray_cells(grid_state(core, stroke + [(24, 10)]), radius=4) == 0
    # two pixels on one far cell are one lit cell, and each has the other at distance 0 only
    two = [(x, 10) for x in range(2, 20)] + [(27, 0), (27, 0)]
    assert core.stray_cells(grid_state(core, two)) == 1
    # every pixel on one cell: one lit cell with no other -> 1; pixels 3 apart: none at 3, all at 2
    assert core.stray_cells(grid_state(core, [(5, 5)] * 20)) == 1
    spaced = [(3 * (i % 5), 3 * (i // 5)) for i in range(20)]
    assert core.stray_cells(grid_state(core, spaced)) == 0
    assert core.stray_cells(grid_state(core, spaced), radius=2) == 20
    # batched: leading dimensions kept
    batch = np.stack([grid_state(core, stroke + [(27, 27)]), grid_state(core, spaced)])
    np.testing.assert_array_equal(core.stray_cells(np.stack([batch, batch])), [[1, 0], [1, 0]])
    for bad in (0, 1.5, True, "3"):
        with pytest.raises(Exception, match="radius must be an integer >= 1"):
            core.stray_cells(batch, radius=bad)


@pytest.mark.skipif(not (SHARED_MNIST / "train-images-idx3-ubyte.gz").is_file(), reason="../shared/data/mnist is not here")
def test_random_arrangements_have_stray_cells_registered_mnist_digits_almost_none():
    """The calibration of the docstring: about 7 of the 20 lit cells of a random arrangement are
    stray, about 1 of a registered MNIST digit (300 each here)."""
    core = make_core("shapegrid")
    rng = np.random.default_rng(0)
    random = core.stray_cells(core.reset(rng, 300)).mean()
    digits, _ = core.true_creations(rng, 300, source=f"mnist:{SHARED_MNIST}")
    assert 5.0 < random < 9.0
    assert core.stray_cells(digits).mean() < 2.0


# --- the sweep configs -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", STUDIES)
def test_section35_configs_parse_and_every_setting_resolves(name):
    cfg, _ = parse(["--config", str(ROOT / "configs" / "sweep" / f"{name}.yaml")])
    assert cfg.seed_list() == list(range(10))
    settings = expand(cfg)
    resolved = resolve_settings(cfg, settings, name)
    assert len(resolved) == {"section35_regularization": 9, "section35_temperature": 4, "section35_categories": 4,
                             "section35_rair_tangram": 4, "section35_rair_shapegrid": 4}[name]
    for s in settings:  # what each setting changes reaches the run's plan config
        plan = resolved[s.id]
        for key, v in s.overrides.items():
            node = plan
            for part in key.split("."):
                node = node[part]
            assert node == v, (s.id, key)
    # the setting the page calls "the demo" is the shipped demo's reward exactly
    demo = {"section35_rair_shapegrid": ("lambda", "1", "demo.yaml"), "section35_temperature": ("tau", "0.01", "demo_tangram.yaml"),
            "section35_categories": ("categories", "11", "demo_tangram.yaml")}.get(name)
    if demo:
        axis, label, base = demo
        shipped, _ = plan_parse(["--config", str(ROOT / "configs" / "plan" / base)])
        mine = next(resolved[s.id] for s in settings if s.labels[axis] == label)
        assert mine["reward"] == json.loads(json.dumps(plan_to_dict(shipped)))["reward"]
        assert mine["planner"] == json.loads(json.dumps(plan_to_dict(shipped)))["planner"]


@pytest.fixture(scope="module")
def tiny_sweeps(tmp_path_factory):
    """The five sweeps in short mode, one setting (the first value of every axis) and one seed each."""
    import os

    out = tmp_path_factory.mktemp("section35")
    old = os.environ.get("FLATPLAY_SHORT")
    os.environ["FLATPLAY_SHORT"] = "1"
    try:
        for name in STUDIES:
            cfg, _ = parse(["--config", str(ROOT / "configs" / "sweep" / f"{name}.yaml")])
            first = [{"key": a.key, "name": a.name, "values": a.values[:1]} if a.key else
                     {"name": a.name, "values": a.values[:1]} for a in cfg.axes]
            code = sweep_main(["--config", str(ROOT / "configs" / "sweep" / f"{name}.yaml"), "--out", str(out / name),
                               "--axes", json.dumps(first), "--workers", "1", "--progress", "false", "--plots", "false"])
            assert code == 0, name
    finally:
        if old is None:
            os.environ.pop("FLATPLAY_SHORT")
        else:
            os.environ["FLATPLAY_SHORT"] = old
    return out


def test_judged_entries_are_the_runs_own_verdicts(tiny_sweeps):
    cfg, _ = parse(["--config", str(ROOT / "configs" / "sweep" / "section35_rair_tangram.yaml"), "--seeds", "0"])
    cfg.axes[0].values = cfg.axes[0].values[:1]
    (entry,) = J.judged_entries(cfg, tiny_sweeps / "section35_rair_tangram")
    run = tiny_sweeps / "section35_rair_tangram" / entry["setting"] / "seed_0"
    summary = json.loads((run / "summary.json").read_text())
    steps = [json.loads(line) for line in (run / "steps.jsonl").read_text().splitlines()]
    assert entry["n"] == 1 and entry["labels"] == {"lambda": "0"}
    assert entry["n_agreed"] == int(summary["judge"]["agreed"])
    assert entry["judge_score"]["mean"] == pytest.approx(summary["judge"]["score"])
    assert entry["top_prob"]["mean"] == pytest.approx(summary["top_prob"])
    assert entry["cumulative_reward"]["mean"] == pytest.approx(sum(s["reward"] for s in steps))
    assert entry["reward_steps"] == pytest.approx([s["reward"] for s in steps])
    assert entry["compactness"]["mean"] >= 1.0 and "stray" not in entry
    table = J.entries_markdown([entry])
    assert table.splitlines()[0].startswith("| lambda | runs | agreed | fooled | judge score")
    assert "compactness" in table.splitlines()[0] and "stray" not in table
    # ShapeGridWorld entries carry stray cells, not compactness
    cfg, _ = parse(["--config", str(ROOT / "configs" / "sweep" / "section35_rair_shapegrid.yaml"), "--seeds", "0"])
    cfg.axes[0].values = cfg.axes[0].values[:1]
    (entry,) = J.judged_entries(cfg, tiny_sweeps / "section35_rair_shapegrid")
    final = json.loads((tiny_sweeps / "section35_rair_shapegrid" / entry["setting"] / "seed_0" / "summary.json")
                       .read_text())["final_state"]
    assert entry["stray"]["mean"] == make_core("shapegrid").stray_cells(np.array(final))
    with pytest.raises(FlatplayError, match="no finished runs"):
        J.entries_markdown([])


def test_best_takes_the_highest_mean_and_the_first_of_equals():
    entries = [{"labels": {"a": str(i)}, "x": {"mean": m, "lo": m, "hi": m, "n": 1}} for i, m in enumerate([0.2, 0.5, 0.5])]
    assert J.best(entries, "x")["labels"] == {"a": "1"}
    with pytest.raises(FlatplayError):
        J.best(entries, "missing")


def test_report_writes_the_page_with_every_study(tiny_sweeps, tmp_path):
    doc = tmp_path / "docs" / "section35.md"
    doc.parent.mkdir()
    doc.write_text("# old\n\n## What it shows\n\nhand-written words\n\n## Regularization\n\nold table\n")
    (tiny_sweeps / "section35_timing.jsonl").write_text(
        json.dumps({"study": "section35_temperature", "played": 6, "seconds": 120, "workers": 2,
                    "executor": "local", "at": "2026-12-20T00:00:00Z"}) + "\n")
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "section35_report.py"), "--sweeps", str(tiny_sweeps),
                           "--noise", str(tmp_path / "missing"), "--doc", str(doc)],
                          capture_output=True, text=True, env={"PATH": "/usr/bin:/bin", "FLATPLAY_SHORT": "1",
                                                               "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr
    text = doc.read_text()
    assert "hand-written words" in text and "old table" not in text
    assert "## What the thesis found / what we find" in text
    for heading in ("Regularization strengths", "Temperature tau", "The number of categories", "RaIR weight lambda on Tangram",
                    "RaIR weight lambda on ShapeGridWorld", "Wall time on this machine"):
        assert f"## {heading}" in text
    assert "| section35_temperature | 6 | 2.0 min | 0.050 | 2 local | - |" in text
    for tag in ("regularization", "temperature", "categories", "rair_tangram", "rair_shapegrid"):
        for suffix in ("", "_steps", "_montage"):
            png = doc.parent / f"section35_{tag}{suffix}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    # no sweep output at all: one line, exit 2, nothing written
    empty = tmp_path / "none"
    empty.mkdir()
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "section35_report.py"), "--sweeps", str(empty),
                           "--doc", str(tmp_path / "new.md")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0 and "no finished sweep runs" in proc.stderr
    assert not (tmp_path / "new.md").exists()
