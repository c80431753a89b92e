"""Benchmark: the reward model on one GPU, against the device's peak (issue 15).

One command; on a CUDA machine it reports in well under 5 minutes:

1. the FLOPs of one 224 px image for ViT-B/32 and ViT-L/14 (``torch.utils.flop_counter`` on the
   meta device; multiply-add = 2 FLOPs; printed, they are what the peak fractions use);
2. the host's render throughput (Tangram and ShapeGridWorld at 224 px, one thread: what the render
   worker of :class:`flatplay.rewards.total.TotalReward` can feed the GPU);
3. images/s of ViT-B/32 and ViT-L/14 with random weights at real size (``openclip:MODEL:random``)
   in fp32, bf16 and fp16: the model alone on a device-resident batch, and the whole scorer path
   (uint8 renders -> pinned copy -> preprocessing -> model -> host), each as a fraction of the
   device's dense peak for that precision (the table :data:`PEAKS`, or ``--peak``);
4. a 20-step Tangram free play (Table B.1 planner: 128 trajectories x horizon 16 x 3 iterations)
   with ViT-L/14 random weights (bf16, ``batch_size=auto``): evaluations/s, unique share and the
   stage split, then a few steps without overlap (what overlap buys on the GPU).

Without CUDA it prints parts 1-2 and a small CPU throughput of ViT-B/32, says that CUDA is not
available and exits 0. ``--tiny`` (or ``FLATPLAY_BENCH_TINY=1``) runs every part's code on the CPU
in seconds with tiny sizes (the test suite does, so the script cannot rot).

    .venv/bin/python tests/bench/gpu.py [--json gpu.json] [--device cuda:0] [--steps 20]
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

# dense (no sparsity) peak TFLOP/s per precision from the vendors' data sheets; first match wins
PEAKS: list[tuple[str, dict[str, float]]] = [
    ("H100 PCIe", {"fp32": 51.2, "bf16": 756.5, "fp16": 756.5}),
    ("H100 NVL", {"fp32": 60.0, "bf16": 835.5, "fp16": 835.5}),
    ("H100", {"fp32": 66.9, "bf16": 989.4, "fp16": 989.4}),  # SXM5
    ("H200", {"fp32": 66.9, "bf16": 989.4, "fp16": 989.4}),
    ("GH200", {"fp32": 66.9, "bf16": 989.4, "fp16": 989.4}),
    ("A100", {"fp32": 19.5, "bf16": 312.0, "fp16": 312.0}),
    ("L40S", {"fp32": 91.6, "bf16": 362.1, "fp16": 362.1}),
    ("A10", {"fp32": 31.2, "bf16": 125.0, "fp16": 125.0}),
    ("L4", {"fp32": 30.3, "bf16": 121.0, "fp16": 121.0}),
    ("V100", {"fp32": 15.7, "fp16": 125.0}),
    ("RTX 4090", {"fp32": 82.6, "bf16": 165.2, "fp16": 165.2}),
]
MODELS = ("ViT-B-32", "ViT-L-14")
PRECISIONS = ("fp32", "bf16", "fp16")
TINY_MODEL = "flatplay-bench-tiny"  # --tiny: a 2-layer ViT at 224 px (patch 32, width 64), random weights
TINY_CFG = {"embed_dim": 32, "vision_cfg": {"image_size": 224, "layers": 2, "width": 64, "head_width": 32,
                                            "patch_size": 32},
            "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2}}


def tiny_requested(flag: bool) -> bool:
    return bool(flag) or os.environ.get("FLATPLAY_BENCH_TINY") == "1"


def bench_plan_module():
    """tests/bench/plan.py as a module (its name would shadow the ``plan`` package on sys.path)."""
    spec = importlib.util.spec_from_file_location("flatplay_bench_plan", Path(__file__).with_name("plan.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def register_tiny_model(folder: Path) -> str:
    """Register :data:`TINY_CFG` as the open_clip model :data:`TINY_MODEL` (for ``--tiny``)."""
    import json

    import open_clip

    if TINY_MODEL not in open_clip.list_models():
        path = folder / f"{TINY_MODEL}.json"
        path.write_text(json.dumps(TINY_CFG))
        open_clip.add_model_config(path)
    return TINY_MODEL


def peak_for(name: str, overrides: dict[str, float]) -> dict[str, float]:
    """Peak TFLOP/s per precision of the device called ``name`` (``overrides`` win)."""
    found: dict[str, float] = {}
    for key, peaks in PEAKS:
        if key.lower() in name.lower():
            found = dict(peaks)
            break
    return {**found, **overrides}


def image_flops(model_name: str, size: int = 224) -> float:
    """FLOPs of ``encode_image`` for one ``size`` px image, counted on the meta device (no memory)."""
    import open_clip
    from torch.utils.flop_counter import FlopCounterMode

    quiet = logging.getLogger("open_clip")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with torch.device("meta"):
            model = open_clip.create_model(model_name, pretrained=None, device="meta")
    finally:
        quiet.setLevel(level)
    with FlopCounterMode(display=False) as counter:
        model.encode_image(torch.empty(1, 3, size, size, device="meta"))
    return float(counter.get_total_flops())


def render_rates(n: int, repeats: int) -> dict[str, float]:
    """Images/s of one host thread drawing 224 px renders of random states."""
    from flatplay.envs import make_core

    out = {}
    for env in ("tangram", "shapegrid"):
        core = make_core(env)
        states = core.reset(np.random.default_rng(0), n)
        core.render(states[:8])
        best = min(_seconds(lambda: core.render(states)) for _ in range(repeats))
        out[env] = n / best
    return out


def _seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed_rate(fn, items: int, device: torch.device, min_seconds: float, min_iters: int = 3) -> float:
    """Items/s of ``fn`` (after two warm-up calls), run until ``min_seconds`` and ``min_iters``."""
    for _ in range(2):
        fn()
    _sync(device)
    iters, t0 = 0, time.perf_counter()
    while iters < min_iters or time.perf_counter() - t0 < min_seconds:
        fn()
        iters += 1
    _sync(device)
    return items * iters / (time.perf_counter() - t0)


def model_rates(model: str, device: str, precisions, batch: int, flops: float, peaks: dict[str, float],
                min_seconds: float) -> list[dict[str, Any]]:
    """Images/s of ``model`` per precision: the network alone and the whole scorer path (a precision
    that fails, e.g. out of memory, is a row with its ``error``; the others still run)."""
    rows = []
    dev = torch.device(device)
    images = np.random.default_rng(0).integers(0, 256, (batch, 224, 224, 3), dtype=np.uint8)
    for precision in precisions:
        if dev.type == "cpu" and precision == "fp16":
            continue  # no fast fp16 kernels on CPUs
        try:
            rows.append(_model_rate(model, dev, precision, images, flops, peaks, min_seconds))
        except (RuntimeError, ValueError, torch.cuda.OutOfMemoryError) as e:  # one failed precision is a row
            rows.append({"model": model, "precision": precision, "batch": batch, "error": f"{type(e).__name__}: {e}"})
            print(f"{model} {precision}: failed: {rows[-1]['error'].splitlines()[0]}", flush=True)
        if dev.type == "cuda":
            torch.cuda.empty_cache()
    return rows


def _model_rate(model: str, dev: torch.device, precision: str, images: np.ndarray, flops: float,
                peaks: dict[str, float], min_seconds: float) -> dict[str, Any]:
    """One row of :func:`model_rates`: ``model`` in ``precision`` on ``dev``."""
    from flatplay.scorers import load_scorer
    from flatplay.scorers.device import low_precision

    batch = len(images)
    t0 = time.perf_counter()
    scorer = load_scorer(f"openclip:{model}:random", device=str(dev), precision=precision, batch_size=batch,
                         categories=["a", "b"])
    load_s = time.perf_counter() - t0
    x = torch.randn(batch, 3, 224, 224, device=dev).to(scorer.input_dtype).contiguous(
        memory_format=torch.channels_last)

    @torch.inference_mode()
    def network():
        with low_precision(dev, scorer.input_dtype):
            scorer.model.encode_image(x, normalize=True)

    alone = timed_rate(network, batch, dev, min_seconds)
    full = timed_rate(lambda: scorer.embed_images(images, dedupe=False), batch, dev, min_seconds)
    peak = peaks.get(precision)
    return {"model": model, "precision": precision, "batch": batch, "load_seconds": load_s,
            "images_per_s_model": alone, "images_per_s_scorer": full,
            "tflops_model": alone * flops / 1e12, "peak_tflops": peak,
            "peak_fraction_model": alone * flops / 1e12 / peak if peak else None,
            "peak_fraction_scorer": full * flops / 1e12 / peak if peak else None,
            "compiled": scorer.runner.compiled}


def free_play(device: str, model: str, steps: int, serial_steps: int, planner: dict[str, Any] | None,
              batch_size: Any) -> dict[str, Any]:
    """Tangram free play with ``model`` random weights: the new path for ``steps`` timed steps,
    then ``serial_steps`` without overlap from the same start, then ``serial_steps`` of the new path
    again (``overlap_speedup`` compares the last two, both timed after the process warmed up)."""
    import yaml

    from plan.config import from_dict
    from plan.freeplay import FreePlay, build

    bp = bench_plan_module()
    data = yaml.safe_load((REPO / "configs" / "plan" / "tangram_clip.yaml").read_text())
    sem = data["reward"]["semantics"]
    sem.update(scorer=f"openclip:{model}:random", device=device, batch_size=batch_size,
               precision="bf16" if device.startswith("cuda") else "fp32")
    if planner:
        data["planner"] = {**data["planner"], **planner}
    data["run"] = {**data["run"], "max_steps": steps + serial_steps + 2}
    cfg = from_dict(data)
    models: dict = {}
    out: dict[str, Any] = {"model": model, "device": device, "planner": data["planner"]}
    start = None
    for name, n in (("new", steps), ("serial", serial_steps), ("new_again", serial_steps)):
        if n <= 0:
            continue
        setup = build(cfg, models)
        if name == "serial":
            setup = bp.old_path(setup, state_paths=True)
        play = FreePlay(setup)
        if start is None:
            start = play.core.reset(np.random.default_rng(cfg.run.seed), 1)[0]
            out["batch_size"] = setup.reward.terms["semantics"].scorer.batch_size
        play.start(start)
        r = bp.time_steps(play, n)
        r.pop("states_seen", None)
        r.pop("final_state", None)
        out[name] = r
        play.reward.close()
    if "serial" in out:
        out["overlap_speedup"] = out["serial"]["seconds_per_step"] / out["new_again"]["seconds_per_step"]
    return out


def print_rates(rows: list[dict[str, Any]], flops: dict[str, float]) -> None:
    print(f"{'model':20s} {'prec':5s} {'batch':>5s} {'model img/s':>12s} {'scorer img/s':>13s} "
          f"{'TFLOP/s':>8s} {'of peak':>8s} {'scorer/peak':>11s}")
    for r in rows:
        frac = lambda v: f"{100 * v:7.1f}%" if v is not None else "     n/a"  # noqa: E731
        if "error" in r:
            print(f"{r['model']:20s} {r['precision']:5s} {r['batch']:5d} failed: {r['error'].splitlines()[0]}")
            continue
        print(f"{r['model']:20s} {r['precision']:5s} {r['batch']:5d} {r['images_per_s_model']:12.1f} "
              f"{r['images_per_s_scorer']:13.1f} {r['tflops_model']:8.1f} {frac(r['peak_fraction_model'])} "
              f"{frac(r['peak_fraction_scorer']):>11s}")


def print_play(play: dict[str, Any]) -> None:
    bp = bench_plan_module()
    if "error" in play:
        print(f"\nTangram free play, {play['model']} on {play['device']}: failed: {play['error'].splitlines()[0]}")
        return
    print(f"\nTangram free play, {play['model']} random weights on {play['device']} (batch {play['batch_size']}, "
          f"planner {play['planner']}):")
    for name in ("new", "serial", "new_again"):
        if name in play:
            bp.print_split(name, play[name])
    if "overlap_speedup" in play:
        print(f"overlap buys {play['overlap_speedup']:.2f}x per step on this device (serial vs new_again, both warm)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda", help="the CUDA device (default cuda)")
    p.add_argument("--steps", type=int, default=20, help="timed free-play steps (after one warm-up)")
    p.add_argument("--serial-steps", type=int, default=4, help="steps without overlap, for the comparison")
    p.add_argument("--batch", type=int, default=256, help="images per model call in the throughput part")
    p.add_argument("--seconds", type=float, default=2.0, help="seconds per throughput measurement")
    p.add_argument("--peak", action="append", default=[], metavar="PREC=TFLOPS",
                   help="the device's peak for a precision, e.g. bf16=989 (default: the PEAKS table)")
    p.add_argument("--tiny", action="store_true", help="every part on the CPU in seconds (also FLATPLAY_BENCH_TINY=1)")
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args(argv)
    tiny = tiny_requested(args.tiny)
    t_start = time.perf_counter()
    torch.set_num_threads(1 if tiny else max(torch.get_num_threads(), 1))
    overrides = {}
    for item in args.peak:
        prec, _, value = item.partition("=")
        if prec not in PRECISIONS or not value:
            p.error(f"--peak: expected PREC=TFLOPS with PREC in {PRECISIONS}, got {item!r}")
        overrides[prec] = float(value)

    report: dict[str, Any] = {"torch": torch.__version__, "tiny": tiny, "host_cpus": os.cpu_count(),
                              "load_average": os.getloadavg()[0]}

    def save() -> None:  # after every part, so a run cut short keeps what it measured
        report["seconds"] = time.perf_counter() - t_start
        if args.json:
            from flatplay import atomic

            atomic.write_json(args.json, report)

    flops = {m: image_flops(m) for m in MODELS}
    report["flops_per_image"] = flops
    print("FLOPs per 224 px image (torch.utils.flop_counter, multiply-add = 2): " +
          ", ".join(f"{m} {f / 1e9:.2f} GFLOP" for m, f in flops.items()))
    rates = render_rates(64 if tiny else 1024, 1 if tiny else 3)
    report["render_images_per_s_one_thread"] = rates
    print("host render, one thread: " + ", ".join(f"{env} {r:.0f} images/s" for env, r in rates.items()))
    save()

    cuda = torch.cuda.is_available() and torch.device(args.device).type == "cuda"
    if not cuda and not tiny:
        rows = model_rates("ViT-B-32", "cpu", ("fp32",), 4, flops["ViT-B-32"], {}, 0.5)
        report["cpu_models"] = rows
        if "error" not in rows[0]:
            print(f"CPU ({torch.get_num_threads()} threads), ViT-B/32 fp32 through the scorer: "
                  f"{rows[0]['images_per_s_scorer']:.1f} images/s")
        print("CUDA is not available: the GPU part (model throughput per precision, Tangram free play) is skipped.")
    else:
        device = args.device if cuda else "cpu"
        name = torch.cuda.get_device_name(torch.device(device)) if cuda else "cpu"
        peaks = peak_for(name, overrides) if cuda else overrides
        report.update(device=device, device_name=name, peak_tflops=peaks)
        print(f"device: {name}; dense peak TFLOP/s used: {peaks or 'unknown (pass --peak PREC=TFLOPS)'}")
        rows = []
        with tempfile.TemporaryDirectory() as tmp:
            models = (register_tiny_model(Path(tmp)),) if tiny else MODELS
            if tiny:
                flops[TINY_MODEL] = image_flops(TINY_MODEL)
            for model in models:
                rows += model_rates(model, device, ("fp32", "bf16") if tiny else PRECISIONS,
                                    4 if tiny else args.batch, flops[model], peaks, 0.0 if tiny else args.seconds)
                report["models"] = rows
                save()
            print_rates(rows, flops)
            tiny_planner = {"horizon": 2, "n_trajectories": 8, "n_inner_iterations": 1, "elites_size": 2}
            try:
                play = free_play(device, models[-1], 1 if tiny else args.steps, 1 if tiny else args.serial_steps,
                                 tiny_planner if tiny else None, 4 if tiny else "auto")
            except (RuntimeError, ValueError, torch.cuda.OutOfMemoryError) as e:
                play = {"model": models[-1], "device": device, "error": f"{type(e).__name__}: {e}"}
        report["free_play"] = play
        print_play(play)
        if cuda:
            report["max_memory_allocated_gib"] = torch.cuda.max_memory_allocated(torch.device(device)) / 2**30
    save()
    print(f"total {report['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
