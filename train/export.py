"""``flatplay export CKPT OUT.safetensors``: a training checkpoint to the portable scorer format.

The export holds the network weights (without the ``net.`` prefix) and the checkpoint metadata as
``__metadata__["flatplay"]`` (docs/INTERFACES.md); it loads with ``load_scorer(OUT)`` and needs no
Lightning.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from flatplay.atomic import check_output_file
from flatplay.errors import FlatplayError


def export(ckpt: str | Path, out: str | Path) -> Path:
    """Write ``out`` from the Lightning checkpoint ``ckpt``; returns ``out``."""
    from flatplay.scorers.checkpoint import read_checkpoint, save_export  # torch: keeps `export --help` light

    ckpt, out = Path(ckpt), Path(out)
    if ckpt.is_dir():
        raise FlatplayError(f"export: checkpoint {ckpt} is a folder, not a file")
    if not ckpt.exists():
        raise FlatplayError(f"export: checkpoint {ckpt} does not exist")
    if out.suffix != ".safetensors":
        raise FlatplayError(f"export: output must end in .safetensors, got {out}")
    check_output_file(out, "export: output")  # before the checkpoint is read
    if out.exists() and os.path.samefile(out, ckpt):
        raise FlatplayError(f"export: output {out} is the checkpoint itself")
    state_dict, meta = read_checkpoint(ckpt)
    save_export(out, state_dict, meta)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flatplay export", description=__doc__.splitlines()[0])
    parser.add_argument("ckpt", help="a .ckpt written by flatplay train")
    parser.add_argument("out", help="the portable .safetensors file to write")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    out = export(args.ckpt, args.out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0
