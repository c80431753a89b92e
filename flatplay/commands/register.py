"""``flatplay register IMAGE``: register an image on the ShapeGridWorld grid (Appendix A.1.1) and
write the grid's render (and optionally its cells), with a model's own grid when ``--scorer`` names
one. The registration itself is :mod:`flatplay.registration`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import cv2

from flatplay.atomic import atomic_path, check_output_file, write_npz
from flatplay.envs.shapegrid import ShapeGridCore, ShapeGridParams
from flatplay.errors import ConfigError, FlatplayError, OneLineArgumentParser
from flatplay.registration import GRID_ENV, MNIST_FILL, grid_params, positive_int, register, to_image


POLARITIES = {"auto": "auto", "light-on-dark": False, "dark-on-light": True}


def build_parser() -> argparse.ArgumentParser:
    defaults = ShapeGridParams()
    p = OneLineArgumentParser(
        prog="flatplay register",
        description="Register an image on the ShapeGridWorld grid (Appendix A.1.1) and write the grid's "
                    "render: polarity detected, strokes framed like the training digits, at most the "
                    "env's object count, farthest-point sampled along the strokes.")
    p.add_argument("image", metavar="IMAGE", help="image file (PNG, JPEG, GIF), any size, either polarity")
    p.add_argument("--out", metavar="PNG",
                   help="where to write the render of the registered grid (default: IMAGE's name + "
                        "'_registered.png' in the current folder)")
    p.add_argument("--npz", metavar="FILE", help="also write the cells (x = column, y = row) and grey values here")
    p.add_argument("--scorer", metavar="SPEC",
                   help="take the grid (width, height, cell size, object cap, colour, inversion) from the "
                        "metadata of this reward model, e.g. builtin:digits: what flatplay score does")
    p.add_argument("--width", type=int, default=None, help=f"grid columns (default {defaults.width})")
    p.add_argument("--height", type=int, default=None, help=f"grid rows (default {defaults.height})")
    p.add_argument("--size", type=int, default=None, help=f"px per cell of the render (default {defaults.size})")
    p.add_argument("--max-objects", type=int, default=None, metavar="N",
                   help=f"at most N objects, spread along the strokes by farthest-point sampling (default: the "
                        f"env's n_pixels, {defaults.n_pixels}); 0: every cell the strokes touch")
    p.add_argument("--max_objects", type=int, dest="max_objects", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    p.add_argument("--threshold-ratio", type=float, default=0.0, metavar="R",
                   help="keep cells whose disk correlation exceeds R times the strongest (Table A.3; "
                        "default 0: every cell the strokes touch)")
    p.add_argument("--threshold_ratio", type=float, dest="threshold_ratio", default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS)
    p.add_argument("--polarity", choices=tuple(POLARITIES), default="auto",
                   help="'auto' (default): detected from the image; 'light-on-dark': white strokes on black "
                        "(MNIST); 'dark-on-light': ink on paper")
    p.add_argument("--invert", dest="polarity", action="store_const", const="dark-on-light",
                   help="the same as --polarity dark-on-light")
    p.add_argument("--no-fit", dest="fit", action="store_false",
                   help="keep the image's framing (default: crop to the strokes and scale them, aspect kept, "
                        "into the box the training digits fill: MNIST's 20 of 28 rows for builtin:digits, "
                        "the whole grid for a --scorer trained on scikit-learn's digits)")
    p.add_argument("--skeletonize", action="store_true", help="thin the strokes to their skeleton first")
    p.add_argument("--grey", action="store_true",
                   help="keep grey values (objects of value correlation / max; default: binary, value 1)")
    return p


def _grid_of(args: argparse.Namespace) -> tuple[ShapeGridParams, int | None]:
    """The grid to register to and the object cap: the scorer's (``--scorer``) or the env defaults,
    with explicit options on top."""
    params: dict[str, Any] = {}
    if args.scorer:
        from flatplay.scorers import load_scorer  # torch: only when a model is named

        from flatplay.commands.score import framing

        meta = load_scorer(args.scorer).meta
        args.framing = framing(meta)  # frame the strokes like that model's training digits
        render = meta.get("render") or {}
        if render.get("env") != GRID_ENV:
            raise ConfigError(f"--scorer: {args.scorer} was not trained on {ShapeGridCore.title} renders "
                              f"(its metadata has no render of env {GRID_ENV!r})")
        params = dict(render["params"])
    for key in ("width", "height", "size"):
        value = getattr(args, key)
        if value is not None:
            params[key] = positive_int(f"--{key}", value)
    if args.grey:
        params["color"] = True
    cap = int(params.get("n_pixels", ShapeGridParams().n_pixels))
    if args.max_objects is not None:
        if args.max_objects < 0:
            raise ConfigError(f"--max-objects must be >= 0 (0: no cap), got {args.max_objects}")
        cap = args.max_objects
    params.update(n_pixels=1, initial_cells=None, initial_values=None)  # only the drawing settings
    return grid_params(params), (cap or None)


def main(argv: list[str] | None = None) -> int:
    """``flatplay register IMAGE``: register an image to the grid and write the grid's render
    (``--out PNG``, by default ``<IMAGE stem>_registered.png`` in the current folder) and optionally
    its cells (``--npz``: ``cells``, ``values``); prints what was done and where it went."""
    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out is not None else Path(Path(args.image).stem + "_registered.png")
    for flag, path, suffix in (("--out", out, ".png"), ("--npz", args.npz, ".npz")):
        if path is not None:
            check_output_file(path, flag, (suffix,))  # before the work, not after it
    grid, cap = _grid_of(args)
    reg = register(args.image, width=grid.width, height=grid.height, threshold_ratio=args.threshold_ratio,
                   skeletonize=args.skeletonize, invert=POLARITIES[args.polarity], max_objects=cap,
                   grey=grid.color, size=grid.size, fit=getattr(args, "framing", MNIST_FILL) if args.fit else False)
    image = to_image(reg, grid)
    with atomic_path(out, suffix=".png") as tmp:
        if not cv2.imwrite(str(tmp), image[..., ::-1]):
            raise FlatplayError(f"register: could not write --out {str(out)!r}")
    if args.npz:
        write_npz(args.npz, cells=reg.cells, values=reg.values)
    detected = " (detected)" if args.polarity == "auto" else ""
    how = [f"dark strokes on light{detected}: inverted" if reg.inverted else f"light strokes on dark{detected}",
           "strokes fitted to the grid" if args.fit else "framing kept",
           f"at most {cap} objects" if cap else "no object cap"]
    print(f"{len(reg)} objects on a {grid.width}x{grid.height} grid ({'; '.join(how)}) -> {out}"
          + (f" and {args.npz}" if args.npz else ""))
    return 0
