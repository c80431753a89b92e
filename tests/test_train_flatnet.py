"""FlatnetModule: the entropy regularization (3.2) flattens false positives; checkpoints load as scorers."""

import lightning as L
import numpy as np
import pytest
import torch

from helpers_data import write_tiny_mnist
from train import DigitsGridDataModule, FlatnetModule
from train.losses import normalized_entropy, regularized_loss


def test_regularized_loss_by_hand():
    logits = torch.tensor([[0.0, 0.0], [2.0, 0.0], [1.0, -1.0]])
    target = torch.tensor([0, 0, -1])
    labelled = torch.tensor([True, True, False])
    parts = regularized_loss(logits, target, labelled, kappa=0.5, random_weight=2.0)
    p = 1 / (1 + np.exp(-2.0))  # softmax of [2, 0]
    ce = (np.log(2) + -np.log(p)) / 2
    reg = (-np.log(2) + (p * np.log(p) + (1 - p) * np.log(1 - p))) / 2
    q = 1 / (1 + np.exp(-2.0))  # softmax of [1, -1]: same gap of 2
    uniform = -(np.log(q) + np.log(1 - q)) / 2
    assert parts["ce"].item() == pytest.approx(ce, abs=1e-6)
    assert parts["reg"].item() == pytest.approx(reg, abs=1e-6)
    assert parts["uniform"].item() == pytest.approx(uniform, abs=1e-6)
    assert parts["loss"].item() == pytest.approx(ce + 0.5 * reg + 2.0 * uniform, abs=1e-6)
    assert normalized_entropy(torch.zeros(1, 7)).item() == pytest.approx(1.0)


def _fit(folder, kappa, epochs=6):
    L.seed_everything(0)
    dm = DigitsGridDataModule(source=f"mnist:{folder}", val_random=100, batch_size=32)
    model = FlatnetModule(kappa=kappa, lr=3e-3)
    trainer = L.Trainer(max_epochs=epochs, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, dm)
    return trainer, model, dm


@pytest.fixture(scope="module")
def tiny_mnist(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mnist")
    write_tiny_mnist(folder, n=120)
    return folder


def test_entropy_regularization_raises_false_positive_entropy(tiny_mnist):
    plain, _, _ = _fit(tiny_mnist, kappa=0.0)
    flat, _, _ = _fit(tiny_mnist, kappa=1.0)
    m0, m1 = plain.callback_metrics, flat.callback_metrics
    assert m0["val/tp_acc"] >= 0.9 and m1["val/tp_acc"] >= 0.9
    assert m1["val/fp_entropy"] > m0["val/fp_entropy"] + 0.1


def test_checkpoint_round_trip_through_load_scorer(tiny_mnist, tmp_path):
    from flatplay.scorers import load_scorer
    from flatplay.scorers.checkpoint import safe_torch_load
    from train.export import export

    trainer, model, dm = _fit(tiny_mnist, kappa=0.5, epochs=1)
    ckpt = tmp_path / "m.ckpt"
    trainer.save_checkpoint(ckpt)
    assert isinstance(safe_torch_load(ckpt)["flatplay"], dict)  # readable with weights_only=True
    images = dm.core.render(dm.core.reset(np.random.default_rng(5), 6))
    model.eval()
    with torch.no_grad():
        expected = model(dm.to_input(images)).numpy()
    scorer = load_scorer(str(ckpt))
    assert scorer.categories == ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9"]
    assert scorer.meta["render"]["env"] == "shapegrid" and scorer.meta["train_config"]["model"]["kappa"] == 0.5
    np.testing.assert_allclose(scorer.logits(images), expected, rtol=1e-5, atol=1e-5)
    out = export(ckpt, tmp_path / "m.safetensors")
    np.testing.assert_allclose(load_scorer(str(out)).logits(images), expected, rtol=1e-5, atol=1e-5)


def test_train_and_export_commands(tiny_mnist, tmp_path, capsys, monkeypatch):
    """`flatplay train` (LightningCLI, "fit" implied) writes a loadable checkpoint; `flatplay export`
    converts it; bad input is one line, exit 2."""
    from flatplay.cli import main
    from flatplay.scorers import load_scorer

    rc = main(["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
               f"--data.source=mnist:{tiny_mnist}", "--data.val_random=10", "--trainer.max_epochs=1",
               f"--trainer.default_root_dir={tmp_path}", f"--trainer.logger.init_args.save_dir={tmp_path}",
               "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false"])
    assert rc == 0
    (last,) = tmp_path.glob("lightning_logs/version_0/checkpoints/last.ckpt")
    assert (tmp_path / "lightning_logs/version_0/metrics.csv").is_file()
    assert main(["export", str(last), str(tmp_path / "x.safetensors")]) == 0
    assert load_scorer(str(tmp_path / "x.safetensors")).meta["kind"] == "flatnet"
    # validate without a logger (as make_builtin.sh does) writes nothing into the current folder
    here = tmp_path / "cwd"
    here.mkdir()
    monkeypatch.chdir(here)
    assert main(["train", "validate", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
                 f"--data.source=mnist:{tiny_mnist}", "--data.val_random=10", "--trainer.logger=false",
                 "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
                 f"--ckpt_path={last}"]) == 0
    assert list(here.iterdir()) == []
    assert main(["export", str(tmp_path / "missing.ckpt"), str(tmp_path / "y.safetensors")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
                 "--data.random_size=-1"]) == 2
    assert capsys.readouterr().err.strip().endswith("random_size must be >= 0, got -1")


def test_validation_metrics_are_the_mean_over_every_ddp_rank(tiny_mnist):
    """Under DDP (2 CPU processes, gloo) each rank validates half of the held-out sets; the logged
    epoch metrics are reduced over the ranks (sync_dist), so they equal one process's numbers over
    the whole sets (120 labelled digits -> 24 held out, 100 random renders: even shards, no padding)."""
    torch.manual_seed(0)
    model = FlatnetModule(kappa=0.5)

    def validate(**trainer_kwargs):
        L.seed_everything(0)
        dm = DigitsGridDataModule(source=f"mnist:{tiny_mnist}", val_random=100, batch_size=4)
        trainer = L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False,
                            enable_model_summary=False, accelerator="cpu", **trainer_kwargs)
        trainer.validate(model, dm, verbose=False)
        return {k: float(v) for k, v in trainer.callback_metrics.items()}

    one = validate(devices=1)
    two = validate(devices=2, strategy="ddp_spawn")
    assert set(one) == {"val/tp_acc", "val/tp_entropy", "val/tp_top_prob", "val/fp_entropy", "val/fp_top_prob"}
    for key, value in one.items():
        assert two[key] == pytest.approx(value, abs=1e-5), key


def test_ensemble_members_train_apart_and_average_their_probabilities(tiny_mnist, tmp_path):
    """members=3: three networks from different initial weights, each with its own loss (3.2);
    the training loss is their mean, and the exported scorer's softmax is the mean of the members'
    softmaxes, on images and on states (the fast path) alike."""
    from flatplay.scorers import load_scorer
    from flatplay.scorers.flatnet import FlatnetEnsemble
    from train.export import export

    L.seed_everything(0)
    dm = DigitsGridDataModule(source=f"mnist:{tiny_mnist}", val_random=20, random_size=30, batch_size=32)
    model = FlatnetModule(kappa=0.3, lr=3e-3, members=3)
    trainer = L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, dm)
    assert isinstance(model.net, FlatnetEnsemble) and len(model.net.members) == 3
    w = [m[0].weight.detach() for m in model.net.members]
    assert not torch.allclose(w[0], w[1]) and not torch.allclose(w[1], w[2])

    x, target, labelled = next(iter(dm.train_dataloader()))
    model.eval()
    model.log = model.log_dict = lambda *a, **k: None  # training_step outside the loop
    with torch.no_grad():
        loss = model.training_step((x, target, labelled), 0)
        each = [regularized_loss(m(x), target, labelled, 0.3, 1.0)["loss"] for m in model.net.members]
    assert loss.item() == pytest.approx(torch.stack(each).mean().item(), rel=1e-6)
    assert max(each).item() - min(each).item() > 1e-4  # three different networks

    ckpt = tmp_path / "e.ckpt"
    trainer.save_checkpoint(ckpt)
    out = export(ckpt, tmp_path / "e.safetensors")
    scorer = load_scorer(str(out))
    assert scorer.meta["architecture"]["members"] == 3 and "x 3" in repr(scorer)
    states = dm.core.reset(np.random.default_rng(3), 7)
    images = dm.core.render(states)
    with torch.no_grad():
        probs = torch.softmax(torch.stack([m(dm.to_input(images)) for m in model.net.members]), -1).mean(0)
    got = torch.softmax(torch.from_numpy(scorer.logits(images)), -1)
    np.testing.assert_allclose(got.numpy(), probs.numpy(), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(scorer.state_logits(dm.core)(states), scorer.logits(images))
    # a single network's checkpoint records no members key (files made before ensembles unchanged)
    single = FlatnetModule(num_classes=10)
    assert "members" not in single.scorer_metadata()["architecture"]
    assert "members" not in single.scorer_metadata()["train_config"]["model"]
    assert scorer.meta["train_config"]["model"]["members"] == 3
