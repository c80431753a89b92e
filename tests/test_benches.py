"""Every benchmark script under tests/bench runs in its tiny mode (``FLATPLAY_BENCH_TINY=1``) and
writes numbers that hold together, so the scripts cannot rot (issue 15). No wall-clock thresholds:
the checks are on what the numbers must satisfy whatever the machine (shares in [0, 1], the same
steps on every planning path, FLOP counts of the real architectures)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent / "bench"
REPO = BENCH.parents[1]


def run_bench(script: str, tmp_path: Path, *args: str) -> dict:
    out = tmp_path / f"{Path(script).stem}.json"
    env = {**os.environ, "FLATPLAY_BENCH_TINY": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(BENCH / script), *args, "--json", str(out)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return json.loads(out.read_text())


def test_every_bench_script_is_covered_here():
    scripts = {p.name for p in BENCH.glob("*.py")} - {"timing.py"}  # timing.py is the shared timer
    assert scripts == {"render.py", "rair.py", "scorers.py", "plan.py", "gpu.py", "flatnet_regularization.py",
                       "sweep.py", "judge_templates.py"}


def test_render_bench(tmp_path):
    out = run_bench("render.py", tmp_path)
    assert out["n"] == 32 and set(out["results"]) == {"shapegrid", "tangram"}
    for rows in out["results"].values():
        assert all(r["ours"] > 0 and r["baseline"] > 0 for r in rows)
        assert rows[0]["pixel_agreement"] > 0.9  # our batched renderer draws what the OpenCV loop draws


def test_rair_bench(tmp_path):
    out = run_bench("rair.py", tmp_path)  # the script itself asserts vectorised == per-state loop
    assert [(r["P"], r["H"], r["n"]) for r in out["rows"]] == [(4, 3, 20), (3, 2, 23)]


def test_scorers_bench(tmp_path):
    out = run_bench("scorers.py", tmp_path)
    assert {m["model"] for m in out["models"]} == {"compact", "flatplay-bench-tiny"}
    assert all(m["images_per_s"] > 0 for m in out["models"])
    assert [p["what"] for p in out["preprocess"]] == ["preprocess 224px -> 224", "preprocess 256px -> 224"]


def test_scorers_bench_flatnets_times_single_networks_and_ensembles(tmp_path):
    out = run_bench("scorers.py", tmp_path, "--flatnets")
    rows = out["flatnets"]
    assert [r["model"] for r in rows] == ["compact", "compact-half", "compact-framed", "3 x compact-half", "3 x compact"]
    assert rows[0]["time_vs_compact"] == 1.0 and all(r["states_per_s"] > 0 and r["n"] == 16 for r in rows)


def test_plan_bench_times_four_paths_that_play_the_same_steps(tmp_path):
    out = run_bench("plan.py", tmp_path, "--paths", "new,serial,old,ahead")
    assert out["tiny"] and out["same_steps"] and set(out["paths"]) == {"new", "serial", "old", "ahead"}
    assert {"speedup_vs_serial_wall", "speedup_vs_old_wall", "speedup_vs_ahead_wall"} <= set(out)
    for path in out["paths"].values():
        assert 0.0 <= path["non_scorer_share"] <= 1.0 and 0.0 <= path["non_scorer_cpu_share"] <= 1.0
        assert 0.0 < path["unique_share"] <= 1.0
        assert path["model_seconds_per_step"] > 0
    assert out["paths"]["new"]["split_seconds_per_step"]["render"] == 0.0  # the grid flatnet reads states
    assert out["paths"]["old"]["split_seconds_per_step"]["render"] > 0.0


@pytest.mark.filterwarnings("ignore")
def test_gpu_bench_runs_its_parts_on_the_cpu(tmp_path):
    out = run_bench("gpu.py", tmp_path)
    # the FLOPs the peak fractions use: ViT-L/14 at 224 px is the 162 GFLOP of issue 15
    assert out["flops_per_image"]["ViT-L-14"] == pytest.approx(162.0e9, rel=0.005)
    assert out["flops_per_image"]["ViT-B-32"] == pytest.approx(8.82e9, rel=0.005)
    assert set(out["render_images_per_s_one_thread"]) == {"tangram", "shapegrid"}
    assert {(r["model"], r["precision"]) for r in out["models"]} == {("flatplay-bench-tiny", "fp32"),
                                                                     ("flatplay-bench-tiny", "bf16")}
    assert not any("error" in r for r in out["models"])
    play = out["free_play"]
    assert set(play) >= {"new", "serial", "new_again", "overlap_speedup"} and play["new"]["evaluations_per_step"] > 0


def test_gpu_bench_keeps_going_when_one_precision_fails(monkeypatch, capsys):
    """On a GPU a precision can fail (out of memory, an op without a bf16 kernel): it becomes a row
    with its error and the other precisions are still measured."""
    from helpers_scripts import load_script

    gpu = load_script("tests/bench/gpu.py")

    def rate(model, dev, precision, images, flops, peaks, min_seconds):
        if precision == "bf16":
            raise RuntimeError("CUDA out of memory. Tried to allocate 2.00 GiB\nmore lines")
        return {"model": model, "precision": precision, "batch": len(images), "images_per_s_model": 10.0,
                "images_per_s_scorer": 5.0, "tflops_model": 1.0, "peak_fraction_model": None,
                "peak_fraction_scorer": None}

    monkeypatch.setattr(gpu, "_model_rate", rate)
    rows = gpu.model_rates("ViT-B-32", "cpu", ("fp32", "bf16"), 2, 1e9, {}, 0.0)
    assert [r["precision"] for r in rows] == ["fp32", "bf16"] and "error" not in rows[0]
    assert rows[1]["error"].startswith("RuntimeError: CUDA out of memory")
    gpu.print_rates(rows, {})
    out = capsys.readouterr().out
    assert "ViT-B-32 bf16: failed: RuntimeError: CUDA out of memory. Tried to allocate 2.00 GiB\n" in out
    assert out.count("failed") == 2  # the line when it happened and the table's row, one line each


def test_flatnet_regularization_bench(tmp_path):
    out = run_bench("flatnet_regularization.py", tmp_path)
    assert out["epochs"] == 1 and set(out["results"]) == {"lambda=0", "lambda=0.6, R=10000"}
    assert all(0.0 <= r["tp_acc"] <= 1.0 for r in out["results"].values())


def test_judge_templates_bench(tmp_path):
    out = run_bench("judge_templates.py", tmp_path)  # the script itself asserts cache file == build
    assert out["tiny"] and out["source"] == "digits:train" and out["templates"] == 1438
    assert [r["path"] for r in out["rows"]] == ["old build", "now, build", "now, cache"]
    assert all(r["seconds"] > 0 for r in out["rows"]) and 0.0 <= out["old_differing_share"] < 0.05


def test_sweep_bench(tmp_path):
    out = run_bench("sweep.py", tmp_path, "--tiny", "--no-ray", "--runs", "2", "--steps", "2")
    assert out  # the script asserts that every run of the sweep wrote its row


def test_the_prepared_gpu_check_runs_every_step(tmp_path):
    """scripts/gpu_check.sh (the one command for a lent CUDA machine) in its tiny mode, with the CPU
    standing in for cuda: every step runs and exits 0, and its outputs are where it says."""
    env = {**os.environ, "OUT": str(tmp_path / "out"), "GPU_CHECK_DEVICE": "cpu", "OMP_NUM_THREADS": "1",
           "PY": sys.executable}
    proc = subprocess.run(["bash", "scripts/gpu_check.sh", "--tiny"], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    log = (tmp_path / "out" / "log.txt").read_text()
    steps = [line for line in log.splitlines() if line.startswith("== ") and ": exit " in line]
    assert [s.split(": exit ")[0] for s in steps] == ["== device", "== tests/bench/gpu.py",
                                                      "== flatplay score --device cpu", "== flatplay plan on cpu"]
    assert all(": exit 0," in s for s in steps)
    assert json.loads((tmp_path / "out" / "gpu.json").read_text())["tiny"] is True
    assert (tmp_path / "out" / "plan_cpu" / "summary.json").is_file()
    bad = subprocess.run(["bash", "scripts/gpu_check.sh", "--bogus"], cwd=REPO, capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "unknown argument --bogus" in bad.stderr
