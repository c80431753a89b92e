"""The Tangram figure library (flatplay/data/files/figures.json) and the gallery command."""

import subprocess
import sys

import cv2
import numpy as np
import pytest

from flatplay.envs import geometry as geo
from flatplay.envs.tangram import TangramCore
from flatplay.errors import ConfigError
from flatplay.figures import figure_names, figure_poses, figure_state
from test_tangram import assert_legal


def test_library_has_the_named_figures():
    names = figure_names()
    assert len(names) >= 10 and len(set(names)) == len(names)
    assert {"house", "tree", "bird", "fish", "boat", "cat", "rabbit", "swan", "candle", "heart"} <= set(names)
    with pytest.raises(ConfigError, match="figure"):
        figure_state("dragon")


@pytest.mark.parametrize("name", figure_names())
def test_figure_is_legal_reachable_and_renders(name):
    core = TangramCore()
    state = figure_state(name, core)
    assert state.shape == (30,) and state[28] == core.movable[0]
    assert_legal(core, state[None])  # in the canvas, no overlap (independent clip-area check)
    poses = figure_poses(name)
    assert ((poses[:, 2] >= 0) & (poses[:, 2] < 2)).all()
    assert (poses[:, 3] == 0).all()  # no flipped piece: reachable with the default flip=False
    assert TangramCore(initial_figure=name).reset(np.random.default_rng(0), 1).shape == (1, 30)
    image = core.render(state)
    coloured = (image != 255).any(-1)
    # all seven pieces are visible: area 0.0625 of the canvas -> ~3136 px at 224 px
    assert abs(coloured.sum() - 0.0625 * 224 ** 2) < 0.1 * 0.0625 * 224 ** 2
    assert {tuple(c) for c in image[coloured]} == set(geo.COLORS)


def test_gallery_command_writes_the_image(tmp_path):
    out = tmp_path / "gallery.png"
    run = subprocess.run([sys.executable, "-m", "flatplay.cli", "gallery", "--out", str(out),
                          "--figures", "house", "tree", "heart", "--columns", "2", "--size", "112"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    image = cv2.imread(str(out))
    assert image.shape == (2 * (112 + 28), 2 * 112, 3)
    assert (image[:112, :112] != 255).any() and (image[112 + 28:, 112:] == 255).all()  # 3 tiles, 1 empty
    bad = subprocess.run([sys.executable, "-m", "flatplay.cli", "gallery", "--out", str(out), "--mode", "sepia"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--mode" in bad.stderr and "Traceback" not in bad.stderr
