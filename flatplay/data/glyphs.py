"""Glyphs: the thesis's "numbers and letters" set (36 classes, 0-9 then A-Z) drawn from fonts that
ship with matplotlib (the DejaVu family in ``mpl-data/fonts/ttf``), so no download is needed.

Every sample is augmented: a random font face, glyph size, rotation, shift and stroke width.
Images are ``uint8 [N, size, size]``, white strokes on black (the MNIST convention that
:func:`flatplay.registration.register` expects).
"""

from __future__ import annotations

import string
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from flatplay.errors import FlatplayError, check

GLYPH_CATEGORIES = list(string.digits + string.ascii_uppercase)

_FACES = ("DejaVuSans.ttf", "DejaVuSans-Bold.ttf", "DejaVuSans-Oblique.ttf", "DejaVuSerif.ttf",
          "DejaVuSerif-Bold.ttf", "DejaVuSansMono.ttf", "DejaVuSansMono-Bold.ttf")


def font_paths() -> list[Path]:
    """The bundled matplotlib font files used for glyphs."""
    import matplotlib  # only its data path; importing it at the top would slow `import flatplay.data`

    folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    paths = [folder / f for f in _FACES if (folder / f).is_file()]
    if not paths:
        raise FlatplayError(f"glyphs: no DejaVu fonts found in {folder}")
    return paths


@lru_cache(maxsize=64)
def _font(path: str, px: int):
    return ImageFont.truetype(path, px)


def draw_glyph(char: str, rng: np.random.Generator, size: int = 28, augment: bool = True) -> np.ndarray:
    """One glyph ``uint8 [size, size]``; with ``augment`` its face, scale, rotation, shift and stroke vary."""
    paths = font_paths()
    big = 4 * size  # draw large, then rotate and shrink (smooth edges)
    face = str(paths[rng.integers(len(paths))] if augment else paths[0])
    px = int(big * (rng.uniform(0.55, 0.8) if augment else 0.7))
    stroke = int(rng.integers(0, 3)) if augment else 0
    canvas = Image.new("L", (big, big), 0)
    draw = ImageDraw.Draw(canvas)
    font = _font(face, px)
    left, top, right, bottom = draw.textbbox((0, 0), char, font=font, stroke_width=stroke)
    x = (big - (right - left)) / 2 - left
    y = (big - (bottom - top)) / 2 - top
    if augment:
        x += rng.uniform(-0.08, 0.08) * big
        y += rng.uniform(-0.08, 0.08) * big
    draw.text((x, y), char, fill=255, font=font, stroke_width=stroke, stroke_fill=255)
    if augment:
        canvas = canvas.rotate(float(rng.uniform(-15, 15)), resample=Image.BILINEAR)
    return np.asarray(canvas.resize((size, size), Image.BOX), dtype=np.uint8)


def render_glyphs(n_per_class: int, seed: int = 0, size: int = 28, augment: bool = True,
                  categories: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [C * n_per_class, size, size], labels int64)``, class-major order, seeded."""
    categories = GLYPH_CATEGORIES if categories is None else categories
    check(n_per_class >= 1, f"glyphs: n_per_class must be >= 1, got {n_per_class}")
    bad = [c for c in categories if len(c) != 1]
    check(not bad, f"glyphs: categories must be single characters, got {bad}")
    rng = np.random.default_rng(seed)
    images = np.stack([draw_glyph(c, rng, size, augment) for c in categories for _ in range(n_per_class)])
    labels = np.repeat(np.arange(len(categories), dtype=np.int64), n_per_class)
    return images, labels
