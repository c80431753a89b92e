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


# --- graded assemblies (issue 20): nudged figures and their targets -----------------------------------
def test_nudged_figures_are_valid_states_with_the_errors_they_claim():
    from flatplay.figures import nudge_pieces, place_figure

    core = TangramCore()
    rng = np.random.default_rng(0)
    for name in figure_names():
        base = place_figure(figure_state(name, core), rng, 0.15, mirror=True)
        for _ in range(5):
            k = int(rng.integers(1, 8))
            pieces = rng.choice(7, size=k, replace=False)
            shift, turn = rng.uniform(0.0, 0.2, k), rng.uniform(0.0, 0.2, k)
            state, errors = nudge_pieces(base, rng, pieces, shift, turn)
            assert_legal(core, state[None])  # inside the canvas, no two pieces overlap
            verts, slots = core.vertices(state), core.vertices(base)
            for p in range(7):  # each piece's error is its mean corner distance from its slot
                real = geo.REAL_VERTEX[p]
                moved = np.linalg.norm(verts[p][real] - slots[p][real], axis=-1).mean()
                assert errors[p] == pytest.approx(moved, abs=1e-12), (name, p)
                if p not in pieces:
                    assert moved == 0.0


def test_a_nudge_that_would_leave_the_canvas_is_halved_until_it_fits_or_dropped():
    from flatplay.figures import nudge_pieces

    core = TangramCore()
    state = figure_state("square", core)
    for seed in range(5):
        out, errors = nudge_pieces(state, np.random.default_rng(seed), [0], np.array([5.0]), np.array([0.0]))
        assert_legal(core, out[None])  # a jump of five canvases, halved until it fits, or dropped
        halvings = [5.0 / 2 ** k for k in range(8)]
        assert errors[0] == 0.0 or (errors[0] < 1.0 and min(abs(errors[0] - h) for h in halvings) < 1e-9)


def test_assembly_weight_by_hand():
    from flatplay.figures import assembly_weight, piece_area_fractions

    area = piece_area_fractions()
    assert area.sum() == pytest.approx(1.0) and area[0] == pytest.approx(0.25) and area[3] == pytest.approx(1 / 16)
    assert assembly_weight(np.zeros(7), 0.03) == pytest.approx(1.0)
    far = np.zeros(7)
    far[0] = 1.0  # one large triangle far from its slot: the other 3/4 of the area is in place
    assert assembly_weight(far, 0.03) == pytest.approx(0.75)
    one_sigma = np.zeros(7)
    one_sigma[0] = 0.03  # a large triangle one sigma off counts exp(-1)
    assert assembly_weight(one_sigma, 0.03) == pytest.approx(0.75 + 0.25 * np.exp(-1.0))
    assert assembly_weight(np.full(7, 10.0), 0.03) == pytest.approx(0.0)


def test_nudged_training_targets_grow_as_pieces_come_home():
    """ClipRendersDataModule(nudge_size=...): soft targets ``w * onehot + (1 - w) * uniform`` with
    ``w = assembly_weight ** partial_power``, recomputed here from the states it drew."""
    from train.datamodules import ClipRendersDataModule

    from flatplay.figures import assembly_weight, nudged_figures
    from flatplay.data.splits import split_indices

    dm = ClipRendersDataModule(labelled="figures", env="tangram", random_size=0, val_random=2, image_size=32,
                               figure_augmentations=2, max_shift=None, nudge_size=40, seed=3)
    dm.setup()
    x, target, labelled = dm._tensors["train"]
    nudged = target[-40:].numpy()
    assert np.allclose(nudged.sum(1), 1.0) and not labelled[-40:].any()
    # the same draw again (seed + 6 on the training split) gives the states; their targets by hand
    states, labels, _ = dm._figure_states()
    tr, _ = split_indices(len(states), dm.hparams.val_fraction, dm.hparams.seed)
    pick, drawn, errors = nudged_figures(states[tr], np.random.default_rng(3 + 6), 40, 0.005, 0.25, 0.25)
    assert_legal(TangramCore(), drawn)
    w = assembly_weight(errors, 0.03) ** 2.0
    expect = np.repeat(((1 - w) / 11)[:, None], 11, axis=1)
    expect[np.arange(40), labels[tr][pick]] += w
    assert np.allclose(nudged, expect, atol=1e-6)
    assert w.std() > 0.05  # graded, not all or nothing
