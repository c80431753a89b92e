"""Shipped models are rebuildable from the code as it is (issue 16).

``-m rebuild`` (a separate CI step; minutes): ``scripts/make_builtin.sh --check`` retrains every
builtin model from its committed config into a temporary folder, and each rebuild must equal the
shipped ``flatplay/scorers/builtin/NAME.safetensors`` byte for byte: weights and metadata. That
proves the shipped file is what the committed code and config produce on this machine kind (CPU,
the pinned torch build; training is deterministic: one torch thread, seeded generators,
deterministic algorithms). The unmarked tests check that every builtin has its config and that
``flatplay train`` with ``trainer.deterministic`` pins what the rebuild relies on: two runs from two
torch thread counts write the same weights, one checkpoint file (last.ckpt links to it), and the
run directory and checkpoint path are printed.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from flatplay.scorers import BUILTIN_DIR, builtin_names
from helpers_data import write_tiny_mnist

ROOT = Path(__file__).resolve().parent.parent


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


@pytest.mark.rebuild
def test_every_builtin_model_rebuilds_byte_for_byte(tmp_path):
    proc = subprocess.run(["bash", "scripts/make_builtin.sh", "--check", "--out", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, env={**os.environ, "PY": sys.executable})
    log = "\n".join(line for line in proc.stdout.splitlines() if line.startswith(("builtin", "held-out", "  ")))
    for name in builtin_names():
        rebuilt = tmp_path / f"{name}.safetensors"
        assert rebuilt.is_file(), f"builtin:{name} was not rebuilt:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
        assert rebuilt.read_bytes() == (BUILTIN_DIR / f"{name}.safetensors").read_bytes(), log
    assert proc.returncode == 0, log
