"""ClipRendersDataModule sources beyond grid digits: Tangram figures and a user ImageFolder."""

import cv2
import numpy as np
import pytest
import torch

from flatplay.errors import ConfigError
from flatplay.figures import figure_names
from train.datamodules import ClipRendersDataModule


def _batch(dm):
    dm.setup("fit")
    return next(iter(dm.train_dataloader()))


def test_figure_library_renders_are_labelled_by_figure_name():
    dm = ClipRendersDataModule(labelled="figures", env="tangram", random_size=4, val_random=2,
                               image_size=64, figure_augmentations=2, batch_size=64)
    images, target, labelled = _batch(dm)
    assert dm.categories == figure_names()
    assert images.shape[1:] == (64, 64, 3) and images.dtype == torch.uint8
    # labels are figure indices; random renders carry none (-1)
    n_fig = len(figure_names())
    assert set(target[labelled].tolist()) <= set(range(n_fig)) and int((~labelled).sum()) <= 4
    assert (target[~labelled] == -1).all()


def test_image_folder_names_are_the_categories(tmp_path):
    rng = np.random.default_rng(0)
    for name in ("cat", "dog"):
        (tmp_path / name).mkdir()
        for i in range(3):
            cv2.imwrite(str(tmp_path / name / f"{i}.png"), rng.integers(0, 255, (40, 50, 3), dtype=np.uint8))
    dm = ClipRendersDataModule(labelled=f"folder:{tmp_path}", random_size=2, val_random=2, image_size=32)
    images, target, labelled = _batch(dm)
    assert dm.categories == ["cat", "dog"]
    assert images.shape[1:] == (32, 32, 3) and set(target[labelled].tolist()) <= {0, 1}


def test_figures_need_tangram():
    with pytest.raises(ConfigError, match="labelled='figures' is drawn in Tangram"):
        ClipRendersDataModule(labelled="figures", env="shapegrid")


def test_negatives_are_rendered_once_each_with_a_uniform_target(tmp_path):
    """negatives=[FILE.npz] (e.g. `flatplay judge --false-positives`): every state of the file is one
    more training image, its render at the model's size, with no label (-1: the uniform target)."""
    from flatplay.envs import make_core

    core = make_core("tangram")
    states = core.reset(np.random.default_rng(3), 5)
    np.savez(tmp_path / "neg.npz", states=states, env=np.array("tangram"))
    args = dict(labelled="figures", env="tangram", random_size=0, val_random=2, image_size=64, figure_augmentations=1,
                batch_size=4096)
    plain = ClipRendersDataModule(**args)
    mined = ClipRendersDataModule(**args, negatives=[str(tmp_path / "neg.npz")])
    x0, t0, l0 = _batch(plain)
    x1, t1, l1 = _batch(mined)
    assert len(x1) == len(x0) + 5 and int((~l1).sum()) == int((~l0).sum()) + 5 and (t1[~l1] == -1).all()
    want = {im.tobytes() for im in mined._resize(core.render(states))}
    got = {bytes(x.numpy().tobytes()) for x in x1[~l1]}
    assert want <= got  # the five renders are among the unlabelled images
    assert mined.hparams.negatives == [str(tmp_path / "neg.npz")]  # recorded in the checkpoint's train config


@pytest.mark.parametrize("content, message", [
    (None, "does not exist"),
    (b"not a zip", "not a readable .npz"),
    ("truncated", "not a readable .npz"),
    ({"other": np.zeros((2, 30))}, "has no 'states' array"),
    ({"states": np.zeros((2, 29))}, "not \\[N > 0, 30\\]"),
    ({"states": np.zeros((2, 30)), "env": np.array("shapegrid")}, "holds shapegrid states, not tangram"),
    ({"states": np.full((2, 30), np.nan)}, "non-finite"),
    ({"states": np.array(["a", "b"])}, "holds <U1, not numbers"),
])
def test_bad_negatives_files_are_one_line(tmp_path, content, message):
    path = tmp_path / "neg.npz"
    if content == "truncated":  # a real archive cut in half: a BadZipFile inside numpy
        np.savez(path, states=np.zeros((50, 30)))
        path.write_bytes(path.read_bytes()[:200])
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        np.savez(path, **content)
    with pytest.raises(ConfigError, match=message):
        ClipRendersDataModule(labelled="figures", env="tangram", negatives=[str(path)])
