"""MNIST from a folder of IDX files, or downloaded there by torchvision.

The files carry torchvision's raw names, gzipped or not: ``train-images-idx3-ubyte[.gz]``,
``train-labels-idx1-ubyte[.gz]``, ``t10k-images-idx3-ubyte[.gz]``, ``t10k-labels-idx1-ubyte[.gz]``.
The IDX format: a big-endian header (two zero bytes, a type code, the number of dimensions, then
one uint32 per dimension) followed by the data. MNIST digits are white strokes on black.

A folder ``ROOT`` may hold the files itself (``../shared/data/mnist`` here) or in torchvision's
layout, ``ROOT/MNIST/raw/`` (what ``torchvision.datasets.MNIST(ROOT, download=True)`` writes):
:func:`mnist_folder` finds either, and :func:`ensure_mnist` downloads through torchvision's
``MNIST`` class when neither is there. A relative ``ROOT`` is taken relative to the folder named by
the environment variable ``FLATPLAY_DATA_ROOT`` when it is set (the rebuild scripts set it to the
repository root, because they train in another folder), else to the current folder; configs keep
the relative name, so what a checkpoint records does not depend on where the repository lives.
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

MNIST_FILES = _FILES = {"train": ("train-images-idx3-ubyte", "train-labels-idx1-ubyte"),
          "test": ("t10k-images-idx3-ubyte", "t10k-labels-idx1-ubyte")}
_DTYPES = {0x08: np.uint8, 0x09: np.int8, 0x0B: ">i2", 0x0C: ">i4", 0x0D: ">f4", 0x0E: ">f8"}
_CODES = {np.dtype(np.uint8): 0x08, np.dtype(np.int8): 0x09}


DATA_ROOT_ENV = "FLATPLAY_DATA_ROOT"
TORCHVISION_RAW = ("MNIST", "raw")  # torchvision's layout under its root


def _find(folder: Path, name: str) -> Path:
    for candidate in (folder / name, folder / f"{name}.gz"):
        if candidate.is_file():
            return candidate
    raise FlatplayError(f"MNIST: {name}[.gz] not found in {folder} ({_HINT})")


_HINT = ("put torchvision's raw IDX files there, e.g. a copy of ../shared/data/mnist, or download them with "
         "download: true")


def resolve_root(root: str | os.PathLike) -> Path:
    """``root`` as a path: a relative one under ``$FLATPLAY_DATA_ROOT`` when that is set."""
    path = Path(os.path.expanduser(str(root)))
    base = os.environ.get(DATA_ROOT_ENV)
    return Path(base) / path if base and not path.is_absolute() else path


def _holds(folder: Path, split: str) -> bool:
    return all((folder / n).is_file() or (folder / f"{n}.gz").is_file() for n in _FILES[split])


def mnist_folder(root: str | os.PathLike, split: str = "train") -> Path:
    """The folder under ``root`` that holds ``split``'s two files: ``root`` itself or
    torchvision's ``root/MNIST/raw``. A missing folder or files is one line saying what to do."""
    root = resolve_root(root)
    if split not in _FILES:
        raise FlatplayError(f"MNIST: split must be 'train' or 'test', got {split!r}")
    if not root.is_dir():
        raise FlatplayError(f"MNIST: folder {root} does not exist ({_HINT})")
    for folder in (root, root.joinpath(*TORCHVISION_RAW)):
        if _holds(folder, split):
            return folder
    missing = [n for n in _FILES[split] if not (root / n).is_file() and not (root / f"{n}.gz").is_file()]
    raise FlatplayError(f"MNIST: {root} (nor {Path(*TORCHVISION_RAW)}/ in it) lacks {missing[0]}[.gz] ({_HINT})")


def ensure_mnist(root: str | os.PathLike, download: bool = False) -> Path:
    """The folder of MNIST's training files under ``root`` (:func:`mnist_folder`); with ``download``
    and no files there yet, torchvision's ``MNIST(root, train=..., download=True)`` first fetches
    both splits into ``root/MNIST/raw`` (it checks their md5 sums). Errors are one line."""
    path = resolve_root(root)
    if download and not _holds(path, "train") and not _holds(path.joinpath(*TORCHVISION_RAW), "train"):
        try:
            from torchvision.datasets import MNIST
        except ImportError as e:
            raise FlatplayError(f"MNIST: download: true needs torchvision ({e})") from None
        try:
            path.mkdir(parents=True, exist_ok=True)
            for train in (True, False):
                MNIST(str(path), train=train, download=True)
        except Exception as e:  # noqa: BLE001 - a failed download (no network, bad md5, ...) in any form
            why = " ".join(ln.strip() for ln in str(e).splitlines() if ln.strip()) or type(e).__name__
            why = why if len(why) <= 300 else why[:297] + "..."
            raise FlatplayError(f"MNIST: download into {path / Path(*TORCHVISION_RAW)} failed ({why}); "
                                "without a network put torchvision's raw IDX files in that folder") from None
    return mnist_folder(path, "train")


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


def load_mnist(folder: str | os.PathLike, split: str = "train",
               first: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(images uint8 [N, 28, 28], labels int64 [N])`` of ``split`` ("train" or "test") from
    ``folder`` or its torchvision layout (:func:`mnist_folder`); ``first``: only the first N
    images (in the files' order, so the same from any copy that starts with the official images)."""
    folder = mnist_folder(folder, split)
    if first is not None and (isinstance(first, bool) or not isinstance(first, (int, np.integer)) or first < 1):
        raise FlatplayError(f"MNIST: first must be an integer >= 1 or null, got {first!r}")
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
    if first is not None:
        if first > len(images):
            raise FlatplayError(f"MNIST: first is {first} but {images_name} in {folder} holds {len(images)} images")
        images, labels = images[:first], labels[:first]
    return images.astype(np.uint8), labels


def has_split(folder: str | os.PathLike, split: str) -> bool:
    """Whether both files of ``split`` are present in ``folder`` or its torchvision layout."""
    folder = resolve_root(folder)
    return _holds(folder, split) or _holds(folder.joinpath(*TORCHVISION_RAW), split)
