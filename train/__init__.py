"""Training (Lightning): DataModules, FlatnetModule, ClipFinetuneModule and ``flatplay train``.

Section 3.4.7 (3.2) and Appendix E (Table E.1): entropy-regularized classifiers trained on labelled
renders plus random renders with uniform targets; every checkpoint loads through
``flatplay.scorers.load_scorer``.
"""

import importlib

# name -> module; loaded on first use, so that `flatplay train --help` / `flatplay export --help`
# (which import train.cli / train.export, and so this package) need no torch, Lightning or open_clip
_LAZY = {"ClipFinetuneModule": "train.clip_module", "ClipRendersDataModule": "train.datamodules",
         "DigitsGridDataModule": "train.datamodules", "FlatnetModule": "train.flatnet_module"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'train' has no attribute {name!r}")


__all__ = ["ClipFinetuneModule", "ClipRendersDataModule", "DigitsGridDataModule", "FlatnetModule"]
