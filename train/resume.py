"""Bit-identical resume of ``flatplay train fit --ckpt_path``: every random stream training draws from
is saved in the checkpoint and restored from it.

An uninterrupted run of N epochs and a run of N/2 epochs resumed for the other N/2 give the same
weights (on the CPU, tests/test_train_resume.py) because two streams continue where they stopped
instead of starting again from their seeds:

* the training shuffle (:class:`SeededShuffle`): the DataModule's ``torch.Generator``, seeded once
  with ``data.seed`` on first use; each epoch's permutation (and the DataLoader's worker base seed)
  is drawn from it. Its state is the DataModule's ``state_dict``, which Lightning stores in every
  checkpoint and hands back to ``load_state_dict`` on resume. (Before, every ``fit`` made a new
  generator from the seed, so a resumed run replayed the first epochs' order.)
* the global generators (:class:`RngStateCallback`): torch's CPU (and CUDA) generator, NumPy's and
  Python's, which dropout and the validation loaders draw from, saved as the callback's state.

An uninterrupted run draws exactly what it drew before (one generator, seeded once), so its weights
are unchanged. Checkpoints written mid-epoch (``every_n_train_steps``) resume as Lightning resumes
them, which is not bit-identical.
"""

from __future__ import annotations

import random
from typing import Any

import lightning as L
import numpy as np
import torch

from flatplay.errors import FlatplayError


class SeededShuffle:
    """Mixin for a LightningDataModule with ``hparams.seed``: :meth:`shuffle_generator` is the one
    generator its training loader shuffles with, and its state travels in checkpoints."""

    def shuffle_generator(self) -> torch.Generator:
        """The training shuffle's generator (made and seeded with ``hparams.seed`` on first use)."""
        generator = getattr(self, "_shuffle_generator", None)
        if generator is None:
            generator = torch.Generator().manual_seed(int(self.hparams.seed))
            self._shuffle_generator = generator
        return generator

    def state_dict(self) -> dict[str, Any]:
        return {"shuffle_generator": self.shuffle_generator().get_state()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        state = state_dict.get("shuffle_generator") if isinstance(state_dict, dict) else None
        if not isinstance(state, torch.Tensor) or state.dtype != torch.uint8:
            raise FlatplayError("--ckpt_path: the checkpoint's data state has no shuffle generator state")
        try:
            self.shuffle_generator().set_state(state)
        except RuntimeError as e:
            raise FlatplayError(f"--ckpt_path: the checkpoint's shuffle generator state is damaged ({e})") from None


class RngStateCallback(L.Callback):
    """Saves torch's, NumPy's and Python's global generator states in each checkpoint and restores
    them on resume (the draws of dropout and of the validation loaders continue where they stopped)."""

    def state_dict(self) -> dict[str, Any]:
        kind, keys, pos, has_gauss, cached = np.random.get_state()
        state = {"torch": torch.get_rng_state(), "numpy": [kind, torch.from_numpy(keys.astype(np.int64)), int(pos),
                                                           int(has_gauss), float(cached)],
                 "python": _plain(random.getstate())}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["torch.cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        try:
            torch.set_rng_state(state_dict["torch"])
            kind, keys, pos, has_gauss, cached = state_dict["numpy"]
            np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
            random.setstate(_tuples(state_dict["python"]))
            if "torch.cuda" in state_dict and torch.cuda.is_available():
                torch.cuda.set_rng_state_all(state_dict["torch.cuda"])
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise FlatplayError(f"--ckpt_path: the checkpoint's random generator states are damaged "
                                f"({type(e).__name__}: {str(e)[:120]})") from None


def _plain(value: Any) -> Any:
    """Python's generator state with lists for tuples (what ``torch.load(weights_only=True)`` reads back)."""
    return [_plain(v) for v in value] if isinstance(value, (tuple, list)) else value


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value
