"""The one reader of ``.npz`` archives that a user's file can reach (run directories' resume,
trajectory and cache files; training data such as mined negatives): never unpickles, and every way
an archive can be damaged is one :class:`FlatplayError` naming the file."""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from flatplay.errors import FlatplayError


def refuse(file: Path, problem: str) -> FlatplayError:
    """The one-line error for a damaged file: the file, then the problem."""
    return FlatplayError(f"{file}: {problem}")


def load_npz(file: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Every entry of an .npz archive, without pickle; refuses (naming ``file``) an archive that is
    missing, truncated, not an archive, lacks one of ``keys`` or holds object arrays."""
    if not file.is_file():
        raise refuse(file, "is missing" if not file.exists() else "is not a file")
    try:
        data = np.load(file, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        raise refuse(file, "is not a readable .npz archive (truncated, damaged or not written by flatplay)") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise refuse(file, "holds a single array, not an .npz archive")
    with data:
        missing = [k for k in keys if k not in data.files]
        if missing:
            raise refuse(file, f"lacks the entry {missing[0]!r}")
        out = {}
        for key in data.files:
            try:
                out[key] = data[key]
            except ValueError as e:
                problem = ("holds an object array (flatplay never writes one; it is not unpickled)"
                           if "allow_pickle" in str(e) else "is damaged")
                raise refuse(file, f"entry {key!r} {problem}") from None
            except (OSError, EOFError, zipfile.BadZipFile, zlib.error):
                raise refuse(file, f"entry {key!r} is damaged (truncated or altered)") from None
    return out
