"""Shared fixtures: tiny random reward models built once per test session (see helpers_clip), and
the hypothesis profiles of the property-based tests.

Hypothesis profiles: "default" (what every run uses) keeps the fuzz suites fast, a few dozen
examples each and no per-example deadline (the machine is shared); ``pytest
--hypothesis-profile deep`` runs many more examples for a long search.
"""

import logging
import sys

import pytest
import torch
from hypothesis import HealthCheck, settings

from helpers_clip import make_tiny_clip_dir, make_tiny_flatnet_export

torch.set_num_threads(1)

# database=None: no .hypothesis/ folder in the work tree (a failure prints its reproducing example)
settings.register_profile("default", max_examples=15, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("deep", max_examples=400, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="session")
def tiny_clip_spec(tmp_path_factory) -> str:
    """``"openclip:local-dir:PATH"`` of a random tiny CLIP (64 x 64 input, embed 32)."""
    return make_tiny_clip_dir(tmp_path_factory.mktemp("tiny_clip"))


@pytest.fixture(scope="session")
def tiny_flatnet_export(tmp_path_factory):
    """Path of a random compact flatnet export (digits 0-9, default ShapeGridWorld meta)."""
    return make_tiny_flatnet_export(tmp_path_factory.mktemp("tiny_flatnet") / "flatnet.safetensors")


@pytest.fixture(autouse=True)
def lightning_logs_to_current_stderr():
    """Lightning puts a StreamHandler on its loggers bound to the sys.stderr of the moment it is
    imported; when that was an earlier test's captured stream (closed since), every later log line is
    a "Logging error" traceback. Point those handlers at this test's stderr."""
    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        for handler in logging.getLogger(name).handlers:
            if isinstance(handler, logging.StreamHandler) and not isinstance(handler, logging.FileHandler):
                handler.stream = sys.stderr  # not setStream: it flushes the closed stream
    yield
