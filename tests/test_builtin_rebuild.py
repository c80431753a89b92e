"""Shipped models are rebuildable from the code as it is (issue 16).

``-m rebuild`` (a separate CI step; minutes): ``scripts/make_builtin.sh --check`` retrains every
builtin model from its committed config into a temporary folder and checks each rebuild against
what ``flatplay/scorers/builtin/builds.json`` promises (issue 23): on the CPU and library versions a
shipped file was built with, the rebuild equals ``flatplay/scorers/builtin/NAME.safetensors`` byte
for byte (weights and metadata); on another CPU its outputs agree with the shipped model's within the
measured cross-CPU bound. Training is deterministic (one torch thread, seeded generators,
deterministic algorithms) and the CPU's math is pinned to AVX2 code paths (scripts/builtin_lib.sh). The unmarked tests check that every builtin has its config and that
``flatplay train`` with ``trainer.deterministic`` pins what the rebuild relies on: two runs from two
torch thread counts write the same weights, one checkpoint file (last.ckpt links to it), and the
run directory and checkpoint path are printed.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from flatplay.scorers import BUILTIN_DIR, builtin_names
from helpers_data import write_tiny_mnist

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
import builtin_compare  # noqa: E402  (scripts/builtin_compare.py: builds.json, check, verdict)


# builtins made in two stages by scripts/make_tangram.sh (make_builtin.sh calls it): name -> config
TWO_STAGE = {"tangram-base": "tangram_base.yaml", "tangram": "tangram_builtin.yaml"}


def test_every_builtin_model_has_a_committed_config():
    assert builtin_names(), "no builtin models shipped"
    for name in builtin_names():
        config = TWO_STAGE.get(name, f"{name}_builtin.yaml")
        assert (ROOT / "configs" / "train" / config).is_file(), name
        if name in TWO_STAGE:
            assert f"configs/train/{config}" in (ROOT / "scripts" / "make_tangram.sh").read_text(), name


def _train(folder, out):
    from flatplay.cli import main

    return main(["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
                 f"--data.source=mnist:{folder}", "--data.val_random=10", "--data.random_size=20",
                 "--data.batch_size=16", "--trainer.max_epochs=2", "--trainer.deterministic=true",
                 "--seed_everything=0", f"--trainer.logger.init_args.save_dir={out}",
                 "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false"])


def test_deterministic_training_ignores_the_thread_count_and_keeps_one_checkpoint(tmp_path, capsys):
    from safetensors.torch import load_file

    from flatplay.cli import main

    write_tiny_mnist(tmp_path / "mnist", n=60)
    before = torch.get_num_threads()
    try:
        exports = []
        for threads in (2, 1):
            torch.set_num_threads(threads)  # as if OMP_NUM_THREADS differed
            out = tmp_path / f"run{threads}"
            assert _train(tmp_path / "mnist", out) == 0
            assert torch.get_num_threads() == 1  # trainer.deterministic pinned it
            printed = capsys.readouterr().out
            run_dir = out / "lightning_logs" / "version_0"
            assert f"flatplay train: run directory {run_dir}" in printed
            ckpts = run_dir / "checkpoints"
            (saved,) = [p for p in ckpts.iterdir() if not p.is_symlink()]  # one file written...
            assert (ckpts / "last.ckpt").is_symlink() and (ckpts / "last.ckpt").resolve() == saved.resolve()
            assert f"flatplay train: checkpoint {ckpts / 'last.ckpt'} -> {saved.name}" in printed
            assert main(["export", str(ckpts / "last.ckpt"), str(out / "m.safetensors")]) == 0
            exports.append(out / "m.safetensors")
    finally:
        torch.set_num_threads(before)
    a, b = (load_file(str(p)) for p in exports)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_every_shipped_builtin_is_the_file_builds_json_records():
    import hashlib

    builds = json.loads((BUILTIN_DIR / "builds.json").read_text())
    assert set(builds["models"]) == set(builtin_names())
    for name, build in builds["models"].items():
        data = (BUILTIN_DIR / f"{name}.safetensors").read_bytes()
        assert build["sha256"] == hashlib.sha256(data).hexdigest() and build["bytes"] == len(data), name
        if build["cpu"] is None:  # a file built before builds.json: says so, and promises only the bound
            assert "not recorded" in build["note"] and build["math"] is None, name
            continue
        assert build["math"]["ATEN_CPU_CAPABILITY"] == "avx2" and build["math"]["MKL_CBWR"] == "AVX2", name
        assert build["cpu"].get("vendor_id") and build["versions"]["torch"], name
    for env in ("shapegrid", "tangram"):
        assert set(builds["cross_cpu_bounds"][env]) >= {"labelled_agree_min", "labelled_mean_max", "random_mean_max"}


BOUNDS = {"labelled_agree_min": 0.98, "labelled_mean_max": 0.005, "random_mean_max": 0.002}
CLOSE = {"labelled": {"max": 0.05, "mean": 0.0017, "agree": 0.997}, "random": {"max": 0.02, "mean": 0.0005, "agree": 0.96}}


def test_a_rebuild_passes_byte_identical_anywhere_and_within_the_bound_only_on_another_cpu():
    verdict = builtin_compare.verdict
    assert verdict(True, True, None, None) == (True, "identical")
    assert verdict(True, False, None, None)[0]
    # on the CPU it was built with, byte identity is the promise: close outputs are not enough
    ok, why = verdict(False, True, CLOSE, BOUNDS)
    assert not ok and "byte for byte" in why
    # on another CPU: within the bound passes and says what is promised ...
    ok, why = verdict(False, False, CLOSE, BOUNDS)
    assert ok and "only on the CPU it was built with" in why
    # ... each bound on its own fails it, and says which
    for part, key, value, word in [("labelled", "agree", 0.97, "agreement"), ("labelled", "mean", 0.006, "labelled mean"),
                                   ("random", "mean", 0.0021, "random mean")]:
        numbers = {k: dict(v) for k, v in CLOSE.items()}
        numbers[part][key] = value
        ok, why = verdict(False, False, numbers, BOUNDS)
        assert not ok and word in why, (part, key)
    assert not verdict(False, False, CLOSE, None)[0]  # no bound recorded: no promise to keep
    ok, why = verdict(False, False, None, BOUNDS)  # outputs not comparable (other categories)
    assert not ok and "cannot be compared" in why


def test_a_rebuild_with_other_categories_is_reported_not_compared(tmp_path, capsys):
    """A rebuild whose categories differ from the shipped file's (a figure added to the library, a
    digit dropped) is reported in one line, with no numbers, so the check fails it instead of
    crashing on probabilities of different widths."""
    from helpers_clip import make_tiny_flatnet_export

    old = make_tiny_flatnet_export(tmp_path / "old.safetensors")
    new = make_tiny_flatnet_export(tmp_path / "new.safetensors", categories=tuple("012345678"))
    env, numbers = builtin_compare.diff(str(new), str(old))
    assert env == "shapegrid" and numbers is None
    out = capsys.readouterr().out
    assert "categories" in out and "no outputs to compare" in out and len(out.strip().splitlines()) == 1


def test_this_build_names_the_cpu_the_versions_and_the_pins(monkeypatch):
    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "avx2")
    build = builtin_compare.this_build()
    assert build["math"]["ATEN_CPU_CAPABILITY"] == "avx2"
    assert build["versions"]["torch"] == torch.__version__
    assert build["cpu"]["machine"]


def test_the_rebuild_script_pins_the_cpu_math_before_python_starts():
    out = subprocess.run(["bash", "-c", "set -euo pipefail; source scripts/builtin_lib.sh; "
                          f"{sys.executable} -c 'import torch; print(torch.backends.cpu.get_cpu_capability())'; "
                          "echo $MKL_CBWR $ONEDNN_MAX_CPU_ISA $OMP_NUM_THREADS"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    # ATen runs AVX2 kernels even where the CPU has AVX-512 (a CPU without AVX2 gets its default ones)
    assert out[0] in ("AVX2", "DEFAULT") and out[1:] == ["AVX2", "AVX2", "1"]


@pytest.mark.rebuild
def test_every_builtin_model_rebuilds_as_builds_json_promises(tmp_path):
    proc = subprocess.run(["bash", "scripts/make_builtin.sh", "--check", "--out", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, env={**os.environ, "PY": sys.executable})
    log = "\n".join(line for line in proc.stdout.splitlines() if line.startswith(("builtin", "held-out", "  ")))
    builds = json.loads((BUILTIN_DIR / "builds.json").read_text())["models"]
    here = builtin_compare.this_build()
    for name in builtin_names():
        rebuilt = tmp_path / f"{name}.safetensors"
        assert rebuilt.is_file(), f"builtin:{name} was not rebuilt:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
        if builds[name]["cpu"] == here["cpu"] and builds[name]["versions"] == here["versions"]:  # never for None
            assert rebuilt.read_bytes() == (BUILTIN_DIR / f"{name}.safetensors").read_bytes(), log
    assert proc.returncode == 0, log
