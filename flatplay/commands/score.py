"""``flatplay score``: score images with any reward model (the checks of thesis Fig. 3.3).

    flatplay score SPEC IMAGE... (--categories a,b,c | --categories-file F)
                   [--prefix P] [--suffix S] [--tau T|model] [--alpha-l A] [--beta-i B]
                   [--baseline TEXT] [--baseline-mode text|negation] [--image-baseline PATH]
                   [--device cpu] [--precision fp32] [--batch-size 256] [--no-register] [--json [PATH]]

For every image it prints the distribution over the categories (2.23), its entropy normalised by
``log(n_c)`` (2.5) and the top class. SPEC is anything :func:`flatplay.scorers.load_scorer` reads.
The reward is :class:`flatplay.rewards.semantics.SemanticsReward`: for CLIP the prompts are
``"{prefix}{category}{suffix}"`` and ``--alpha-l``/``--beta-i`` regularise with the text baseline
(default "A white canvas", Table C.1) and the image baseline (2.22): ``--image-baseline PATH``, by
default a blank white image of each scored image's size (the empty canvas). Classifier scorers
(flatnet) use their own classes (``--categories`` may pick a subset) and take none of the CLIP
options. ``--json`` prints the results as JSON; ``--json PATH`` writes them to PATH.

A model whose metadata says it was trained on grid renders (``"render": {"env": "shapegrid",
"params": ...}``, e.g. ``builtin:digits``) sees each image as that env would draw it: registered
to the model's own grid (Appendix A.1.1, :func:`flatplay.registration.register_to_grid`: polarity
detected, strokes framed like the training digits, at most ``n_pixels`` objects, its cell size,
shape, colour and inversion), unless the image already is such a render. The output says what was
done per image; ``--no-register`` scores the raw image (which such a model reads as noise).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from flatplay import atomic
from flatplay.errors import ConfigError, OneLineArgumentParser, check_input
from flatplay.images import read_image
from flatplay.registration import GRID_ENV, register_to_grid
from flatplay.rewards.semantics import DEFAULT_BASELINE, SemanticsReward, is_embedding_scorer
from flatplay.scorers import PRECISIONS, load_scorer


def build_parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog="flatplay score", description=(
        "Score images with a reward model: per image the distribution over the categories, the "
        "normalised entropy and the top class."))
    p.add_argument("spec", help="reward model: a .ckpt/.safetensors file, openclip:MODEL:PRETRAINED, "
                                "openclip:local-dir:PATH or builtin:NAME")
    p.add_argument("images", nargs="+", metavar="IMAGE",
                   help="image files (PNG, JPEG, GIF; transparency is composited on white)")
    cats = p.add_mutually_exclusive_group()
    cats.add_argument("--categories", help="comma-separated categories, e.g. 'house,tree,dog'")
    cats.add_argument("--categories-file", help="a file with one category per line")
    p.add_argument("--prefix", default="", help="prompt prefix (CLIP), e.g. 'A picture of a '")
    p.add_argument("--suffix", default="", help="prompt suffix (CLIP)")
    p.add_argument("--tau", default=None,
                   help="temperature: a positive number or 'model' (default 0.01 for CLIP, 1 for classifiers)")
    p.add_argument("--alpha-l", type=float, default=0.0, help="text-baseline weight alpha_l in [0, 0.5] (2.22)")
    p.add_argument("--beta-i", type=float, default=0.0, help="image-baseline weight beta_i in [0, 0.5] (2.22)")
    p.add_argument("--baseline", default=None, help="text baseline l_b (default 'A white canvas')")
    p.add_argument("--baseline-mode", default="text", choices=("text", "negation"),
                   help="'text': one baseline text; 'negation': 'not ' + each prompt (Section 3.4.5)")
    p.add_argument("--image-baseline", default=None,
                   help="image baseline i_b for --beta-i (default: a blank white image)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    p.add_argument("--precision", default="fp32", choices=tuple(PRECISIONS))
    p.add_argument("--batch-size", type=_batch_size, default=256, help="images per model call, or 'auto'")
    p.add_argument("--compile", action="store_true", help="run the network through torch.compile")
    p.add_argument("--no-register", dest="register", action="store_false",
                   help="score the raw image even when the model was trained on grid renders (default: "
                        "register it to the model's grid first, as flatplay register --scorer SPEC does)")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="PATH",
                   help="print the results as JSON (or write them to PATH)")
    return p


def _batch_size(text: str) -> int | str:
    """``--batch-size``: a positive integer or ``auto`` (load_scorer checks the value)."""
    try:
        return "auto" if text == "auto" else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer or 'auto', got {text!r}") from None


def read_categories(args: argparse.Namespace) -> list[str] | None:
    if args.categories is not None:
        cats = [c.strip() for c in args.categories.split(",") if c.strip()]
        if not cats:
            raise ConfigError("--categories: expected comma-separated names, got none")
        return cats
    if args.categories_file is not None:
        path = check_input(args.categories_file, "--categories-file")
        cats = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()
                if ln.strip() and not ln.lstrip().startswith("#")]
        if not cats:
            raise ConfigError(f"--categories-file: {path} lists no categories")
        return cats
    return None


def _tau(value: str | None) -> float | str | None:
    if value is None or value == "model":
        return value
    try:
        return float(value)
    except ValueError:
        raise ConfigError(f"--tau: expected a positive number or 'model', got {value!r}") from None


def score_images(spec: str, paths: list[str], *, categories: list[str] | None = None, prefix: str = "",
                 suffix: str = "", tau: float | str | None = None, alpha_l: float = 0.0, beta_i: float = 0.0,
                 baseline: str | None = None, baseline_mode: str = "text", image_baseline: str | None = None,
                 device: str = "cpu", precision: str = "fp32", batch_size: int | str = 256,
                 compile: bool = False, register: bool = True) -> dict[str, Any]:
    """Score image files with ``spec``; returns the JSON-ready result (see :func:`main`).

    Images are read by :func:`flatplay.images.read_image` (alpha composited on white, 16-bit
    scaled by 65535). With ``register`` and a model trained on grid renders (:func:`grid_of`) each
    image is registered to that grid first; ``result["register"]`` then names the grid and every
    image's ``"registration"`` says what was done (None: scored as read)."""
    images = [read_image(p, "rgb", what="IMAGE") for p in paths]  # read first: a typo in a path fails before a model loads
    scorer = load_scorer(spec, device=device, precision=precision, batch_size=batch_size, compile=compile)
    if is_embedding_scorer(scorer) and not (categories or scorer.categories):
        raise ConfigError("--categories: a CLIP scorer needs categories (--categories a,b,c or --categories-file F)")
    grid = grid_of(scorer.meta) if register else None
    notes: list[dict[str, Any] | None] = [None] * len(images)
    if grid is not None:
        for i, image in enumerate(images):
            drawn = register_to_grid(image, grid, fit=framing(scorer.meta))
            images[i] = drawn.image
            reg = drawn.registration
            notes[i] = ({"as_is": True, "objects": None, "polarity": None} if reg is None else
                        {"as_is": False, "objects": len(reg),
                         "polarity": "dark-on-light" if reg.inverted else "light-on-dark"})
    reward = SemanticsReward(scorer, categories=categories, prefix=prefix, suffix=suffix,
                             baseline=DEFAULT_BASELINE if baseline is None else baseline,
                             baseline_mode=baseline_mode, image_baseline=image_baseline,
                             alpha_l=alpha_l, beta_i=beta_i, tau=tau)
    results: list[dict[str, Any] | None] = [None] * len(images)
    for shape in dict.fromkeys(im.shape for im in images):  # one batch per image size
        idx = [i for i, im in enumerate(images) if im.shape == shape]
        if reward.embedding and beta_i > 0 and image_baseline is None:
            reward.reset(None, np.full(shape, 255, dtype=np.uint8))  # the empty white canvas
        out = reward.evaluate(None, np.stack([images[i] for i in idx]))
        for row, i in enumerate(idx):
            top = int(out["top_class"][row])
            results[i] = {"image": paths[i], "top_class": reward.categories[top],
                          "top_prob": float(out["top_prob"][row]), "entropy": float(out["entropy"][row]),
                          "reward": float(out["reward"][row]),
                          "probs": {c: float(p) for c, p in zip(reward.categories, out["probs"][row])},
                          "registration": notes[i]}
    registered = None if grid is None else {"env": GRID_ENV, "width": grid["width"], "height": grid["height"],
                                            "max_objects": grid["n_pixels"]}
    return {"spec": spec, "categories": list(reward.categories), "prompts": list(reward.prompts),
            "tau": reward.tau, "alpha_l": alpha_l, "beta_i": beta_i, "register": registered, "images": results}


def framing(meta: dict[str, Any]) -> bool | float:
    """How ``flatplay score`` frames a picture for a grid model: like the model's training digits,
    MNIST's 20 x 20 box in 28 x 28 (:data:`flatplay.registration.MNIST_FILL`) for a model trained on
    MNIST (its metadata's data source ``mnist:...``), the full frame otherwise (scikit-learn's digits)."""
    from flatplay.registration import MNIST_FILL

    config = meta.get("train_config")  # whatever a file holds: never trusted to be a mapping
    data = config.get("data") if isinstance(config, dict) else None
    args = data.get("init_args") if isinstance(data, dict) else None
    source = data.get("source") if isinstance(data, dict) else None
    if source is None and isinstance(args, dict):
        source = args.get("source")
    return MNIST_FILL if isinstance(source, str) and source.startswith("mnist:") else True


def grid_of(meta: dict[str, Any]) -> dict[str, Any] | None:
    """The grid params a scorer was trained on (its metadata ``render.params``) when that is a grid
    images can be registered to, else None (CLIP, Tangram, no render)."""
    render = meta.get("render") or {}
    return dict(render["params"]) if render.get("env") == GRID_ENV and render.get("params") else None


def format_table(result: dict[str, Any], max_shown: int = 5) -> str:
    """The human-readable report: one line per image, the top classes of its distribution (and,
    for a model trained on grid renders, what registration did to the image)."""
    grid = result.get("register")
    rows = [("image", "top", "p(top)", "H/log n_c") + (("registered as",) if grid else ()) + ("distribution",)]
    for r in result["images"]:
        best = sorted(r["probs"].items(), key=lambda kv: -kv[1])[:max_shown]
        dist = "  ".join(f"{c}:{p:.3f}" for c, p in best)
        if len(r["probs"]) > max_shown:
            dist += "  ..."
        how = ()
        if grid:
            note = r.get("registration") or {}
            how = ("a grid render, as is" if note.get("as_is") else
                   f"{note.get('objects')} objects, {'inverted' if note.get('polarity') == 'dark-on-light' else 'not inverted'}",)
        rows.append((r["image"], r["top_class"], f"{r['top_prob']:.3f}", f"{r['entropy']:.3f}") + how + (dist,))
    n = len(rows[0]) - 1
    widths = [max(len(row[k]) for row in rows) for k in range(n)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row[:n], widths)) + "  " + row[n] for row in rows]
    head = f"{result['spec']}  ({len(result['categories'])} categories, tau={result['tau']:g}"
    if result["alpha_l"] or result["beta_i"]:
        head += f", alpha_l={result['alpha_l']:g}, beta_i={result['beta_i']:g}"
    head += ")"
    if grid:
        head += (f"\nimages registered to the model's {grid['width']}x{grid['height']} grid first (polarity detected, "
                 f"strokes fitted to the grid, at most {grid['max_objects']} objects); --no-register scores them raw")
    return head + "\n" + "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.json not in (None, "-"):
        atomic.check_output_file(args.json, "--json")  # before the model loads, not after the scoring
    result = score_images(args.spec, args.images, categories=read_categories(args), prefix=args.prefix,
                          suffix=args.suffix, tau=_tau(args.tau), alpha_l=args.alpha_l, beta_i=args.beta_i,
                          baseline=args.baseline, baseline_mode=args.baseline_mode,
                          image_baseline=args.image_baseline, device=args.device, precision=args.precision,
                          batch_size=args.batch_size, compile=args.compile, register=args.register)
    if args.json == "-":
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
        if args.json:
            atomic.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
