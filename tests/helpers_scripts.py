"""Loading a script (scripts/*.py, tests/bench/*.py) as a module for its tests, and the shared MNIST copy."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED_MNIST = ROOT.parent / "shared" / "data" / "mnist"  # ../shared/data/mnist (issue 21), where present


def load_script(path):
    """The script at ``path`` (relative to the repository root, or absolute) as a fresh module."""
    path = ROOT / path
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
