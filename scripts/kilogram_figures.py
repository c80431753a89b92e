"""Write a Tangram figure library with human-made, human-named tangrams from KiloGram added.

    python scripts/kilogram_figures.py --kilogram PATH/TO/kilogram --out runs/figures_kilogram.json
    python scripts/kilogram_figures.py --kilogram DIR --out F --category 'dog=dog,puppy' --agreement 0.5
    FLATPLAY_FIGURES=runs/figures_kilogram.json flatplay gallery --out runs/figures_kilogram.png

KiloGram (Ji et al., EMNLP 2022, https://github.com/lil-lab/kilogram) digitised 1,016 tangrams of
Slocum's *The Tangram Book* (2003) as SVG files of seven polygons, and had each named by at least ten
people (``full.json``: ``{tangram: [{"whole": "a bird flying", ...}, ...]}``). The tangram images are
for educational and research use (the dataset's README), so this script reads a local copy
(``--kilogram``: a checkout, or any folder with ``tangrams-svg/*.svg`` and ``full.json`` under it)
and no KiloGram figure is shipped.

A tangram joins category C when at least ``--agreement`` of its names (default 0.4) contain one of
C's words (whole words, a plural ``s`` allowed) and C is its most named category: the people's name,
not ours. Categories: those of the library in use with the word lists of ``WORDS`` below, plus any
``--category NAME=WORD,WORD``. Each SVG is converted exactly: polygons (with their SVG transforms)
in y-up coordinates, scaled so the pieces' area is the env's, each piece identified by its corners
and area and fitted by least squares (the largest corner error is reported; tangrams fitted worse
than ``--max-error`` of the set's side are left out). A tangram with a mirrored parallelogram, which
the env cannot flip, is mirrored whole. Float noise of the digitisation that makes neighbours overlap
is removed by spreading the pieces' pivots from their mean by the least factor (steps of 0.25 %, at
most ``--max-spread``) that makes the figure legal; the figure is centred in the canvas. The figures
are added with ``category`` set to a copy of the library in use (``--library``), written atomically
to ``--out`` (docs/recognizability.md, "Human-made figures").
"""

from __future__ import annotations

import json
import math
import re
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay.errors import ConfigError, OneLineArgumentParser, check, script_main  # noqa: E402

#: Words that name each category of the shipped library in people's names of a tangram.
WORDS = {
    "house": ["house", "home", "building", "barn", "church", "hut", "cabin", "cottage"],
    "tree": ["tree", "pine", "fir"],
    "bird": ["bird", "eagle", "crow", "parrot", "pelican", "chicken", "hen", "rooster", "pigeon", "owl",
             "penguin", "flamingo", "heron", "stork", "crane", "ostrich", "seagull", "hummingbird"],
    "fish": ["fish", "whale", "shark", "dolphin"],
    "boat": ["boat", "ship", "sailboat", "yacht", "sail", "canoe"],
    "cat": ["cat", "kitten", "kitty"],
    "rabbit": ["rabbit", "bunny", "hare"],
    "swan": ["swan", "duck", "goose"],
    "candle": ["candle"],
    "heart": ["heart"],
    "square": ["square"],
}


# --- the SVG files -------------------------------------------------------------------------------
def _matrix(text: str | None) -> np.ndarray:
    if not text:
        return np.eye(3)
    m = re.fullmatch(r"\s*matrix\(([^)]*)\)\s*", text)
    check(m is not None, f"an SVG transform must be matrix(a, b, c, d, e, f), got {text!r}")
    a, b, c, d, e, f = (float(v) for v in re.split(r"[\s,]+", m.group(1).strip()))
    return np.array([[a, c, e], [b, d, f], [0.0, 0.0, 1.0]])


def svg_polygons(path: Path) -> list[np.ndarray]:
    """The polygons ``[k, 2]`` of an SVG file, transforms applied, y up."""
    out: list[np.ndarray] = []

    def walk(node: ET.Element, m: np.ndarray) -> None:
        m = m @ _matrix(node.get("transform"))
        if node.tag.rsplit("}", 1)[-1] == "polygon":
            pts = np.array([float(v) for v in re.split(r"[\s,]+", node.get("points", "").strip())]).reshape(-1, 2)
            pts = (m @ np.c_[pts, np.ones(len(pts))].T).T[:, :2]
            out.append(pts * np.array([1.0, -1.0]))
        for child in node:
            walk(child, m)

    try:
        walk(ET.parse(path).getroot(), np.eye(3))
    except (ET.ParseError, ValueError) as e:
        raise ConfigError(f"{path}: not a readable SVG of polygons ({e})") from None
    return out


def _corners(points: np.ndarray, tol: float = 0.02) -> np.ndarray:
    """The polygon's true corners: repeated points and points within ``tol`` of the polygon's size
    off the line through their neighbours dropped."""
    keep = [p for i, p in enumerate(points) if i == 0 or np.linalg.norm(p - points[i - 1]) > 1e-9]
    if len(keep) > 1 and np.linalg.norm(keep[0] - keep[-1]) < 1e-9:
        keep = keep[:-1]
    pts = np.array(keep)
    size = float(np.ptp(pts, 0).max()) if len(pts) else 0.0
    changed = True
    while changed and len(pts) > 3:
        changed = False
        for i in range(len(pts)):
            a, b, c = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
            off = abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]) / (np.linalg.norm(c - a) + 1e-12)
            if off < tol * size:
                pts = np.delete(pts, i, 0)
                changed = True
                break
    return pts


def _fit(piece: int, corners: np.ndarray) -> tuple[float, np.ndarray]:
    """``(largest corner error, pose [4])``: the least-squares pose of ``piece`` on ``corners``
    (every cyclic order and orientation; the flip only for the parallelogram, the other pieces are
    mirror-symmetric)."""
    from flatplay.envs import geometry as geo

    base = geo.BASE_SHAPES[piece][geo.REAL_VERTEX[piece]]
    pivot = corners.mean(0)
    target = corners - pivot
    best = (math.inf, np.zeros(4))
    for flipped in ((0.0, 1.0) if piece == 6 else (0.0,)):
        local = base * np.array([-1.0 if flipped else 1.0, 1.0])
        for order in (target, target[::-1]):
            for shift in range(len(base)):
                t = np.roll(order, shift, 0)
                theta = math.atan2((local[:, 0] * t[:, 1] - local[:, 1] * t[:, 0]).sum(), (local * t).sum())
                c, s = math.cos(theta), math.sin(theta)
                err = float(np.abs(local @ np.array([[c, s], [-s, c]]) - t).max())
                if err < best[0]:
                    best = (err, np.array([pivot[0], pivot[1], (theta / math.pi) % 2.0, flipped]))
    return best


def convert(path: Path, max_spread: float = 1.05) -> tuple[np.ndarray, dict]:
    """A KiloGram SVG as a legal Tangram state ``[30]`` centred in the canvas, and how it was fitted
    (``error``: largest corner error over the set's side; ``mirrored``; ``spread``)."""
    from flatplay import figures as F
    from flatplay.envs import geometry as geo

    polys = [_corners(p) for p in svg_polygons(path)]
    check(len(polys) == 7, f"{path.name}: a tangram has 7 polygons, got {len(polys)}")
    check(all(len(p) in (3, 4) for p in polys), f"{path.name}: pieces must have 3 or 4 corners, "
                                                 f"got {[len(p) for p in polys]}")
    areas = np.array([float(geo.polygon_areas(p)) for p in polys])
    scale = geo.SCALE / math.sqrt(areas.sum())
    polys = [p * scale for p in polys]
    share = areas / areas.sum()
    tri = sorted((i for i, p in enumerate(polys) if len(p) == 3), key=lambda i: -share[i])
    quad = [i for i, p in enumerate(polys) if len(p) == 4]
    check(len(tri) == 5 and len(quad) == 2, f"{path.name}: a tangram has 5 triangles and 2 quadrilaterals")
    want = F.piece_area_fractions()
    check(np.all(np.abs(share[tri] - want[:5]) <= 0.15 * want[:5]),
          f"{path.name}: the triangles' areas {np.round(share[tri], 3).tolist()} are not a tangram's")

    def squareness(p: np.ndarray) -> float:
        e = np.roll(p, -1, 0) - p
        e = e / np.linalg.norm(e, axis=1, keepdims=True)
        return float(np.abs((e * np.roll(e, -1, 0)).sum(1)).max())

    order = tri + sorted(quad, key=lambda i: squareness(polys[i]))  # PIECE_NAMES order
    mirrored = False
    for _ in range(2):
        fits = [_fit(piece, polys[i]) for piece, i in enumerate(order)]
        poses = np.array([pose for _, pose in fits])
        if poses[6, 3] < 0.5:
            break
        polys = [p * np.array([-1.0, 1.0]) for p in polys]
        mirrored = True
    state = np.zeros(30)
    state[:28] = poses.reshape(-1)
    low, high = F.figure_bounds(state)
    state[:28].reshape(7, 4)[:, :2] += 0.5 - (low + high) / 2
    base, spread = state.copy(), 1.0
    while not F.legal(state[None])[0] and spread < max_spread:
        spread = round(spread + 0.0025, 6)
        p = base[:28].reshape(7, 4).copy()
        centre = p[:, :2].mean(0)
        p[:, :2] = centre + (p[:, :2] - centre) * spread
        state[:28] = p.reshape(-1)
    error = max(err for err, _ in fits) / geo.SCALE
    return state, {"error": error, "mirrored": mirrored, "spread": spread, "legal": bool(F.legal(state[None])[0])}


# --- the names -----------------------------------------------------------------------------------
def name_votes(names: list[str], words: dict[str, list[str]]) -> Counter:
    """How many of ``names`` mention each category (whole words, a plural ``s`` allowed)."""
    lookup = {w: c for c, ws in words.items() for w in ws}
    votes: Counter = Counter()
    for text in names:
        tokens = re.findall(r"[a-z]+", text.lower())
        hit = {lookup[t] for t in tokens if t in lookup} | {lookup[t[:-1]] for t in tokens
                                                             if t.endswith("s") and t[:-1] in lookup}
        votes.update(hit)
    return votes


def pick_category(names: list[str], words: dict[str, list[str]], agreement: float) -> tuple[str | None, int]:
    """``(category or None, votes)``: the most named category if at least ``agreement`` of the names
    mention it (a tie between the top two is no agreement)."""
    top = name_votes(names, words).most_common(2)
    if not top or top[0][1] < agreement * len(names) or (len(top) > 1 and top[1][1] == top[0][1]):
        return None, top[0][1] if top else 0
    return top[0][0], top[0][1]


def find_data(root: Path) -> tuple[Path, Path]:
    """``(folder of tangrams-svg, full.json)`` somewhere under ``root``."""
    check(root.is_dir(), f"--kilogram {root} is not a folder (a checkout of https://github.com/lil-lab/kilogram)")
    svgs = sorted(p for p in root.rglob("tangrams-svg") if p.is_dir())
    full = sorted(p for p in root.rglob("full.json") if p.is_file())
    check(bool(svgs) and bool(full), f"--kilogram {root} has no tangrams-svg folder and full.json "
                                     "(clone https://github.com/lil-lab/kilogram)")
    return svgs[0], full[0]


def build(library: dict, root: Path, words: dict[str, list[str]], agreement: float, max_error: float,
          max_spread: float, only: list[str] | None = None) -> tuple[dict, Counter]:
    """A copy of ``library`` with every KiloGram tangram that people agree shows one of the
    categories; and counts of what was added and left out (by reason)."""
    svg_dir, full = find_data(root)
    try:
        annotations = json.loads(full.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ConfigError(f"{full}: cannot read ({e})") from None
    check(isinstance(annotations, dict), f"{full}: expected {{tangram: [annotations]}}")
    out = json.loads(json.dumps(library))
    tally: Counter = Counter()
    for tangram in sorted(annotations):
        names = [a.get("whole", "") for a in annotations[tangram] if isinstance(a, dict)]
        category, votes = pick_category(names, words, agreement)
        svg = svg_dir / f"{tangram}.svg"
        if category is None:
            tally["left out: no agreed category"] += 1
            continue
        if only and category not in only:
            tally["left out: not in --only"] += 1
            continue
        if not svg.is_file():
            tally["left out: no SVG"] += 1
            continue
        try:
            state, info = convert(svg, max_spread)
        except ConfigError:
            tally["left out: not a tangram of the seven pieces"] += 1
            continue
        if info["error"] > max_error or not info["legal"]:
            tally["left out: fitted worse than --max-error or overlapping"] += 1
            continue
        name = f"{category}-{tangram}"
        check(name not in out["figures"], f"the library already has a figure {name!r}")
        shown = ", ".join(sorted({n.strip().lower() for n in names})[:6])
        out["figures"][name] = {
            "category": category,
            "description": f"KiloGram tangram {tangram} (Slocum 2003): {votes} of {len(names)} people named "
                           f"a {category} ({shown}, ...); corner error {info['error']:.4f} of the side"
                           + (", mirrored" if info["mirrored"] else "") + f", spread {info['spread']:.4f}",
            "poses": np.round(state[:28].reshape(7, 4), 12).tolist(),
        }
        tally[f"added: {category}"] += 1
    return out, tally


def _main(argv: list[str] | None) -> int:
    from flatplay import atomic
    from flatplay import figures as F

    parser = OneLineArgumentParser(prog="kilogram_figures.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--kilogram", required=True, help="a local copy of https://github.com/lil-lab/kilogram")
    parser.add_argument("--out", required=True, help="the library file to write (JSON)")
    parser.add_argument("--library", help="the library to extend (default: the one in use)")
    parser.add_argument("--category", action="append", default=[], metavar="NAME=WORD,WORD",
                        help="another category (or another word list for one) named by these words")
    parser.add_argument("--only", nargs="+", metavar="CATEGORY", help="add figures of these categories only")
    parser.add_argument("--agreement", type=float, default=0.4,
                        help="share of a tangram's names that must name its category (default 0.4)")
    parser.add_argument("--max-error", type=float, default=0.02,
                        help="largest corner error of a fitted piece, in units of the set's side (default 0.02)")
    parser.add_argument("--max-spread", type=float, default=1.05,
                        help="largest factor the pivots may be spread by to remove overlaps (default 1.05)")
    args = parser.parse_args(argv)
    check(0.0 < args.agreement <= 1.0, f"--agreement must be in (0, 1], got {args.agreement}")
    check(args.max_error > 0 and args.max_spread >= 1.0, "--max-error must be > 0 and --max-spread >= 1")
    source = Path(args.library) if args.library else F.library_file()
    F.read_library(source)  # one line if it is no library
    library = json.loads(source.read_text(encoding="utf-8"))
    categories = list(dict.fromkeys(v.get("category", n) for n, v in library["figures"].items()))
    words = {c: list(WORDS.get(c, [c])) for c in categories}
    for spec in args.category:
        name, _, listed = spec.partition("=")
        check(bool(name.strip()) and bool(listed.strip()), f"--category is NAME=WORD,WORD, got {spec!r}")
        words[name.strip()] = [w.strip().lower() for w in listed.split(",") if w.strip()]
    if args.only:
        unknown = [c for c in args.only if c not in words]
        if unknown:
            raise ConfigError(f"--only names categories {sorted(words)}, got {unknown[0]!r}")
    out, tally = build(library, Path(args.kilogram), words, args.agreement, args.max_error, args.max_spread,
                       args.only)
    added = len(out["figures"]) - len(library["figures"])
    check(added > 0, f"no KiloGram tangram was named one of {sorted(words)} by at least {args.agreement:.0%} of people")
    atomic.write_json(args.out, out)
    lines = ", ".join(f"{k.split(': ', 1)[1]} {v}" for k, v in sorted(tally.items()) if k.startswith("added"))
    left = ", ".join(f"{k.split(': ', 1)[1]} {v}" for k, v in sorted(tally.items()) if k.startswith("left"))
    print(f"kilogram_figures: wrote {args.out}: {len(out['figures'])} figures, {added} from KiloGram ({lines}); "
          f"left out: {left}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return script_main("kilogram_figures.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
