"""Reading image files: the one place flatplay turns a PNG, JPEG or GIF into pixels.

:func:`read_image` returns ``uint8 [h, w, 3]`` (``mode="rgb"``) or ``uint8 [h, w]``
(``mode="grey"``) for every kind of file the commands and data modules meet (``flatplay register``,
``flatplay score``, the image baseline of (2.22), image sets and ImageFolder training data), with
one rule for each case:

* **grey, RGB, palette, 1-bit**: decoded by Pillow; a palette is looked up, 1-bit becomes 0 / 255,
  grey is repeated into three channels for ``"rgb"``.
* **alpha** (RGBA, grey+alpha, a palette with a transparent entry): composited on **white**,
  ``c' = a c + (1 - a) 255`` with ``a = alpha / max``. A transparent background reads as a white
  canvas, the colour of an empty render.
* **16-bit** PNG (grey or colour, with or without alpha): values are scaled by the type's range,
  ``v' = v 255 / 65535`` (65535 -> 255, 32768 -> 128), never by the image's own maximum. Pillow
  keeps only the high byte of 16-bit colour, so once Pillow has decoded such a file (which checks
  it), its values are taken from OpenCV, which keeps all 16 bits.
* **GIF**: the first frame. **JPEG**: its EXIF orientation is applied (the image as a viewer shows it).
* **grey** from colour: the mean of the three channels, the grey flatnet and registration use.

All conversions run in float64 on the decoded values and round once to the nearest integer (halves
up). A file that is missing or cannot be decoded raises a one-line :class:`FlatplayError` whose
message starts with ``what`` (the option or argument that named the file).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageOps

from flatplay.errors import ConfigError, FlatplayError, check_input

MODES = ("rgb", "grey")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Pillow modes -> the mode they are converted to before reading their values
_CONVERT = {"1": "L", "P": "RGB", "PA": "RGBA", "La": "LA", "RGBa": "RGBA", "RGBX": "RGB", "CMYK": "RGB",
            "YCbCr": "RGB", "LAB": "RGB", "HSV": "RGB"}
_SIXTEEN_BIT = ("I;16", "I;16L", "I;16B", "I;16N")
# what Pillow and OpenCV raise for a file they cannot decode (OSError includes Pillow's
# UnidentifiedImageError; DecompressionBombError: a header claiming more pixels than Pillow allocates)
_DECODE_ERRORS = (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError,
                  Image.DecompressionBombWarning, cv2.error)


def read_image(path: str | os.PathLike, mode: str = "rgb", *, what: str = "image") -> np.ndarray:
    """The image file ``path`` as ``uint8 [h, w, 3]`` (``mode="rgb"``) or ``uint8 [h, w]`` (``"grey"``).

    See the module docstring for alpha (composited on white), 16-bit files (scaled by 65535),
    palettes and GIFs. ``what`` starts every error message (e.g. ``"IMAGE"``, ``"semantics:
    image_baseline"``).
    """
    if mode not in MODES:
        raise ConfigError(f"mode: expected one of {list(MODES)}, got {mode!r}")
    path = check_input(path, f"{what}: image file")
    try:
        values, top = _decode(path)
        if top == 255 and _png_bit_depth(path) == 16:  # 16-bit colour that Pillow reduced to 8 bits
            values, top = _decode_png16(path)
    except _DECODE_ERRORS as e:
        reason = str(e).strip().splitlines()[0][:120] if str(e).strip() else type(e).__name__
        raise FlatplayError(f"{what}: image file {str(path)!r} could not be read as an image ({reason})") from None
    return _to_uint8(values, top, mode)


def _png_bit_depth(path: Path) -> int | None:
    """The bit depth in a PNG's header (byte 24, in IHDR), or None for other files."""
    with open(path, "rb") as f:
        head = f.read(26)
    if len(head) < 26 or not head.startswith(_PNG_SIGNATURE) or head[12:16] != b"IHDR":
        return None
    return head[24]


def _decode(path: Path) -> tuple[np.ndarray, int]:
    """Pillow: ``(values [h, w, c], max)`` with c = 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA).
    An image larger than Pillow's decompression-bomb limit (89 M pixels) is refused, not warned about."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pillow's notices about damaged metadata: the file decodes or raises
        warnings.simplefilter("error", Image.DecompressionBombWarning)
        with Image.open(path) as im:
            return _values(im)


def _values(im: Image.Image) -> tuple[np.ndarray, int]:
    """:func:`_decode` of an opened image."""
    im = ImageOps.exif_transpose(im)  # JPEG orientation; a no-op for files without it
    if im.mode == "P" and "transparency" in im.info:
        im = im.convert("RGBA")
    elif im.mode in _CONVERT:
        im = im.convert(_CONVERT[im.mode])
    if im.mode in _SIXTEEN_BIT:
        return np.asarray(im).astype(np.uint16)[..., None], 65535
    if im.mode not in ("L", "LA", "RGB", "RGBA"):
        raise ValueError(f"{im.mode} pixels are not supported (8- or 16-bit grey, RGB, RGBA or palette)")
    values = np.asarray(im)
    return (values[..., None] if values.ndim == 2 else values), 255


def _decode_png16(path: Path) -> tuple[np.ndarray, int]:
    """OpenCV for 16-bit PNGs: ``(values [h, w, c], 65535)``, channels reordered to grey / RGB(A)."""
    data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if data is None:
        raise ValueError("OpenCV could not decode this 16-bit PNG")
    if data.ndim == 2:
        return data[..., None], 65535
    order = [2, 1, 0, 3][:data.shape[-1]]  # BGR(A) -> RGB(A)
    return data[..., order], 65535


def _to_uint8(values: np.ndarray, top: int, mode: str) -> np.ndarray:
    """Composite alpha on white, scale ``[0, top]`` to ``[0, 255]``, average to grey; round once."""
    channels = values.shape[-1]
    if top == 255 and channels in (1, 3):  # plain 8-bit: the values are the answer
        colour = values
        if mode == "grey" and channels == 3:
            return _round(colour.astype(np.float64).mean(axis=-1))
        if mode == "grey":
            return np.ascontiguousarray(colour[..., 0])
        return np.ascontiguousarray(np.repeat(colour, 3, axis=-1) if channels == 1 else colour)
    x = values.astype(np.float64)
    colour = x[..., :-1] if channels in (2, 4) else x
    if channels in (2, 4):
        alpha = x[..., -1:] / top
        colour = alpha * colour + (1.0 - alpha) * top  # over white
    colour = colour * (255.0 / top)
    if mode == "grey":
        return _round(colour.mean(axis=-1))
    return _round(np.repeat(colour, 3, axis=-1) if colour.shape[-1] == 1 else colour)


def _round(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.clip(np.floor(x + 0.5), 0, 255).astype(np.uint8))
