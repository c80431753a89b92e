"""`flatplay train fit --ckpt_path` resumes bit-identically on the CPU (train.resume): N epochs in one
run and N/2 epochs resumed for N/2 more give exactly the same weights."""

from pathlib import Path

import pytest
import torch

from helpers_data import write_tiny_mnist


@pytest.fixture(scope="module")
def tiny_mnist(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mnist")
    write_tiny_mnist(folder, n=48)
    return folder


def _train(mnist, out: Path, epochs: int, ckpt: Path | None = None) -> Path:
    """Fit flatnetlite (dropout: the global generator matters) on 8 x 8 inputs with random images
    (the shuffle mixes them in); returns the last checkpoint."""
    from flatplay.cli import main

    argv = ["train", "--model", "train.FlatnetModule", "--model.arch", "flatnetlite", "--model.input_size", "8",
            "--data", "train.DigitsGridDataModule", f"--data.source=mnist:{mnist}", "--data.input_size=8",
            "--data.random_size=24", "--data.val_random=8", "--data.batch_size=8", "--seed_everything=0",
            f"--trainer.max_epochs={epochs}", "--trainer.deterministic=true", "--trainer.logger=false",
            f"--trainer.default_root_dir={out}", f"--checkpoint.dirpath={out}", "--trainer.enable_progress_bar=false",
            "--trainer.enable_model_summary=false", "--trainer.num_sanity_val_steps=0"]
    if ckpt is not None:
        argv.append(f"--ckpt_path={ckpt}")
    assert main(argv) == 0
    return out / "last.ckpt"


def _weights(ckpt: Path) -> dict:
    return torch.load(ckpt, map_location="cpu", weights_only=True)["state_dict"]


def test_resumed_training_is_bit_identical_to_an_uninterrupted_run(tiny_mnist, tmp_path):
    straight = _weights(_train(tiny_mnist, tmp_path / "straight", 4))
    half = _train(tiny_mnist, tmp_path / "half", 2)
    saved = torch.load(half, map_location="cpu", weights_only=True)
    assert saved["epoch"] == 1 and "shuffle_generator" in saved["DigitsGridDataModule"]
    resumed = _weights(_train(tiny_mnist, tmp_path / "resumed", 4, ckpt=half))
    assert straight.keys() == resumed.keys()
    for key in straight:
        assert torch.equal(straight[key], resumed[key]), key
    # the weights did move between epoch 2 and 4 (the comparison above is not vacuous)
    assert not torch.equal(_weights(half)["net.0.weight"], straight["net.0.weight"])


def test_shuffle_generator_state_round_trips():
    from train.datamodules import DigitsGridDataModule

    dm = DigitsGridDataModule(val_random=1, seed=7)
    gen = dm.shuffle_generator()
    assert gen is dm.shuffle_generator()  # seeded once, then shared by every training loader
    torch.randperm(10, generator=gen)
    state = dm.state_dict()
    expected = torch.randperm(10, generator=gen)
    other = DigitsGridDataModule(val_random=1, seed=7)
    other.load_state_dict(state)
    assert torch.equal(torch.randperm(10, generator=other.shuffle_generator()), expected)
