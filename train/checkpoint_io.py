"""Checkpoint files written atomically (flatplay.atomic) and read without executing code.

:func:`read_training_checkpoint` is what ``flatplay train --ckpt_path`` reads, checked before
anything is trained or written (:class:`train.lightning_cli.TrainCLI`): a missing, empty,
truncated, damaged or hostile file, or one that is not a Lightning training checkpoint, is one
line. The checked checkpoint is handed to Lightning through :meth:`AtomicCheckpointIO.preload`, so
the file is read once more only by Lightning's own hyperparameter look-up.
"""

from __future__ import annotations

import os
from typing import Any

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from flatplay.atomic import atomic_path
from flatplay.errors import FlatplayError
from flatplay.scorers.checkpoint import check_same_shapes, parse_metadata, safe_torch_load, validate_meta

# ckpt_path values Lightning resolves itself (not file names)
SPECIAL_CKPT_PATHS = ("last", "best", "hpc", "registry")
# what Lightning needs to resume a fit, by key and type (weights-only checkpoints lack optimizer_states)
_FIT_KEYS = {"epoch": int, "global_step": int, "state_dict": dict, "optimizer_states": list, "loops": dict,
             "pytorch-lightning_version": str}


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning's torch checkpoint IO, but a checkpoint file is replaced in one step (a crash leaves
    the old file), and loading goes through :func:`flatplay.scorers.checkpoint.safe_torch_load`
    (``weights_only=True`` after the archive checks; docs/INTERFACES.md)."""

    def __init__(self) -> None:
        super().__init__()
        self._preloaded: dict[str, dict[str, Any]] = {}

    def preload(self, path: str | os.PathLike, checkpoint: dict[str, Any]) -> None:
        """Hand Lightning the already checked ``checkpoint`` of ``path`` (used once)."""
        self._preloaded[os.path.realpath(path)] = checkpoint

    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options: Any | None = None) -> None:
        with atomic_path(path) as tmp:
            torch.save(checkpoint, tmp)

    def load_checkpoint(self, path, map_location: Any | None = None, weights_only: bool | None = None) -> dict[str, Any]:
        checkpoint = self._preloaded.pop(os.path.realpath(path), None)
        return checkpoint if checkpoint is not None else safe_torch_load(path)


def read_training_checkpoint(path: str | os.PathLike, subcommand: str = "fit") -> dict[str, Any]:
    """The Lightning checkpoint ``path`` for ``--ckpt_path``, checked: readable without running code
    (:func:`safe_torch_load`), its flatplay metadata valid, and for ``fit`` everything Lightning needs
    to resume (epoch, step, weights, optimizer and loop states). One-line FlatplayErrors."""
    what = f"--ckpt_path {path}"
    try:
        ckpt = safe_torch_load(path)
    except FlatplayError as e:
        raise FlatplayError(f"--ckpt_path: {e}") from None
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        raise FlatplayError(f"{what}: not a Lightning checkpoint written by flatplay train (no state_dict)")
    bad = next((k for k, v in ckpt["state_dict"].items() if not isinstance(v, torch.Tensor)), None)
    if bad is not None:
        raise FlatplayError(f"{what}: damaged, its state_dict entry {str(bad)[:80]!r} is not a tensor")
    if subcommand == "fit":
        for key, kind in _FIT_KEYS.items():
            if not isinstance(ckpt.get(key), kind) or isinstance(ckpt.get(key), bool):
                raise FlatplayError(f"{what}: cannot resume training from it ({key!r} is missing or not a "
                                    f"{kind.__name__}; a weights-only checkpoint or not written by flatplay train)")
        if ckpt["epoch"] < 0 or ckpt["global_step"] < 0:
            raise FlatplayError(f"{what}: impossible epoch {ckpt['epoch']} / global_step {ckpt['global_step']}")
    if "flatplay" in ckpt:
        ckpt["flatplay"] = validate_meta(parse_metadata(ckpt["flatplay"], path), what)
    return ckpt


def check_resume_fits(module: torch.nn.Module, checkpoint: dict[str, Any]) -> None:
    """Refuse a checkpoint whose weights do not have this module's names and shapes (one line, before
    Lightning's strict ``load_state_dict`` would raise its multi-line error); called from the
    modules' ``on_load_checkpoint``."""
    check_same_shapes(module.state_dict(), checkpoint.get("state_dict") or {},
                      "--ckpt_path: its weights do not fit this model (another architecture, input size or number "
                      "of classes)")
