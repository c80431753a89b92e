"""Scrambled digits (flatplay.data.scrambled): soft targets between one-hot and uniform, and the
number of moved cells matches the fraction; the soft-target loss equals the index-target one."""

import numpy as np
import pytest
import torch

from flatplay.data.scrambled import scramble_cells, scrambled_digits, scrambled_targets
from train.losses import regularized_loss


def _digit(m=10, n=20):
    cells = np.full((1, n, 2), -1, dtype=np.int64)
    cells[0, :m] = np.stack([np.arange(m) + 3, np.full(m, 5)], axis=-1)
    return cells


@pytest.mark.parametrize("power", [1.0, 2.0])
def test_scrambled_targets_sum_to_one_and_reach_onehot_and_uniform(power):
    t = scrambled_targets(np.array([3, 3, 7]), np.array([0.0, 1.0, 0.5]), 10, power)
    assert np.allclose(t.sum(1), 1.0)
    assert np.allclose(t[0], np.eye(10)[3])
    assert np.allclose(t[1], 0.1)
    w = 0.5 ** power
    assert np.isclose(t[2, 7], w + (1 - w) / 10) and np.isclose(t[2, 0], (1 - w) / 10)


@pytest.mark.parametrize("f", [0.0, 0.3, 0.5, 1.0])
def test_moved_cells_match_the_fraction_and_land_on_free_cells(f):
    cells = _digit()
    out, moved = scramble_cells(cells, np.array([f]), 28, 28, np.random.default_rng(0))
    k = int(round(f * 10))
    assert int(moved.sum()) == k
    assert (out[0, :10][~moved[0, :10]] == cells[0, :10][~moved[0, :10]]).all()  # the rest stay put
    assert (out[0, 10:] == -1).all()                                             # absent stays absent
    orig = {tuple(c) for c in cells[0, :10]}
    assert all(tuple(c) not in orig for c in out[0][moved[0]])                   # moved to free cells
    assert len({tuple(c) for c in out[0, :10]}) == 10                            # still distinct
    assert ((out[0, :10] >= 0) & (out[0, :10] < 28)).all()


def test_scrambled_digits_targets_follow_the_realised_fraction():
    cells = np.concatenate([_digit(10), _digit(7)])
    out, _, targets, frac = scrambled_digits(cells, np.array([1, 2]), 50, 10, 28, 28, seed=0)
    assert out.shape == (50, 20, 2) and np.allclose(targets.sum(1), 1.0)
    assert np.allclose(targets, scrambled_targets(targets.argmax(1), frac, 10))
    assert ((frac >= 0) & (frac <= 1)).all() and frac.min() < 0.2 and frac.max() > 0.8
    present = (out >= 0).all(-1).sum(1)
    assert set(present.tolist()) <= {10, 7}  # scrambling keeps the number of lit cells


def test_soft_targets_give_the_index_loss_for_onehot_and_uniform_rows():
    torch.manual_seed(0)
    logits = torch.randn(5, 10)
    target = torch.tensor([1, 4, -1, 2, -1])
    labelled = target >= 0
    soft = torch.full((5, 10), 0.1)
    soft[labelled] = torch.nn.functional.one_hot(target[labelled], 10).float()
    a = regularized_loss(logits, target, labelled, kappa=0.4)
    b = regularized_loss(logits, soft, labelled, kappa=0.4)
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-6)


def test_datamodule_adds_scrambled_digits_with_soft_targets(tmp_path):
    from helpers_data import write_tiny_mnist
    from train import DigitsGridDataModule

    write_tiny_mnist(tmp_path, n=40)
    dm = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, scrambled_size=8, val_random=4)
    dm.setup("fit")
    x, target, labelled = dm._tensors["train"]
    assert x.shape[0] == 32 + 6 + 8 and target.shape == (46, dm.num_classes)
    assert torch.allclose(target.sum(1), torch.ones(46))
    assert int(labelled.sum()) == 32 and torch.allclose(target[32:38], torch.full((6, dm.num_classes), 0.1))
    plain = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, val_random=4)
    plain.setup("fit")
    assert plain._tensors["train"][1].dtype == torch.long  # scrambled_size 0: unchanged


@pytest.mark.parametrize("k", [1, 2, 3])
def test_stray_cells_land_far_from_the_digit_and_the_rest_stay(k):
    from flatplay.data.scrambled import stray_cells

    cells = _digit()  # a horizontal stroke x 3..12 at y 5
    out, moved = stray_cells(cells, np.array([k]), 28, 28, 4.0, np.random.default_rng(k))
    assert int(moved.sum()) == k
    keep = ~moved[0, :10]
    assert (out[0, :10][keep] == cells[0, :10][keep]).all() and (out[0, 10:] == -1).all()
    stroke = cells[0, :10]
    for c in out[0][moved[0]]:  # at least 4 cells (Euclidean) from every cell of the original digit
        assert np.sqrt(((stroke - c) ** 2).sum(-1)).min() >= 4.0
    assert ((out[0, :10] >= 0) & (out[0, :10] < 28)).all() and len({tuple(c) for c in out[0, :10]}) == 10


def test_stray_cells_fall_back_to_any_free_cell_on_a_full_grid():
    from flatplay.data.scrambled import stray_cells

    xs, ys = np.meshgrid(np.arange(4), np.arange(4))
    cells = np.stack([xs.ravel(), ys.ravel()], -1)[None, :12]  # 12 of 16 cells of a 4 x 4 grid lit
    out, moved = stray_cells(cells, np.array([2]), 4, 4, 4.0, np.random.default_rng(0))
    assert int(moved.sum()) == 2 and len({tuple(c) for c in out[0]}) == 12  # no cell is 4 away: any free one


def test_stray_digits_targets_weigh_one_stray_of_twenty_at_0_95_to_the_power():
    from flatplay.data.scrambled import stray_digits

    cells = _digit(m=20, n=20)
    cells[0, 10:] = np.stack([np.arange(10) + 3, np.full(10, 6)], axis=-1)  # a 10 x 2 bar: 20 cells
    out, _, targets, frac = stray_digits(cells, np.array([4]), 60, 10, 28, 28, seed=1, power=12.0, max_strays=3)
    assert set(np.round(frac * 20).astype(int).tolist()) == {1, 2, 3}
    one = frac == 0.05
    assert np.allclose(targets[one, 4], 0.95 ** 12 + (1 - 0.95 ** 12) / 10)  # 0.54 + 0.046
    assert np.allclose(targets.sum(1), 1.0) and (out >= 0).all()


def test_datamodule_adds_stray_digits_after_the_scrambled_ones(tmp_path):
    from helpers_data import write_tiny_mnist
    from train import DigitsGridDataModule

    write_tiny_mnist(tmp_path, n=40)
    dm = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, scrambled_size=8, stray_size=5,
                              val_random=4)
    dm.setup("fit")
    x, target, labelled = dm._tensors["train"]
    assert x.shape[0] == 32 + 6 + 8 + 5 and torch.allclose(target.sum(1), torch.ones(51))
    assert int(labelled.sum()) == 32 and (target[46:].max(1).values < 0.95).all()  # every stray copy is softened
    with pytest.raises(Exception, match="stray_size must be >= 0"):
        DigitsGridDataModule(stray_size=-1)
    with pytest.raises(Exception, match="stray_ramp must be a number > 0 or null"):
        DigitsGridDataModule(stray_ramp=0)
    with pytest.raises(Exception, match="scramble_ramp must be a number > 0 or null"):
        DigitsGridDataModule(scramble_ramp="far")


def test_graded_fractions_weigh_each_moved_cell_by_its_distance_from_the_strokes():
    from flatplay.data.scrambled import graded_fractions

    cells = _digit(m=10, n=12)                          # (3..12, 5) lit, two slots absent
    moved = np.zeros((1, 12), dtype=bool)
    cells[0, 0], moved[0, 0] = (4, 6), True             # beside (4, 5): d = 1 counts 0
    assert np.allclose(graded_fractions(cells, moved, 12.0), [0.0])
    cells[0, 0] = (8, 9)                                # 4 below (8, 5): (4 - 1) / 12 = 0.25 of a cell
    assert np.allclose(graded_fractions(cells, moved, 12.0), [0.025])
    cells[0, 1], moved[0, 1] = (27, 27), True           # far corner: sqrt(15^2 + 22^2) - 1 > 12 counts 1
    assert np.allclose(graded_fractions(cells, moved, 12.0), [0.125])
    assert np.allclose(graded_fractions(cells, np.ones((1, 12), dtype=bool), 12.0), [1.0])  # nothing stayed


def test_graded_stray_targets_rise_as_the_stray_comes_back():
    from flatplay.data.scrambled import stray_digits

    cells = _digit(m=20, n=20)
    cells[0, 10:] = np.stack([np.arange(10) + 3, np.full(10, 6)], axis=-1)  # a 10 x 2 bar: 20 cells
    out, _, targets, frac = stray_digits(cells, np.array([4]), 200, 10, 28, 28, seed=2, power=12.0,
                                         max_strays=1, min_dist=1.0, ramp=12.0)
    bar = cells[0]  # distance of the one moved cell from the 19 that stayed
    d = np.array([np.sqrt(((o[(o != bar).any(1)][:, None] - o[(o == bar).all(1)][None]) ** 2).sum(-1)).min()
                  for o in out])
    assert np.allclose(frac, np.clip(d - 1, 0, 12) / 12 / 20, atol=1e-9)  # one stray, graded (ramp 12)
    near, far = targets[d <= 2, 4], targets[d >= 13, 4]
    assert near.size and far.size and near.min() > 0.9 and np.allclose(far, 0.95 ** 12 + (1 - 0.95 ** 12) / 10)
    assert np.all(np.diff(targets[np.argsort(d), 4]) <= 1e-7)             # never more sure farther away
