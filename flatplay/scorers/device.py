"""Where a scorer's network runs: one chunked inference loop for every scorer kind (issue 15).

:class:`Runner` takes host inputs in chunks of ``batch_size`` and runs them through a network:

* everywhere: ``torch.inference_mode``; the network and its 4-D inputs in ``channels_last``
  (oneDNN's NHWC convolutions on a CPU, cuDNN's tensor-core layout on a GPU);
* on CUDA: every chunk is staged in pinned host memory (:func:`stage`, PyTorch's caching host
  allocator) and copied with ``non_blocking=True``; bf16/fp16 run under ``torch.autocast``; the
  outputs stay on the device until one ``torch.cat(...).cpu()`` after the last chunk, the only
  host synchronisation of the loop (so the host prepares chunk k+1 while the GPU runs chunk k);
* on a CPU the loop does exactly what the scorers did before (each chunk's result comes back as
  it is made), so CPU results are unchanged bit for bit;
* ``compile=True`` wraps the forward in ``torch.compile`` (first calls compile; off by default).

``batch_size="auto"`` (:func:`resolve_batch_size`): 256 on a CPU; on CUDA the largest batch
whose activations fit in :data:`AUTO_MEMORY_FRACTION` of the free device memory, measured by
running the network once on a probe batch (:func:`auto_batch_size`).
"""

from __future__ import annotations

import contextlib
from typing import Any, Callable, Iterable

import numpy as np
import torch

from flatplay.errors import ConfigError

AUTO = "auto"
CPU_BATCH = 256  # what batch_size="auto" means on a CPU (the scorers' default)
AUTO_MEMORY_FRACTION = 0.6  # share of the free device memory that "auto" lets activations use
AUTO_LIMIT = 512  # the largest batch "auto" picks (ViT-L/14 saturates an H100 well below it; smaller
# batches let TotalReward draw the next chunk while the device runs this one)
AUTO_PROBE = 16  # the probe batch


def check_batch_size(batch_size: Any) -> int | str:
    """``batch_size`` if it is a positive integer or ``"auto"``, else a one-line ConfigError."""
    if batch_size == AUTO:
        return AUTO
    if not (isinstance(batch_size, (int, np.integer)) and not isinstance(batch_size, bool) and batch_size >= 1):
        raise ConfigError(f"batch_size: expected a positive integer or 'auto', got {batch_size!r}")
    return int(batch_size)


def low_precision(device: torch.device, dtype: torch.dtype) -> contextlib.AbstractContextManager:
    """``torch.autocast`` to ``dtype`` on CUDA for bf16/fp16 (the weights are already in ``dtype``;
    autocast also runs the ops that would otherwise compute in fp32 in it); nothing on a CPU,
    where the low-precision weights and inputs alone decide (unchanged CPU results)."""
    if device.type == "cuda" and dtype in (torch.bfloat16, torch.float16):
        return torch.autocast("cuda", dtype=dtype)
    return contextlib.nullcontext()


def stage(x: torch.Tensor, device: torch.device) -> torch.Tensor:
    """A host tensor on ``device``: on CUDA through pinned memory with a non-blocking copy (the
    host returns at once; PyTorch's caching host allocator keeps the pinned block alive until the
    copy is done), on a CPU unchanged."""
    if device.type != "cuda":
        return x
    if x.device.type == "cpu":
        x = x.pin_memory()
    return x.to(device, non_blocking=True)


class CudaMemory:
    """What :func:`auto_batch_size` reads of a CUDA device's memory (tests pass a stand-in)."""

    def __init__(self, device: torch.device):
        self.device = device

    def free(self) -> int:
        """Bytes free on the device plus what PyTorch's caching allocator holds unused."""
        cached = torch.cuda.memory_reserved(self.device) - torch.cuda.memory_allocated(self.device)
        return int(torch.cuda.mem_get_info(self.device)[0] + cached)

    def allocated(self) -> int:
        return int(torch.cuda.memory_allocated(self.device))

    def peak(self) -> int:
        return int(torch.cuda.max_memory_allocated(self.device))

    def reset_peak(self) -> None:
        torch.cuda.reset_peak_memory_stats(self.device)


def auto_batch_size(run: Callable[[int], Any], memory: Any, *, fraction: float = AUTO_MEMORY_FRACTION,
                    limit: int = AUTO_LIMIT, probe: int = AUTO_PROBE, multiple: int = 8) -> int:
    """The largest batch (a multiple of ``multiple``, between ``multiple`` and ``limit``) whose
    activations fit in ``fraction`` of the free device memory. ``run(b)`` runs the network on a
    batch of ``b`` and waits for it; the bytes one item needs are the peak allocation during a
    probe batch over what was allocated before it. ``memory``: :class:`CudaMemory` or a stand-in
    with ``free()``, ``allocated()``, ``peak()``, ``reset_peak()``."""
    memory.reset_peak()
    before = memory.allocated()
    run(probe)
    per_item = max((memory.peak() - before) / probe, 1.0)
    fit = int(fraction * memory.free() / per_item)
    return int(max(multiple, min(limit, fit // multiple * multiple)))


def resolve_batch_size(batch_size: int | str, device: torch.device, run: Callable[[int], None]) -> int:
    """An integer ``batch_size`` as given; ``"auto"``: :func:`auto_batch_size` (256 on a CPU)."""
    batch_size = check_batch_size(batch_size)
    if batch_size != AUTO:
        return batch_size
    if device.type != "cuda":
        return CPU_BATCH
    return auto_batch_size(run, CudaMemory(device))


class Runner:
    """Chunked inference of ``forward`` (a network's ``__call__`` or e.g. ``encode_image``) on
    ``device``; see the module docstring. ``run(prepare, items)`` -> float32 numpy ``[N, ...]``:
    ``prepare(items[a:b])`` makes the host (or device) input tensor of one chunk."""

    def __init__(self, forward: Callable[[torch.Tensor], torch.Tensor], device: torch.device, dtype: torch.dtype,
                 batch_size: int, compile: bool = False):
        self.device, self.dtype, self.batch_size = device, dtype, int(batch_size)
        self.defer_sync = device.type == "cuda"  # keep the outputs on the device until the last chunk
        self.compiled = bool(compile)
        self.forward = torch.compile(forward) if compile else forward

    def _input(self, x: torch.Tensor) -> torch.Tensor:
        x = stage(x, self.device)
        if x.dtype != self.dtype and x.is_floating_point():
            x = x.to(self.dtype)
        return x.contiguous(memory_format=torch.channels_last) if x.ndim == 4 else x

    @torch.inference_mode()
    def run(self, prepare: Callable[[Any], torch.Tensor], items: Any, n: int,
            out_shape: Iterable[int] = ()) -> np.ndarray:
        """The network's float32 outputs for ``n`` items, ``batch_size`` at a time (``out_shape``:
        the shape of one output, for ``n = 0``)."""
        outs = []
        with low_precision(self.device, self.dtype):
            for start in range(0, n, self.batch_size):
                y = self.forward(self._input(prepare(items[start:start + self.batch_size]))).float()
                outs.append(y if self.defer_sync else y.cpu().numpy())
        if not outs:
            return np.zeros((0, *out_shape), np.float32)
        if self.defer_sync:
            return torch.cat(outs).cpu().numpy()  # the one host sync of the loop
        return np.concatenate(outs)
