"""Write a Tangram figure library with figures added, each solved on the pieces' lattice.

    python scripts/lattice_figures.py --out runs/figures16.json triangle rectangle parallelogram trapezoid arrow
    python scripts/lattice_figures.py --out my_library.json 'hexagon=0,1 1,0 4,0 5,1 4,2 1,2'
    FLATPLAY_FIGURES=runs/figures16.json flatplay gallery --out runs/figures16.png

Each figure is a silhouette: a name from SHAPES below, or ``NAME=X,Y X,Y ...`` with the corners in
units of the small triangle's leg (integers, edges along the axes or the diagonals, area 8: the seven
pieces'). :func:`flatplay.figures.lattice_figure` finds the seven poses that fill it; the new figures
are checked like the shipped ones (inside the canvas, no overlap) and appended to a copy of the
library in use (``--library``, default the shipped one or ``$FLATPLAY_FIGURES``), written atomically
to ``--out``. The shipped library is never changed. Everything that reads the library (training data,
the judge, which calibrates itself for a library it has no stored entry for, closeness targets,
``flatplay gallery``) reads the new file when ``FLATPLAY_FIGURES`` names it (docs/recognizability.md,
"More figures in the library").
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay.errors import ConfigError, OneLineArgumentParser, check, script_main  # noqa: E402

# silhouettes in lattice units: name -> (corners, description)
SHAPES = {
    "triangle": ([(0, 0), (4, 0), (0, 4)], "the seven pieces as one large right isosceles triangle"),
    "rectangle": ([(0, 0), (4, 0), (4, 2), (0, 2)], "the seven pieces as a rectangle twice as long as it is high"),
    "parallelogram": ([(0, 0), (4, 0), (6, 2), (2, 2)], "the seven pieces as a parallelogram with 45 degree corners"),
    "trapezoid": ([(0, 0), (6, 0), (4, 2), (2, 2)], "the seven pieces as an isosceles trapezoid"),
    "arrow": ([(1, 0), (3, 0), (3, 2), (4, 2), (2, 4), (0, 2), (1, 2)],
              "an arrow pointing up: a triangular head on a square shaft"),
}


def parse_figure(text: str) -> tuple[str, list[tuple[float, float]], str]:
    """``(name, corners, description)`` from a SHAPES name or ``NAME=X,Y X,Y ...``."""
    if "=" not in text:
        check(text in SHAPES, f"a figure is one of {sorted(SHAPES)} or NAME=X,Y X,Y ..., got {text!r}")
        corners, description = SHAPES[text]
        return text, corners, description
    name, _, spec = text.partition("=")
    check(bool(name.strip()), f"a figure needs a name before '=', got {text!r}")
    try:
        corners = [tuple(float(v) for v in point.split(",")) for point in spec.split()]
    except ValueError:
        raise ConfigError(f"corners are X,Y pairs separated by spaces, got {spec!r}") from None
    check(len(corners) >= 3 and all(len(c) == 2 for c in corners),
          f"a silhouette needs at least 3 X,Y corners, got {spec!r}")
    return name.strip(), corners, f"drawn on the tangram lattice: corners {spec.strip()}"


def build(library: dict, figures: list[str]) -> dict:
    """A copy of ``library`` (the file's data) with each figure solved and appended."""
    from flatplay import figures as F

    out = json.loads(json.dumps(library))
    for text in figures:
        name, corners, description = parse_figure(text)
        check(name not in out["figures"], f"the library already has a figure {name!r}")
        poses = F.lattice_figure(corners)
        state = np.zeros(30)
        state[:28] = poses.reshape(-1)
        check(bool(F.legal(state[None])[0]), f"{name}: the solved figure does not fit the canvas")
        out["figures"][name] = {"description": description, "poses": np.round(poses, 12).tolist()}
    return out


def _main(argv: list[str] | None) -> int:
    from flatplay import atomic
    from flatplay import figures as F

    parser = OneLineArgumentParser(prog="lattice_figures.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("figures", nargs="+", help=f"{sorted(SHAPES)} or NAME=X,Y X,Y ... (lattice units)")
    parser.add_argument("--out", required=True, help="the library file to write (JSON)")
    parser.add_argument("--library", help="the library to extend (default: the one in use)")
    args = parser.parse_args(argv)
    source = Path(args.library) if args.library else F.library_file()
    F.read_library(source)  # one line if it is no library
    library = json.loads(source.read_text(encoding="utf-8"))
    out = build(library, args.figures)
    atomic.write_json(args.out, out)
    added = [n for n in out["figures"] if n not in library["figures"]]
    print(f"lattice_figures: wrote {args.out}: {len(out['figures'])} figures ({', '.join(added)} added to {source})")
    return 0


def main(argv: list[str] | None = None) -> int:
    return script_main("lattice_figures.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
