"""Flatnet: digit classifiers on grid-registered images, used as semantic rewards (Appendix E).

``build_flatnet(arch, num_classes, input_size)`` makes the network; :class:`FlatnetScorer` wraps a
trained one as a :class:`~flatplay.scorers.base.Scorer` (the reward is the entropy of
``softmax(logits / tau)``, Section 3.1, computed in :mod:`flatplay.rewards`).

Architectures (input: one grey channel, ``input_size x input_size``, normally the 28 x 28 grid):

* ``"compact"`` (default): conv16-pool-conv32-pool-FC64-FC(C), about 0.1 M parameters (0.4 MB at
  28 x 28). Small enough to score hundreds of thousands of renders per planning run on a CPU.
* ``"compact-half"``: the same layers with half the channels and units (conv8-pool-conv16-pool-
  FC32-FC(C), 26,698 parameters at 28 x 28): a quarter of compact's multiply-adds, yet about half
  its time on one CPU thread (such small convolutions are bound by memory traffic, not arithmetic),
  so an ensemble of three (below) costs 1.5-1.7 compact networks
  (``tests/bench/scorers.py --flatnets``).
* ``"compact-framed"``: compact behind :class:`MnistFrame`, MNIST's own normalisation applied to
  the input (the ink's bounding box scaled to fit 20 of 28 pixels, its centre of mass moved to the
  centre; no parameters). The network then reads a creation wherever it lies and at any size, as
  a person (and the judge) does, and a dot far from the strokes shrinks the digit it is drawn
  with: a stray dot costs the reward, the more the farther it is.
* ``"flatnet"``: the thesis author's network (REFERENCE "Flatnet"): conv32 (3x3) - conv64 (3x3) -
  maxpool 2 - FC 2048 - FC 128 - FC(C), with dropout 0.25 after the pool and 0.5 after FC 2048.
  Its published size, 95.8 M parameters, is what this layer list gives for a 58 x 58 input
  (27 x 27 x 64 features into the first FC); at 28 x 28 it has 19.2 M.
* ``"flatnetlite"``: the same with FC 512 in place of FC 2048 (23.97 M parameters at 58 x 58,
  matching the published 23.9 M; the lite layer list itself is not published, this is inferred
  from the parameter count).

An **ensemble** (``members=K > 1``, :class:`FlatnetEnsemble`) is K networks of one architecture,
trained side by side from different initial weights on the same batches (each member with its own
loss, train.FlatnetModule), whose probabilities are averaged: its logits are
``log((1/K) sum_k softmax(z_k))``, so ``softmax(logits) = mean_k p_k`` at tau 1. An input that
fools one member (a state the planner found where that member is confidently wrong) moves the mean
only as far as the members agree (Lakshminarayanan et al. 2017, deep ensembles; the reward-hacking
defence of learned-reward RL). Its checkpoint is one file; ``architecture.members`` records K
(absent for a single network, so existing checkpoints are unchanged).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, Callable, NamedTuple

import numpy as np
import torch
from torch import nn

from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers.checkpoint import check_normalization, check_weights_fit
from flatplay.scorers.device import Runner, resolve_batch_size
from flatplay.scorers.kinds import LoadOptions, torch_dtype
from flatplay.scorers.preprocess import FlatnetLevels, to_flatnet_tensor


def _flat_features(features: nn.Sequential, input_size: int) -> int:
    """Length of the flattened output of ``features`` (convolutions and max pools, square) for a
    one-channel ``input_size`` input, by the layers' size arithmetic: nothing is run, so it costs
    nothing on any device (torch's meta device included)."""
    channels, side = 1, input_size
    for layer in features:
        if isinstance(layer, nn.Conv2d):
            channels = layer.out_channels
        if isinstance(layer, (nn.Conv2d, nn.MaxPool2d)):
            k, st, pad, dil = (v if isinstance(v, int) else v[0]
                               for v in (layer.kernel_size, layer.stride, layer.padding, layer.dilation))
            side = (side + 2 * pad - dil * (k - 1) - 1) // st + 1
    return channels * side * side


class FlatnetEnsemble(nn.Module):
    """K flatnets whose probabilities are averaged (module docstring); ``members`` holds them."""

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        self.members = nn.ModuleList(members)

    def member_logits(self, x: torch.Tensor) -> torch.Tensor:
        """``[K, N, C]``: every member's logits (training gives each member its own loss)."""
        return torch.stack([m(x) for m in self.members])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[N, C]``: ``log(mean_k softmax(z_k))``, the log of the mean probabilities."""
        z = self.member_logits(x)
        return torch.logsumexp(torch.log_softmax(z, dim=-1), dim=0) - math.log(len(self.members))


def inference_order(net: nn.Module) -> nn.Module:
    """``net`` with every ReLU that directly precedes a max pool moved after it (a Sequential of
    the same modules): ``maxpool(relu(x)) == relu(maxpool(x))`` exactly, since ReLU is monotone,
    and the ReLU then runs on a quarter of the values; an ensemble gets it member by member (one
    pass of wider, grouped layers instead was measured 4x slower on a CPU in channels-last).
    Other networks come back unchanged."""
    if isinstance(net, FlatnetEnsemble):
        return FlatnetEnsemble([inference_order(m) for m in net.members])
    if not isinstance(net, nn.Sequential):
        return net
    layers = list(net)
    for i in range(len(layers) - 1):
        if isinstance(layers[i], nn.ReLU) and isinstance(layers[i + 1], nn.MaxPool2d):
            layers[i], layers[i + 1] = layers[i + 1], layers[i]
    return nn.Sequential(*layers)


class MnistFrame(nn.Module):
    """MNIST's normalisation of a digit (LeCun et al.: each digit's bounding box size-normalised to
    20 x 20 pixels, aspect ratio kept, then placed in the 28 x 28 frame with its centre of mass at
    the centre), applied to a batch of one-channel grid inputs ``[N, 1, H, W]``.

    Ink is each pixel's distance from the image's background, its median value (a few strokes on a
    uniform ground, dark on light as ShapeGridWorld draws them or light on dark as MNIST: the
    inputs are normalised affinely, so either sign may come). Pixels with at
    least ``1/10`` of the image's brightest ink span the bounding box; its longer side ``e`` (in
    pixels, ``max - min + 1``) is scaled by ``s = box * H / 28 / e``; each pixel's ink is splatted
    bilinearly to ``s * (p - c) + (W - 1) / 2`` (``c`` the ink's centre of mass), so ink is neither
    lost nor smeared whatever ``s``, then capped at the strongest input ink, and drawn back on the
    background with the ink's sign. Only inked pixels move (the ``topk`` of each row: one per lit
    cell of a grid input, 20 of 784), so on the state path the frame and compact together take
    about 1.2x compact's time (``tests/bench/scorers.py --flatnets``). An image without ink comes
    back as it is. Deterministic; no parameters.
    """

    def __init__(self, box: float = 20.0):
        super().__init__()
        self.box = float(box)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, _, h, w = x.shape
        flat = x.reshape(n, h * w)
        ground = flat.median(1, keepdim=True).values
        ink = (flat - ground).abs()
        sign = torch.where((flat - ground).sum(1, keepdim=True) < 0, -1.0, 1.0).to(x.dtype)
        top = ink.amax(1, keepdim=True)
        # only the inked pixels move (a grid input has one per lit cell: 20 of 784), at most k a row;
        # k < h * w, since the median pixel itself has no ink
        k = max(1, int((ink > 0).sum(1).max()))
        ink, where = ink.topk(k, dim=1)
        xs, ys = (where % w).to(x.dtype), torch.div(where, w, rounding_mode="floor").to(x.dtype)
        mass = ink.sum(1, keepdim=True).clamp_min(1e-12)
        lit = ink >= 0.1 * top
        big = torch.tensor(float(max(h, w) + 1), dtype=x.dtype, device=x.device)
        extent = torch.maximum(
            torch.where(lit, xs, -big).amax(1, keepdim=True) - torch.where(lit, xs, big).amin(1, keepdim=True),
            torch.where(lit, ys, -big).amax(1, keepdim=True) - torch.where(lit, ys, big).amin(1, keepdim=True)) + 1
        scale = self.box * h / 28.0 / extent.clamp_min(1.0)
        u = scale * (xs - (ink * xs).sum(1, keepdim=True) / mass) + (w - 1) / 2
        v = scale * (ys - (ink * ys).sum(1, keepdim=True) / mass) + (h - 1) / 2
        u0, v0 = torch.floor(u), torch.floor(v)
        fu, fv = u - u0, v - v0
        out = torch.zeros(n, h * w, dtype=x.dtype, device=x.device)
        for du, dv, wt in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)), (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
            uu, vv = u0 + du, v0 + dv
            inside = (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
            idx = torch.where(inside, vv * w + uu, torch.zeros_like(uu)).long()
            out.scatter_add_(1, idx, torch.where(inside, wt * ink, torch.zeros_like(ink)))
        framed = (ground + sign * torch.minimum(out, top)).reshape(n, 1, h, w)
        return torch.where(top.reshape(n, 1, 1, 1) > 0, framed, x)


def _compact(num_classes: int, input_size: int, widths: tuple[int, int, int] = (16, 32, 64)) -> nn.Module:
    """conv(w1)-pool-conv(w2)-pool-FC(w3)-FC(C), 3x3 convolutions padded to keep the side."""
    w1, w2, w3 = widths
    features = nn.Sequential(
        nn.Conv2d(1, w1, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
        nn.Conv2d(w1, w2, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2), nn.Flatten())
    head = [nn.Linear(_flat_features(features, input_size), w3), nn.ReLU(), nn.Linear(w3, num_classes)]
    return nn.Sequential(*features, *head)


def _two_conv(hidden: int, num_classes: int, input_size: int) -> nn.Module:
    """REFERENCE "Flatnet": conv32-conv64-pool-FC(hidden)-FC128-FC(C) with dropout 0.25 / 0.5."""
    features = nn.Sequential(
        nn.Conv2d(1, 32, 3), nn.ReLU(), nn.Conv2d(32, 64, 3), nn.ReLU(), nn.MaxPool2d(2),
        nn.Dropout(0.25), nn.Flatten())
    head = [nn.Linear(_flat_features(features, input_size), hidden), nn.ReLU(), nn.Dropout(0.5),
            nn.Linear(hidden, 128), nn.ReLU(), nn.Linear(128, num_classes)]
    return nn.Sequential(*features, *head)


def _framed(num_classes: int, input_size: int) -> nn.Module:
    """compact behind :class:`MnistFrame` (its layers numbered from 1: MnistFrame is layer 0)."""
    return nn.Sequential(MnistFrame(), *_compact(num_classes, input_size))


class Arch(NamedTuple):
    """A flatnet architecture: the smallest input side its layers take and its builder."""

    min_input: int
    build: Callable[[int, int], nn.Module]  # (num_classes, input_size) -> network


# the one table of flatnet architectures (train.FlatnetModule reads its names from here)
ARCHS: dict[str, Arch] = {"compact": Arch(8, _compact), "compact-half": Arch(8, partial(_compact, widths=(8, 16, 32))),
                          "compact-framed": Arch(8, _framed),
                          "flatnetlite": Arch(6, partial(_two_conv, 512)),
                          "flatnet": Arch(6, partial(_two_conv, 2048))}


def build_flatnet(arch: str = "compact", num_classes: int = 10, input_size: int = 28, members: int = 1) -> nn.Module:
    """The flatnet classifier ``arch`` for ``num_classes`` classes on ``input_size``-pixel grey input;
    with ``members > 1`` a :class:`FlatnetEnsemble` of that many, built one after the other from
    the global torch generator (so each starts from its own weights)."""
    if arch not in ARCHS:
        raise ConfigError(f"arch: expected one of {list(ARCHS)}, got {arch!r}")
    if not (isinstance(num_classes, int) and num_classes >= 2):
        raise ConfigError(f"num_classes: expected an integer >= 2, got {num_classes!r}")
    low = ARCHS[arch].min_input
    if not (isinstance(input_size, int) and input_size >= low):
        raise ConfigError(f"input_size: expected an integer >= {low} for {arch!r}, got {input_size!r}")
    if isinstance(members, bool) or not (isinstance(members, int) and members >= 1):
        raise ConfigError(f"members: expected an integer >= 1, got {members!r}")
    if members == 1:
        return ARCHS[arch].build(num_classes, input_size)
    return FlatnetEnsemble([ARCHS[arch].build(num_classes, input_size) for _ in range(members)])


def flatnet_from_checkpoint(state_dict: dict[str, torch.Tensor], meta: dict[str, Any],
                            options: LoadOptions) -> "FlatnetScorer":
    """The ``flatnet`` row's loader: the network of ``meta["architecture"]`` with these weights."""
    arch = meta["architecture"]
    if not isinstance(arch["arch"], str) or arch["arch"] not in ARCHS:
        raise FlatplayError(f"checkpoint {options.source}: metadata architecture.arch must be one of {list(ARCHS)}, "
                            f"got {str(arch['arch'])[:60]!r}")
    what = f"checkpoint {options.source}: its weights do not fit the {arch['arch']!r} flatnet in its metadata"
    try:
        build = partial(build_flatnet, arch["arch"], arch["num_classes"], arch["input_size"], arch.get("members", 1))
        check_weights_fit(build, state_dict, what)  # on the meta device: nothing allocated before the check
    except ConfigError as e:
        raise FlatplayError(f"checkpoint {options.source}: metadata {e}") from None
    net = build()
    try:
        net.load_state_dict(state_dict, strict=True)
    except RuntimeError as e:
        raise FlatplayError(f"{what} ({str(e).splitlines()[0][:160]})") from None
    return FlatnetScorer(net, meta, device=options.device, precision=options.precision,
                         batch_size=options.batch_size, compile=options.compile)


class FlatnetScorer:
    """A trained flatnet as a :class:`~flatplay.scorers.base.Scorer`.

    ``logits`` takes renders ``uint8 [N, h, w, 3]`` of any size (grey-averaged and area-resized to
    ``input_size``, see :func:`~flatplay.scorers.preprocess.to_flatnet_tensor`) and runs them in
    chunks of ``batch_size`` through the network in the channels-last memory format
    (:class:`~flatplay.scorers.device.Runner`: pinned non-blocking copies and autocast on CUDA).

    ``state_logits(core)`` is the fast path of free play on a grid (issue 15): when ``core`` can
    sum its own render over the blocks this network's input averages (``core.block_sums``, e.g.
    ShapeGridWorld, where a cell is one input pixel), states go to the network without any image
    being drawn, and the logits equal ``logits(core.render(states))`` bit for bit (the same integer
    block sums, the same float64 normalisation, the same chunks).
    """

    def __init__(self, net: nn.Module, meta: dict[str, Any], *, device: str = "cpu", precision: str = "fp32",
                 batch_size: int | str = 256, compile: bool = False):
        arch = meta["architecture"]
        self.meta = meta
        self.categories: list[str] = list(meta["categories"])
        size = int(arch["input_size"])
        self.input_size = (size, size)
        self.device = torch.device(device)
        self.dtype = torch_dtype(precision)
        self.mean, self.std = check_normalization(meta, 1)
        for module in net.modules():  # in-place ReLUs: the same values, half the memory traffic
            if isinstance(module, nn.ReLU):
                module.inplace = True
        # channels_last: oneDNN's NHWC convolutions are 2-4x faster on a CPU for these small nets
        # (same results within float32 rounding, tests/test_scorers.py)
        self.net = net.to(self.device, self.dtype).eval().to(memory_format=torch.channels_last)
        self.inference_net = inference_order(self.net)  # the same modules, ReLU after each pool
        self.batch_size = resolve_batch_size(batch_size, self.device, self._probe)
        self.chunk_size = self.batch_size  # images per call: TotalReward draws chunk k+1 meanwhile
        self.runner = Runner(self.inference_net, self.device, self.dtype, self.batch_size, compile=compile)

    def _probe(self, n: int) -> None:
        x = torch.zeros((n, 1) + self.input_size)
        Runner(self.inference_net, self.device, self.dtype, n).run(lambda chunk: chunk, x, n, (len(self.categories),))

    def _images_input(self, images: np.ndarray) -> torch.Tensor:
        # on the host for every device (the exact integer block sums; the runner stages the small
        # grid input, pinned and non-blocking on CUDA), so CPU and GPU see the same input
        return to_flatnet_tensor(images, self.input_size, self.mean, self.std, "cpu")

    def logits(self, images: np.ndarray) -> np.ndarray:
        """``uint8 [N, h, w, 3]`` -> ``float32 [N, C]``."""
        images = np.asarray(images)
        return self.runner.run(self._images_input, images, len(images), (len(self.categories),))

    def state_logits(self, core: Any) -> Callable[[np.ndarray], np.ndarray] | None:
        """``states [N, D] -> float32 [N, C]`` for states of ``core``, equal to
        ``logits(core.render(states))`` bit for bit but drawing nothing; None when ``core`` cannot
        give the block sums of its render (no ``block_sums``) or its image is not an integer
        multiple of ``input_size`` (then the render path resizes with OpenCV)."""
        if not callable(getattr(core, "block_sums", None)):
            return None
        (h, w), (oh, ow) = core.image_shape[:2], self.input_size
        if h % oh or w % ow:
            return None
        kh, kw = h // oh, w // ow
        levels = FlatnetLevels(kh, kw, self.mean, self.std)  # == flatnet_input_from_sums, by table

        def prepare(states: np.ndarray) -> torch.Tensor:
            return levels(core.block_sums(states, kh, kw))

        def state_logits(states: np.ndarray) -> np.ndarray:
            states = np.asarray(states, dtype=np.float64)
            return self.runner.run(prepare, states, len(states), (len(self.categories),))
        return state_logits

    def __repr__(self) -> str:
        a = self.meta["architecture"]
        k = a.get("members", 1)
        return (f"FlatnetScorer({a['arch']}{f' x {k}' if k > 1 else ''}, {len(self.categories)} classes, "
                f"{self.input_size}, {self.device})")
