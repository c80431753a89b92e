"""``flatplay export CKPT OUT.safetensors``: a training checkpoint to the portable scorer format.

The export holds the network weights (without the ``net.`` prefix) and the checkpoint metadata as
``__metadata__["flatplay"]`` (docs/INTERFACES.md); it loads with ``load_scorer(OUT)`` and needs no
Lightning.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from flatplay.atomic import check_output_file
from flatplay.errors import FlatplayError, OneLineArgumentParser


def export(ckpt: str | Path, out: str | Path) -> Path:
    """Write ``out`` from the Lightning checkpoint ``ckpt``; returns ``out``.

    Everything is checked before ``out`` is written: the output path (not a folder, a device, a
    read-only place), the checkpoint (:func:`~flatplay.scorers.checkpoint.read_checkpoint`) and
    that its weights build the scorer its metadata describes (the export then loads with
    ``load_scorer``)."""
    from flatplay.scorers.checkpoint import read_checkpoint, save_export  # torch: keeps `export --help` light
    from flatplay.scorers.kinds import LoadOptions, get_kind

    ckpt, out = Path(ckpt), Path(out)
    if ckpt.is_dir():
        raise FlatplayError(f"checkpoint {ckpt} is a folder, not a file")
    if not ckpt.exists():
        raise FlatplayError(f"checkpoint {ckpt} does not exist")
    if out.suffix != ".safetensors":
        raise FlatplayError(f"output must end in .safetensors, got {out}")
    check_output_file(out, "output")  # before the checkpoint is read
    if out.exists() and os.path.samefile(out, ckpt):
        raise FlatplayError(f"output {out} is the checkpoint itself")
    state_dict, meta = read_checkpoint(ckpt)
    row = get_kind(meta["kind"], f"checkpoint {ckpt}")
    if row.from_checkpoint is not None:  # the weights must fit the metadata's architecture
        row.from_checkpoint(state_dict, meta, LoadOptions(source=str(ckpt)))
    save_export(out, state_dict, meta)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = OneLineArgumentParser(prog="flatplay export", description=__doc__.splitlines()[0])
    parser.add_argument("ckpt", help="a .ckpt written by flatplay train")
    parser.add_argument("out", help="the portable .safetensors file to write")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    out = export(args.ckpt, args.out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0
