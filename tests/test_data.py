"""Training data: MNIST IDX files, bundled digits, glyphs, random arrangements, grid registration."""

import gzip

import numpy as np
import pytest

from flatplay.data import (GLYPH_CATEGORIES, load_bundled_digits, load_mnist, read_idx, render_glyphs,
                           split_indices, uniform_targets, write_idx)
from flatplay.errors import FlatplayError
from helpers_data import write_tiny_mnist


def test_idx_round_trip_gzip_and_plain(tmp_path):
    a = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    write_idx(tmp_path / "x.gz", a)
    write_idx(tmp_path / "y", a)
    assert np.array_equal(read_idx(tmp_path / "x.gz"), a) and np.array_equal(read_idx(tmp_path / "y"), a)
    raw = gzip.decompress((tmp_path / "x.gz").read_bytes())
    assert raw[:4] == bytes([0, 0, 8, 3]) and int.from_bytes(raw[4:8], "big") == 2  # IDX header by hand


def test_mnist_loads_and_names_missing_file(tmp_path):
    images, labels = write_tiny_mnist(tmp_path, gz=False)
    got_images, got_labels = load_mnist(tmp_path)
    assert np.array_equal(got_images, images) and got_labels.tolist() == labels.tolist()
    with pytest.raises(FlatplayError, match="t10k-images-idx3-ubyte"):
        load_mnist(tmp_path, "test")


def test_bundled_digits_and_split():
    images, labels = load_bundled_digits()
    assert images.shape == (1797, 8, 8) and images.dtype == np.uint8 and images.max() == 255
    assert sorted(set(labels.tolist())) == list(range(10))
    tr, va = split_indices(1797, 0.2, seed=3)
    assert len(va) == 359 and len(tr) + len(va) == 1797 and not set(tr) & set(va)
    assert np.array_equal(split_indices(1797, 0.2, seed=3)[1], va)  # deterministic
    assert not np.array_equal(split_indices(1797, 0.2, seed=4)[1], va)


def test_glyphs_36_classes_augmented_and_seeded():
    assert GLYPH_CATEGORIES[:3] == ["0", "1", "2"] and GLYPH_CATEGORIES[-1] == "Z" and len(GLYPH_CATEGORIES) == 36
    images, labels = render_glyphs(2, seed=1)
    assert images.shape == (72, 28, 28) and labels.tolist() == np.repeat(np.arange(36), 2).tolist()
    assert all(im.max() > 128 for im in images)  # every glyph is drawn
    assert not np.array_equal(images[0], images[1])  # augmentation varies samples of one class
    again, _ = render_glyphs(2, seed=1)
    assert np.array_equal(images, again)
    # "I" (a thin bar) lights fewer pixels than "W"
    assert (images[2 * 18] > 128).sum() < (images[2 * 32] > 128).sum()


def test_uniform_targets():
    t = uniform_targets(3, 10)
    assert t.shape == (3, 10) and np.allclose(t, 0.1) and np.allclose(t.sum(1), 1)


def test_tiny_mnist_folder_trains_through_the_datamodule(tmp_path):
    """The IDX folder goes through DigitsGridDataModule: registered to the env grid, drawn by the
    env, and a few epochs of FlatnetModule separate the two shapes."""
    import lightning as L

    from train import DigitsGridDataModule, FlatnetModule

    write_tiny_mnist(tmp_path, n=120)
    dm = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=30, val_random=20, batch_size=32)
    dm.setup("fit")
    x, target, labelled = dm._tensors["train"]
    assert x.shape == (96 + 30, 1, 28, 28) and int(labelled.sum()) == 96 and (target[~labelled] == -1).all()
    # grey levels of the inverted 8 px circle renders, area-averaged to one value per cell:
    # background cells are white, (255/255 - 0.5) / 0.5 = 1
    assert float(x.max()) == 1.0 and float(x.min()) < 0.0
    assert dm.metadata()["render"]["params"]["n_pixels"] == 20
    L.seed_everything(0)
    model = FlatnetModule(lr=3e-3)
    trainer = L.Trainer(max_epochs=6, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, dm)
    assert trainer.callback_metrics["val/tp_acc"] >= 0.9


def test_datamodule_names_missing_mnist_file(tmp_path):
    from train import DigitsGridDataModule

    with pytest.raises(FlatplayError, match="train-images-idx3-ubyte"):
        DigitsGridDataModule(source=f"mnist:{tmp_path}")


def test_random_arrangements_come_from_the_env_reset_with_uniform_targets():
    from flatplay.data import random_arrangements
    from flatplay.envs import make_core

    images, targets = random_arrangements("shapegrid", {"n_pixels": 5}, 4, num_classes=10, seed=0)
    assert images.shape == (4, 224, 224, 3) and np.allclose(targets, 0.1)
    core = make_core("shapegrid", n_pixels=5)
    assert np.array_equal(images, core.render(core.reset(np.random.default_rng(0), 4)))
    # each image shows exactly n_pixels dark circles on white (inverted render)
    dark_cells = (images[:, 4::8, 4::8, 0] < 128).sum(axis=(1, 2))
    assert dark_cells.tolist() == [5, 5, 5, 5]
    timages, ttargets = random_arrangements("tangram", None, 2, num_classes=36, seed=1)
    assert timages.shape[0] == 2 and np.allclose(ttargets, 1 / 36)


def test_grid_digits_match_what_the_env_draws():
    from flatplay.data.grid import grid_dataset, render_grid
    from flatplay.envs import make_core

    params = {"width": 14, "height": 14, "size": 4, "n_pixels": 12, "invert": False}
    cache = {}
    ds = grid_dataset("digits", params, cache=cache)
    core = make_core("shapegrid", **params)
    assert ds.cells.shape == (1797, 12, 2) and ds.cells.max() < 14
    images = next(render_grid(core, ds.cells[:3], ds.values[:3]))
    assert images.shape == (3, 56, 56, 3)
    full = ds.cells[:3].min(axis=(1, 2)) >= 0  # digits that light all 12 cells render as an env state
    for i in np.nonzero(full)[0]:
        state = core.state_from_cells(ds.cells[i])
        assert np.array_equal(core.render(state[None])[0], images[i])
    assert grid_dataset("digits", params, cache=cache) is ds and len(cache) == 1  # registered once
    again = grid_dataset("digits", params)  # no cache given: registered afresh, same result
    assert again is not ds and np.array_equal(again.cells, ds.cells) and len(cache) == 1
