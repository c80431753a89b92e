"""MNIST from a local folder of IDX files (no download).

The files carry torchvision's raw names, gzipped or not: ``train-images-idx3-ubyte[.gz]``,
``train-labels-idx1-ubyte[.gz]``, ``t10k-images-idx3-ubyte[.gz]``, ``t10k-labels-idx1-ubyte[.gz]``.
The IDX format: a big-endian header (two zero bytes, a type code, the number of dimensions, then
one uint32 per dimension) followed by the data. MNIST digits are white strokes on black.
"""

from __future__ import annotations

import gzip
import os
import zlib
from pathlib import Path

import numpy as np

from flatplay.atomic import write_bytes
from flatplay.data.digits import DIGIT_CATEGORIES
from flatplay.errors import FlatplayError

_FILES = {"train": ("train-images-idx3-ubyte", "train-labels-idx1-ubyte"),
          "test": ("t10k-images-idx3-ubyte", "t10k-labels-idx1-ubyte")}
_DTYPES = {0x08: np.uint8, 0x09: np.int8, 0x0B: ">i2", 0x0C: ">i4", 0x0D: ">f4", 0x0E: ">f8"}
_CODES = {np.dtype(np.uint8): 0x08, np.dtype(np.int8): 0x09}


def _find(folder: Path, name: str) -> Path:
    for candidate in (folder / name, folder / f"{name}.gz"):
        if candidate.is_file():
            return candidate
    raise FlatplayError(f"MNIST: {name}[.gz] not found in {folder} (no download; put torchvision's raw IDX files there)")


def read_idx(path: str | os.PathLike) -> np.ndarray:
    """Read one IDX file (gzipped when its name ends in ``.gz``).

    A file that is not what it claims (a ``.gz`` that is not gzip, a truncated archive or IDX body,
    a header that asks for more values than the file holds) is a one-line FlatplayError."""
    path = Path(path)
    raw = _read_gz(path) if path.suffix == ".gz" else _read(path)
    if len(raw) < 4 or raw[0] != 0 or raw[1] != 0 or raw[2] not in _DTYPES:
        raise FlatplayError(f"MNIST: {path} is not an IDX file")
    ndim = raw[3]
    start = 4 + 4 * ndim
    if ndim == 0 or len(raw) < start:
        raise FlatplayError(f"MNIST: {path} is not an IDX file (its header is cut off)")
    dims = [int.from_bytes(raw[4 + 4 * i: 8 + 4 * i], "big") for i in range(ndim)]
    dtype = np.dtype(_DTYPES[raw[2]])
    expected = int(np.prod(dims, dtype=object)) * dtype.itemsize
    if len(raw) - start != expected:
        raise FlatplayError(f"MNIST: {path} is truncated or damaged ({len(raw) - start} bytes of data for shape "
                            f"{dims}, expected {expected})")
    data = np.frombuffer(raw, dtype=dtype, offset=start)
    return data.reshape(dims).astype(dtype.newbyteorder("="))


MAX_IDX_BYTES = 1 << 30  # 1 GiB: MNIST's largest file is 47 MB unpacked; a .gz claiming more is refused


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as e:
        raise FlatplayError(f"MNIST: cannot read {path} ({e.strerror or e})") from None


def _read_gz(path: Path) -> bytes:
    """The unpacked bytes of a gzip file, at most :data:`MAX_IDX_BYTES` (no decompression bomb)."""
    try:
        with gzip.open(path, "rb") as f:
            raw = f.read(MAX_IDX_BYTES + 1)
    except (gzip.BadGzipFile, EOFError, zlib.error) as e:
        raise FlatplayError(f"MNIST: {path} is not a valid gzip file ({str(e) or type(e).__name__})") from None
    except OSError as e:
        raise FlatplayError(f"MNIST: cannot read {path} ({e.strerror or e})") from None
    if len(raw) > MAX_IDX_BYTES:
        raise FlatplayError(f"MNIST: {path} unpacks to more than {MAX_IDX_BYTES >> 20} MiB; not an MNIST file")
    return raw


def write_idx(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write ``array`` (uint8 or int8) as an IDX file, gzipped when ``path`` ends in ``.gz``."""
    array = np.ascontiguousarray(array)
    header = bytes([0, 0, _CODES[array.dtype], array.ndim]) + b"".join(
        int(d).to_bytes(4, "big") for d in array.shape)
    data = header + array.tobytes()
    write_bytes(path, gzip.compress(data) if str(path).endswith(".gz") else data)


def load_mnist(folder: str | os.PathLike, split: str = "train") -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [N, 28, 28], labels int64 [N])`` of ``split`` ("train" or "test")."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FlatplayError(f"MNIST: folder {folder} does not exist")
    if split not in _FILES:
        raise FlatplayError(f"MNIST: split must be 'train' or 'test', got {split!r}")
    images_name, labels_name = _FILES[split]
    images = read_idx(_find(folder, images_name))
    labels = read_idx(_find(folder, labels_name)).astype(np.int64)
    if images.ndim != 3 or labels.ndim != 1 or len(images) != len(labels):
        raise FlatplayError(f"MNIST: {images_name} {images.shape} and {labels_name} {labels.shape} do not match")
    if len(images) == 0 or min(images.shape[1:]) < 1:
        raise FlatplayError(f"MNIST: {images_name} in {folder} holds no images (shape {list(images.shape)})")
    outside = np.flatnonzero((labels < 0) | (labels >= len(DIGIT_CATEGORIES)))
    if len(outside):
        raise FlatplayError(f"MNIST: {labels_name} in {folder} has labels outside the classes 0-9 (e.g. "
                            f"{int(labels[outside[0]])} at index {int(outside[0])}; {len(outside)} in all)")
    return images.astype(np.uint8), labels


def has_split(folder: str | os.PathLike, split: str) -> bool:
    """Whether both files of ``split`` are present in ``folder``."""
    folder = Path(folder)
    return all((folder / n).is_file() or (folder / f"{n}.gz").is_file() for n in _FILES[split])
