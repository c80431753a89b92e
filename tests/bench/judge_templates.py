"""Benchmark: the ShapeGridWorld judge's templates on first use in a process (issue 21), the build
before the cache against the build now and against reading the cache file, in one process.

The baseline (same process) is :func:`old_build`, ``digit_templates`` as it was before the cache: one
template at a time, then one transpose of all the rasters to point-major. "now, build" is
:func:`flatplay.judges.shapegrid.build_templates` (blocks transposed into place, aligned output),
"now, cache" is ``digit_templates`` finding its file (the first use of every process after the
first on a machine; the file was just written, so it is read from the page cache). Each time
includes reading the template images. Prints a table; ``--json PATH`` writes the numbers. Run:
``.venv/bin/python tests/bench/judge_templates.py [--json out.json]`` (``--tiny`` or
``FLATPLAY_BENCH_TINY=1``: scikit-learn's 1,438 templates instead of the shipped 7,438, one repeat).
The cache folder is a temporary one: the user's cache is not touched.
"""

from __future__ import annotations

import argparse
import os
import tempfile

import cv2
import numpy as np

from flatplay.atomic import write_json
from timing import best_time


def old_build(source: str, points: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``digit_templates`` before the cache (commit bf2e6f0), line for line."""
    from flatplay.judges.shapegrid import CELL, EXTENT, TEMPLATE_PX, stroke_samples, template_images

    images, labels = template_images(source)
    g = int(round(2 * EXTENT / CELL))
    rasters = np.empty((len(images), g, g), dtype=np.float32)
    norms = []
    for k, raw in enumerate(images):
        image = raw.astype(np.float32) / max(float(raw.max()), 1.0)
        stroke = cv2.resize(image, (TEMPLATE_PX, TEMPLATE_PX), interpolation=cv2.INTER_LINEAR) > 0.5
        rows, cols = np.nonzero(stroke)
        px = np.stack([cols, rows], -1).astype(np.float64)
        centre = px.mean(0)
        radius = max(float(np.sqrt(((px - centre) ** 2).sum(-1).mean())), 1e-9)
        s = 1.0 / (radius * CELL)
        warp = np.array([[s, 0.0, (EXTENT - centre[0] / radius) / CELL - 0.5],
                         [0.0, s, (EXTENT - centre[1] / radius) / CELL - 0.5]])
        on = cv2.warpAffine(stroke.astype(np.uint8), warp, (g, g), flags=cv2.INTER_NEAREST)
        norm = (px - centre) / radius
        idx = np.clip(np.rint((norm + EXTENT) / CELL - 0.5).astype(np.int64), 0, g - 1)
        on[idx[:, 1], idx[:, 0]] = 1
        rasters[k] = cv2.distanceTransform(1 - on, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * np.float32(CELL)
        norms.append(norm)
    samples = stroke_samples(norms, points)
    return np.ascontiguousarray(rasters.reshape(len(images), -1).T), samples, np.asarray(labels)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the numbers to this JSON file")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each path (the best counts)")
    ap.add_argument("--tiny", action="store_true", help="scikit-learn's templates only (also FLATPLAY_BENCH_TINY=1)")
    args = ap.parse_args(argv)
    tiny = args.tiny or os.environ.get("FLATPLAY_BENCH_TINY") == "1"
    source, repeats = ("digits:train", 1) if tiny else ("digits+mnist", args.repeats)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["XDG_CACHE_HOME"] = cache
        import flatplay.judges.shapegrid as sg

        def new_build():
            images, labels = sg.template_images(source)
            return (*sg.build_templates(images, 32), np.asarray(labels))

        def cached():
            sg.digit_templates.cache_clear()
            return sg.digit_templates(source)

        old, new = old_build(source), cached()  # the second writes the cache file
        assert all(a.tobytes() == b.tobytes() for a, b in zip(new, new_build()))  # the file is the build
        assert all(a.tobytes() == b.tobytes() for a, b in zip(new, cached()))
        ulps = old[0] != new[0]  # the old build's distance transform rounded by where its output lay
        ulp_gap = np.abs(old[0].view(np.int32).astype(np.int64) - new[0].view(np.int32)).max()  # distances >= 0
        assert old[1].tobytes() == new[1].tobytes() and old[2].tobytes() == new[2].tobytes() and ulp_gap <= 2
        times = {"old build": best_time(lambda: old_build(source), repeats, warmup=False),
                 "now, build": best_time(new_build, repeats, warmup=False),
                 "now, cache": best_time(cached, repeats, warmup=False)}
        images, labels = sg.template_images(source)
        size = sg.templates_cache_path(source, sg.templates_key(images, labels, source, 0.2, 0, 32)).stat().st_size
    rows = [{"path": k, "seconds": v, "old_build_over_this": times["old build"] / v} for k, v in times.items()]
    print(f"{source}: {len(new[2])} templates, cache file {size / 1e6:.0f} MB; the old build's rasters differ "
          f"from the build now in {ulps.mean():.2%} of their values, by at most {ulp_gap} float32 ulps")
    print(f"{'path':<12} {'seconds':>8} {'old build / this':>17}")
    for r in rows:
        print(f"{r['path']:<12} {r['seconds']:>8.3f} {r['old_build_over_this']:>17.1f}")
    if args.json:
        write_json(args.json, {"benchmark": "judge_templates", "source": source, "templates": len(new[2]),
                               "tiny": tiny, "cache_bytes": size, "old_differing_share": float(ulps.mean()),
                               "old_max_ulps": int(ulp_gap),
                               "rows": rows})


if __name__ == "__main__":
    main()
