"""Image preprocessing for the scorers, without PIL in the hot path (thesis Appendix F.2).

Renders arrive as ``uint8 [N, h, w, 3]`` numpy arrays. They are moved to the device as uint8 (a
quarter of the bytes of float32), and only the operations the input needs are run: when the render
already has the model's input size (the thesis renders at 224 x 224 for ViT-L/14 for exactly this
reason) preprocessing is one fused multiply-add per pixel.

``to_clip_tensor`` reproduces open_clip's evaluation transform (``resize_mode="shortest"``): resize
the shorter side to ``size`` with antialiased bicubic interpolation (PIL's kernel, a = -0.5),
round to uint8 as PIL does, center-crop to ``size x size``, scale to [0, 1] and normalise by
``mean``/``std``. ``to_flatnet_tensor`` makes the grey, grid-level input of the flatnet classifiers
(Appendix E): channel mean, area-average resize (OpenCV ``INTER_AREA``), normalisation.

Both are shared by training (``train/``) and inference, so a model sees the same pixels in both.
"""

from __future__ import annotations

from typing import Any, Sequence

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from flatplay.errors import ConfigError


def _as_batch(images: np.ndarray | torch.Tensor) -> torch.Tensor:
    """``uint8 [N, h, w, 3]`` (or ``[N, h, w]`` grey) -> uint8 torch tensor ``[N, h, w, 3]`` on the CPU."""
    t = images if isinstance(images, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(images))
    if t.dtype != torch.uint8:
        raise ConfigError(f"images: expected uint8 pixels, got {t.dtype}")
    if t.ndim == 3:
        t = t.unsqueeze(-1).expand(*t.shape, 3)
    if t.ndim != 4 or t.shape[-1] != 3:
        raise ConfigError(f"images: expected shape [N, h, w, 3], got {list(t.shape)}")
    return t


def _size2(size: int | Sequence[int]) -> tuple[int, int]:
    if isinstance(size, int):
        return size, size
    h, w = size
    return int(h), int(w)


def resized_shape(h: int, w: int, size: int) -> tuple[int, int]:
    """Shape after resizing the shorter side to ``size`` (torchvision ``Resize(int)`` rule)."""
    if h <= w:
        return size, int(size * w / h)
    return int(size * h / w), size


def center_crop_offsets(h: int, w: int, crop_h: int, crop_w: int) -> tuple[int, int]:
    """Top/left offsets of a centered crop (torchvision ``center_crop`` rule)."""
    return int(round((h - crop_h) / 2.0)), int(round((w - crop_w) / 2.0))


def _affine(mean: Sequence[float], std: Sequence[float], channels: int, device: torch.device):
    """Scale and bias so that ``x * scale + bias == (x / 255 - mean) / std`` for uint8 ``x``."""
    mean_t = torch.as_tensor(mean, dtype=torch.float32, device=device).reshape(1, -1, 1, 1)
    std_t = torch.as_tensor(std, dtype=torch.float32, device=device).reshape(1, -1, 1, 1)
    if mean_t.shape[1] not in (1, channels) or std_t.shape[1] not in (1, channels):
        raise ConfigError(f"normalization: mean/std need 1 or {channels} values, got {len(mean)}/{len(std)}")
    return 1.0 / (255.0 * std_t), -mean_t / std_t


def _resize_like_pil(x: torch.Tensor, new_h: int, new_w: int, interpolation: str) -> torch.Tensor:
    """Antialiased resize of float pixels in [0, 255] done as PIL does it: two separable passes,
    horizontal first, each rounded and clipped to uint8 values (for devices without torch's uint8
    resize kernels)."""
    for size in ((x.shape[-2], new_w), (new_h, new_w)):
        if tuple(x.shape[-2:]) != size:
            x = F.interpolate(x, size=size, mode=interpolation, align_corners=False, antialias=True)
            x = x.round_().clamp_(0, 255)
    return x


def clip_affine(mean: Sequence[float], std: Sequence[float],
                device: str | torch.device = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """The per-channel ``(scale [3], bias [3])`` of :func:`to_clip_tensor` on ``device``: made once
    by a scorer, so no small host-to-device copy (a host sync on CUDA) happens per chunk."""
    scale, bias = _affine(mean, std, 3, torch.device(device))
    return scale.reshape(3), bias.reshape(3)


def to_clip_tensor(images: np.ndarray | torch.Tensor, size: int | Sequence[int], mean: Sequence[float],
                   std: Sequence[float], device: str | torch.device = "cpu", interpolation: str = "bicubic",
                   affine: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """``uint8 [N, h, w, 3]`` -> normalised ``float32 [N, 3, S, S]`` on ``device`` (Appendix F.2).

    Same result as open_clip's eval transform (shortest-side resize, center crop, normalise) up to
    the rounding differences of two bicubic implementations; no resize when ``(h, w)`` is the size
    (render at the model's input size: the fast path). ``images`` may be a (pinned) uint8 tensor;
    the copy to ``device`` is non-blocking. ``affine``: :func:`clip_affine` of ``mean``/``std`` on
    ``device``, made once by the caller. The result is a channels-last view ``[N, 3, S, S]``.
    """
    device = torch.device(device)
    out_h, out_w = _size2(size)
    x = _as_batch(images).to(device, non_blocking=True).permute(0, 3, 1, 2)  # uint8 [N, 3, h, w]
    h, w = x.shape[-2:]
    if (h, w) != (out_h, out_w):
        if interpolation not in ("bicubic", "bilinear"):
            raise ConfigError(f"interpolation: expected 'bicubic' or 'bilinear', got {interpolation!r}")
        if out_h == out_w:
            new_h, new_w = resized_shape(h, w, out_h)
        else:  # non-square target: scale so both sides cover it (open_clip ResizeKeepRatio)
            scale = max(out_h / h, out_w / w)
            new_h, new_w = round(h * scale), round(w * scale)
        if (new_h, new_w) != (h, w):
            if device.type == "cpu":  # torch's uint8 antialiased kernels follow PIL's
                x = F.interpolate(x, size=(new_h, new_w), mode=interpolation, align_corners=False, antialias=True)
            else:
                x = _resize_like_pil(x.float(), new_h, new_w, interpolation)
        top, left = center_crop_offsets(new_h, new_w, out_h, out_w)
        x = x[..., top:top + out_h, left:left + out_w]
    scale, bias = affine if affine is not None else clip_affine(mean, std, device)
    # normalise in [N, h, w, 3] layout (contiguous for uint8 renders) and return the [N, 3, h, w] view
    return torch.addcmul(bias, x.permute(0, 2, 3, 1).float(), scale).permute(0, 3, 1, 2)


def block_sums(images: np.ndarray, kh: int, kw: int) -> np.ndarray:
    """Integer sum over every ``kh x kw`` block and the 3 channels: ``uint8 [N, h, w, 3]`` ->
    ``[N, h // kh, w // kw]`` (exact; :func:`block_sum_dtype`, uint16 when it cannot overflow, else
    uint32). An env core that can compute these sums of its own render from states without drawing
    (``core.block_sums(states, kh, kw)``, e.g. ShapeGridWorld) gives a flatnet its input directly
    (:meth:`flatplay.scorers.flatnet.FlatnetScorer.state_logits`)."""
    n, h, w, c = images.shape
    oh, ow = h // kh, w // kw
    dtype = block_sum_dtype(kh, kw)
    rows = images.reshape(n * oh, kh, w * c).sum(axis=1, dtype=dtype)  # [N*oh, w*c]
    return rows.reshape(n, oh, ow, kw * c).sum(axis=-1, dtype=dtype)


def block_sum_dtype(kh: int, kw: int) -> type:
    """The integer type of :func:`block_sums` for ``kh x kw`` blocks of 3 uint8 channels."""
    return np.uint16 if kh * kw * 3 * 255 <= np.iinfo(np.uint16).max else np.uint32


def flatnet_levels(sums: np.ndarray, kh: int, kw: int, mean: Sequence[float], std: Sequence[float]) -> np.ndarray:
    """Block sums (any shape, :func:`block_sums`) -> normalised grey values ``float32``:
    ``(block mean / 255 - mean) / std``, all in float64 with one rounding at the end. Elementwise,
    so the same sum always gives the same value bit for bit, however it was obtained."""
    _affine(mean, std, 1, torch.device("cpu"))  # validates mean/std
    m, s = float(np.reshape(mean, -1)[0]), float(np.reshape(std, -1)[0])
    return ((np.asarray(sums).astype(np.float64) / (3.0 * kh * kw * 255.0) - m) / s).astype(np.float32)


def flatnet_input_from_sums(sums: np.ndarray, kh: int, kw: int, mean: Sequence[float],
                            std: Sequence[float]) -> torch.Tensor:
    """Block sums ``[N, S, S]`` of ``kh x kw`` blocks (:func:`block_sums`) -> the normalised grey
    flatnet input ``float32 [N, 1, S, S]`` on the CPU (:func:`flatnet_levels`)."""
    return torch.from_numpy(flatnet_levels(sums, kh, kw, mean, std)).unsqueeze(1)


class FlatnetLevels:
    """:func:`flatnet_input_from_sums` as one table lookup: every possible block sum
    (``0 .. 3 * 255 * kh * kw``) is normalised once by :func:`flatnet_levels`, so the input is
    bit for bit the same and costs one gather per value (for blocks of at most 64 x 64 pixels)."""

    MAX_TABLE = 3 * 255 * 64 * 64

    def __init__(self, kh: int, kw: int, mean: Sequence[float], std: Sequence[float]):
        self.kh, self.kw, self.mean, self.std = kh, kw, mean, std
        top = 3 * 255 * kh * kw
        self.table = flatnet_levels(np.arange(top + 1), kh, kw, mean, std) if top <= self.MAX_TABLE else None

    def __call__(self, sums: np.ndarray) -> torch.Tensor:
        """Block sums ``[N, S, S]`` -> ``float32 [N, 1, S, S]`` (as :func:`flatnet_input_from_sums`)."""
        if self.table is None:
            return flatnet_input_from_sums(sums, self.kh, self.kw, self.mean, self.std)
        return torch.from_numpy(self.table[sums]).unsqueeze(1)


def to_flatnet_tensor(images: np.ndarray, size: int | Sequence[int], mean: Sequence[float],
                      std: Sequence[float], device: str | torch.device = "cpu") -> torch.Tensor:
    """``uint8 [N, h, w, 3]`` -> normalised grey ``float32 [N, 1, S, S]`` on ``device`` (Appendix E).

    Grey is the mean of the three channels (as in image registration, Appendix A.1.1). The resize
    is an area average (OpenCV ``INTER_AREA``): when the render size is an integer multiple of
    ``size`` (e.g. 224 -> 28, one value per grid cell) it is the block mean, computed for CPU
    output as one exact integer sum per block (:func:`block_sums`, about 15x faster than the float
    path, equal to it within float32 rounding, see ``_to_flatnet_tensor_float``); with OpenCV
    otherwise.
    """
    device = torch.device(device)
    out_h, out_w = _size2(size)
    x = _as_batch(images)
    h, w = x.shape[1:3]
    if (h, w) != (out_h, out_w) and (h % out_h or w % out_w):
        grey = x.float().mean(-1).numpy()
        x = torch.from_numpy(np.stack([cv2.resize(g, (out_w, out_h), interpolation=cv2.INTER_AREA) for g in grey]))
        x = x.to(device).unsqueeze(1)
    elif device.type == "cpu":
        kh, kw = h // out_h, w // out_w
        return flatnet_input_from_sums(block_sums(x.numpy(), kh, kw), kh, kw, mean, std)
    else:
        return _to_flatnet_tensor_float(x, out_h, out_w, mean, std, device)
    scale, bias = _affine(mean, std, 1, device)
    return x.mul_(scale).add_(bias)  # x is a fresh float32 tensor here


def _to_flatnet_tensor_float(x: torch.Tensor, out_h: int, out_w: int, mean: Sequence[float],
                             std: Sequence[float], device: torch.device) -> torch.Tensor:
    """The integer-multiple case of :func:`to_flatnet_tensor` in float32 on ``device`` (channel
    mean, then ``avg_pool2d``); ``x`` is uint8 ``[N, h, w, 3]`` on the CPU."""
    h, w = x.shape[1:3]
    x = x.to(device, non_blocking=True).float().mean(-1, keepdim=True).permute(0, 3, 1, 2)
    if (h, w) != (out_h, out_w):
        x = F.avg_pool2d(x, kernel_size=(h // out_h, w // out_w))
    scale, bias = _affine(mean, std, 1, device)
    return x.mul_(scale).add_(bias)  # x is a fresh float32 tensor here


def check_crop(crop: Any, source: str = "crop") -> dict[str, float] | None:
    """Validate a content-crop spec ``{"min_side": s, "margin": m}`` (or None); return it as floats."""
    if crop is None:
        return None
    if not isinstance(crop, dict) or set(crop) != {"min_side", "margin"}:
        raise ConfigError(f"{source}: expected {{'min_side': (0, 1], 'margin': [0, 1]}} or null, got {crop!r}"[:200])
    side, margin = crop["min_side"], crop["margin"]
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    if not (number(side) and 0 < side <= 1 and number(margin) and 0 <= margin <= 1):
        raise ConfigError(f"{source}: min_side must lie in (0, 1] and margin in [0, 1], got {side!r}, {margin!r}")
    return {"min_side": float(side), "margin": float(margin)}


def content_boxes(images: np.ndarray, min_side: float, margin: float, background: int = 255) -> np.ndarray:
    """``int64 [N, 4]`` square windows ``(x0, y0, x1, y1)`` (pixels, may reach outside the image)
    around what is drawn on each image: centred on the bounding box of the pixels that differ from
    the ``background`` value in any channel, of side ``max(min_side * image side, (1 + 2 margin) *
    longer box side)``. An empty image gets the whole image."""
    n, h, w = images.shape[:3]
    if background == 255:  # two uint8 min-reductions (contiguous, vectorised) instead of a [N, h, w] mask
        rows = images.reshape(n, h, -1).min(axis=2) < 255
        cols = images.min(axis=1).min(axis=-1) < 255
    else:
        drawn = (images != background).any(axis=-1)  # [N, h, w]
        rows, cols = drawn.any(axis=2), drawn.any(axis=1)
    empty = ~rows.any(axis=1)
    top, bottom = rows.argmax(axis=1), h - 1 - rows[:, ::-1].argmax(axis=1)
    left, right = cols.argmax(axis=1), w - 1 - cols[:, ::-1].argmax(axis=1)
    extent = np.maximum(bottom - top + 1, right - left + 1)
    side = np.maximum(np.ceil(min_side * min(h, w)), np.ceil((1.0 + 2.0 * margin) * extent)).astype(np.int64)
    # centre in doubled pixel units keeps the window's placement exact (integer arithmetic)
    x0 = (left + right + 1 - side) // 2
    y0 = (top + bottom + 1 - side) // 2
    boxes = np.stack([x0, y0, x0 + side, y0 + side], axis=1)
    boxes[empty] = (0, 0, w, h)
    return boxes


def content_crop(images: np.ndarray, size: int, min_side: float, margin: float, background: int = 255) -> np.ndarray:
    """``uint8 [N, h, w, 3]`` -> ``uint8 [N, size, size, 3]``: each image's :func:`content_boxes`
    window (what lies outside the image is ``background``), area-averaged to ``size`` (OpenCV
    ``INTER_AREA``).

    The staging crop of the thesis's Tangram (REFERENCE "Rendering") follows the pieces: a model
    that sees its input this way sees a creation at the same scale wherever it lies on the canvas
    (translation invariance by construction) and at ``1 / min_side`` times the resolution of the
    whole canvas, while a scattered arrangement still fills the window as a scatter. Used alike by
    training (``ClipRendersDataModule(crop=...)``) and by the scorer (metadata ``crop``).
    """
    images = np.asarray(images)
    out = np.empty((len(images), size, size, 3), np.uint8)
    if not len(images):
        return out
    h, w = images.shape[1:3]
    for i, (x0, y0, x1, y1) in enumerate(content_boxes(images, min_side, margin, background)):
        window = images[i, max(y0, 0):min(y1, h), max(x0, 0):min(x1, w)]
        pads = (max(-y0, 0), max(y1 - h, 0), max(-x0, 0), max(x1 - w, 0))
        if any(pads):
            window = cv2.copyMakeBorder(window, *pads, cv2.BORDER_CONSTANT, value=(background,) * 3)
        out[i] = cv2.resize(window, (size, size), interpolation=cv2.INTER_AREA)
    return out
