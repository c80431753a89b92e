"""Benchmark: scorer throughput and preprocessing cost (issue 4 item 8; thesis Appendix F.2).

    .venv/bin/python tests/bench/scorers.py [--n 16] [--threads 1] [--models compact,ViT-B-32,ViT-L-14]
                                            [--devices cpu,cuda] [--json PATH]
    .venv/bin/python tests/bench/scorers.py --tiny   # seconds: compact + a tiny CLIP (the test suite)

* images/s of the compact flatnet and of random-weight CLIP at ViT-B/32 and ViT-L/14 size, fp32 and
  bf16 (CPU; CUDA too when present), on ShapeGridWorld renders (224 x 224, the CLIP input size),
  through ``load_scorer`` (so preprocessing, dedupe and chunking are included; all images differ);
* preprocessing of the same renders: ours (:func:`to_clip_tensor`) against open_clip's stock PIL
  pipeline (``Image.fromarray`` + the eval transform), per image, at 224 px (no resize needed) and
  at 256 px (resize + crop). The ratio column is stock / ours, measured in this process.
* ``--flatnets``: what the planner pays per imagined ShapeGridWorld state (the state path,
  ``state_logits``, 512 states a call as in one iCEM iteration of the demo) for one compact flatnet, one
  ``compact-half`` and ensembles of three of each (``ensemble:A,B,C``), random weights; the ratio
  column is against the one compact network, measured in this process.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch
from timing import best_time


def renders(n: int, size: int = 224, seed: int = 0) -> np.ndarray:
    from flatplay.envs import make_core

    core = make_core("shapegrid", size=size // 28)
    images = core.render(core.reset(np.random.default_rng(seed), n))
    return np.ascontiguousarray(images)


def bench_preprocess(n: int) -> list[dict]:
    import open_clip
    from PIL import Image

    from flatplay.scorers.preprocess import to_clip_tensor

    mean, std = open_clip.OPENAI_DATASET_MEAN, open_clip.OPENAI_DATASET_STD
    stock = open_clip.image_transform(224, is_train=False, mean=mean, std=std)
    rows = []
    for size in (224, 256):
        imgs = renders(n, size)
        t_stock = best_time(lambda: torch.stack([stock(Image.fromarray(im)) for im in imgs]))
        t_ours = best_time(lambda: to_clip_tensor(imgs, 224, mean, std))
        rows.append({"what": f"preprocess {size}px -> 224", "stock_ms_per_image": 1e3 * t_stock / n,
                     "ours_ms_per_image": 1e3 * t_ours / n, "speedup": t_stock / t_ours})
    return rows


def random_flatnet(path, arch: str = "compact", seed: int = 0) -> str:
    """A random-weight flatnet export at ``path`` (tests/helpers_clip.py's), as a scorer spec."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from helpers_clip import make_tiny_flatnet_export

    return str(make_tiny_flatnet_export(path, arch=arch, seed=seed))


def bench_model(name: str, device: str, precision: str, n: int, tmp: str) -> dict:
    from flatplay.scorers import load_scorer

    if name == "compact":
        from pathlib import Path

        spec = random_flatnet(Path(tmp) / "compact.safetensors")
        batch = max(n, 64)
    else:
        spec = f"openclip:{name}:random"
        batch = n
    t = time.perf_counter()
    scorer = load_scorer(spec, device=device, precision=precision, batch_size=batch,
                         categories=None if name == "compact" else ["a", "b"])
    t_load = time.perf_counter() - t
    count = batch if name == "compact" else n
    imgs = renders(count)
    run = scorer.logits if name == "compact" else scorer.embed_images
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    sec = best_time(lambda: (run(imgs), sync()), repeats=2 if name != "compact" else 5)
    return {"model": name, "device": device, "precision": precision, "n": count,
            "images_per_s": count / sec, "ms_per_image": 1e3 * sec / count, "load_s": t_load}


def bench_flatnet_states(tmp: str, n: int = 512) -> list[dict]:
    """States per second of the flatnet state path for single networks (compact, compact-half,
    compact-framed: compact behind MnistFrame) and ensembles of three."""
    from pathlib import Path

    from flatplay.envs import make_core
    from flatplay.scorers import load_scorer

    core = make_core("shapegrid")
    states = core.reset(np.random.default_rng(0), n)
    files = {arch: [random_flatnet(Path(tmp) / f"{arch}{k}.safetensors", arch, k) for k in range(3)]
             for arch in ("compact", "compact-half")}
    files["compact-framed"] = [random_flatnet(Path(tmp) / "compact-framed0.safetensors", "compact-framed", 0)]
    specs = {"compact": files["compact"][0], "compact-half": files["compact-half"][0],
             "compact-framed": files["compact-framed"][0],
             "3 x compact-half": "ensemble:" + ",".join(files["compact-half"]),
             "3 x compact": "ensemble:" + ",".join(files["compact"])}
    rows, base = [], None
    print(f"{'flatnet (state path)':20s} {'states/s':>10s} {'vs compact':>10s}")
    for label, spec in specs.items():
        fn = load_scorer(spec, batch_size=n).state_logits(core)
        sec = best_time(lambda: fn(states), repeats=7)
        base = sec if base is None else base
        rows.append({"model": label, "n": n, "states_per_s": n / sec, "time_vs_compact": sec / base})
        print(f"{label:20s} {n / sec:10.0f} {sec / base:9.2f}x", flush=True)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=16, help="images per CLIP measurement (flatnet uses max(n, 64))")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--models", default="compact,ViT-B-32,ViT-L-14")
    p.add_argument("--precisions", default="fp32,bf16")
    p.add_argument("--devices", default="cpu,cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--json", default=None, metavar="PATH")
    p.add_argument("--tiny", action="store_true",
                   help="2 images, the compact flatnet and a 2-layer CLIP at 224 px (also FLATPLAY_BENCH_TINY=1)")
    p.add_argument("--flatnets", action="store_true",
                   help="only the flatnet state-path comparison: compact vs compact-half, compact-framed and ensembles of three")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    import tempfile

    tiny = args.tiny or os.environ.get("FLATPLAY_BENCH_TINY") == "1"
    if args.flatnets:
        with tempfile.TemporaryDirectory() as tmp:
            rows = bench_flatnet_states(tmp, n=16 if tiny else 512)
        if args.json:
            from flatplay import atomic

            atomic.write_json(args.json, {"threads": args.threads, "torch": torch.__version__, "flatnets": rows})
        return 0

    if tiny:
        from pathlib import Path

        from gpu import register_tiny_model  # tests/bench/gpu.py: the same tiny open_clip config

        args.n, args.devices = 2, "cpu"
        args.models = "compact," + register_tiny_model(Path(tempfile.mkdtemp(prefix="flatplay-bench-")))

    pre = bench_preprocess(args.n)
    print(f"{'preprocessing (per image)':28s} {'stock PIL ms':>12s} {'ours ms':>9s} {'speedup':>8s}")
    for r in pre:
        print(f"{r['what']:28s} {r['stock_ms_per_image']:12.3f} {r['ours_ms_per_image']:9.3f} {r['speedup']:7.1f}x")
    models = []
    print(f"\n{'model':10s} {'device':6s} {'prec':5s} {'n':>4s} {'images/s':>10s} {'ms/image':>9s} "
          f"{'vs fp32':>8s} {'load s':>7s}")
    with tempfile.TemporaryDirectory() as tmp:
        for device in args.devices.split(","):
            for name in args.models.split(","):
                base = None
                for precision in args.precisions.split(","):
                    r = bench_model(name, device, precision, args.n, tmp)
                    base = r["images_per_s"] if base is None else base
                    r["ratio_vs_first_precision"] = r["images_per_s"] / base
                    models.append(r)
                    print(f"{name:10s} {device:6s} {precision:5s} {r['n']:4d} {r['images_per_s']:10.1f} "
                          f"{r['ms_per_image']:9.2f} {r['ratio_vs_first_precision']:7.2f}x {r['load_s']:7.1f}",
                          flush=True)
    if args.json:
        from flatplay import atomic

        atomic.write_json(args.json, {"threads": args.threads, "n": args.n, "torch": torch.__version__,
                                      "cuda": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
                                      "preprocess": pre, "models": models})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
