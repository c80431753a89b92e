"""The Table E.1 study on MNIST (issue 21; scripts/table_e1_study.sh): its train configs
(configs/train/flatnet_mnist_*.yaml) are the distinct rows of Table E.1 with the thesis's arch, the
compare config (configs/compare/table_e1_mnist.yaml) compares exactly the checkpoints they write, and
both run in a tiny form (a two-batch training on a tiny MNIST folder; a comparison of tiny models on
that folder's held-out test images)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import yaml

from flatplay.data import write_idx
from flatplay.envs import make_core
from flatplay.scorers import load_scorer
from helpers_data import write_tiny_mnist
from plan.compare import cli
from plan.compare import config as Cfg
from plan.compare import models as Mo
from plan.compare import samples as S
from plan.compare import statistics as St
from plan.compare.run import run_compare

ROOT = Path(__file__).resolve().parents[1]
MNIST_TRAIN = 22699  # the training images in ../shared/data/mnist: Table E.1's "60000" (all of them)
# Table E.1 (serial: arch, R, lambda); Flatnet 12 repeats Flatnet 6's settings and is that run
TABLE_E1 = {0: ("flatnetlite", 0, 0.0), 1: ("flatnetlite", 0, 0.2), 2: ("flatnet", 0, 0.2), 3: ("flatnet", 0, 0.4),
            4: ("flatnet", 0, 0.6), 5: ("flatnet", 0, 0.8), 6: ("flatnet", 0, 1.0), 7: ("flatnet", 10000, 0.0),
            8: ("flatnet", 10000, 0.3), 9: ("flatnet", 10000, 0.7), 10: ("flatnet", 10000, 0.8),
            11: ("flatnet", 10000, 1.0), 13: ("flatnet", MNIST_TRAIN, 0.0), 15: ("flatnet", 0, 0.0)}


def train_configs() -> dict[int, dict]:
    return {int(p.stem.rsplit("_", 1)[1]): yaml.safe_load(p.read_text())
            for p in sorted((ROOT / "configs/train").glob("flatnet_mnist_*.yaml"))}


def test_train_configs_are_the_rows_of_table_e1_with_the_thesis_settings():
    configs = train_configs()
    assert sorted(configs) == sorted(TABLE_E1)
    for serial, cfg in configs.items():
        model, data = cfg["model"]["init_args"], cfg["data"]["init_args"]
        assert (model["arch"], data["random_size"], model["kappa"]) == TABLE_E1[serial], serial
        assert model["lr"] == 0.001 and data["batch_size"] == 128  # Appendix E
        assert data["source"] == "mnist:../shared/data/mnist" and data.get("train_first") is None
        assert data["env_params"] is None  # the default ShapeGridWorld
        logger = cfg["trainer"]["logger"]["init_args"]
        assert (logger["save_dir"], logger["name"], logger["version"]) == \
            ("runs/table_e1_mnist", f"flatnet_mnist_{serial:02d}", "study")


def test_compare_config_compares_what_the_train_configs_write():
    """Its models are runs of the train configs; every train config is there, listed or (not run yet)
    commented out, with a label that names its Table E.1 serial, lambda and R."""
    path = ROOT / "configs/compare/table_e1_mnist.yaml"
    cfg = cli.build_parser().parse_args(["--config", str(path), "--out", "unused"])
    configs = train_configs()
    listed = [Cfg.ModelEntry(**dict(m)) for m in cfg.models]
    rows = [line.strip().lstrip("#").strip() for line in path.read_text().splitlines()
            if re.match(r"\s*(#\s*)?- \{spec: runs/table_e1_mnist/", line)]
    every = [Cfg.ModelEntry(**yaml.safe_load(row)[0]) for row in rows]
    assert listed and {e.spec for e in listed} <= {e.spec for e in every}
    assert sorted(e.spec for e in every) == sorted(
        f"runs/table_e1_mnist/flatnet_mnist_{s:02d}/study/checkpoints/last.ckpt" for s in configs)
    for e in every:
        serial = int(re.search(r"flatnet_mnist_(\d+)", e.spec).group(1))
        lam, r = re.search(r"lambda ([\d.]+), R (\d+)", e.label).groups()
        arch, size, kappa = TABLE_E1[serial]
        assert (float(lam), int(r)) == (kappa, size) and e.label.startswith(f"Flatnet {serial}")
        assert ("(lite)" in e.label) == (arch == "flatnetlite")
    assert cfg.samples.source == "mnist:../shared/data/mnist" and cfg.env.name == "shapegrid"
    assert len({e.label for e in every}) == len(every)
    script = (ROOT / "scripts/table_e1_study.sh").read_text()
    assert "configs/compare/table_e1_mnist.yaml" in script and "configs/train/${name}.yaml" in script


def tiny_mnist(folder: Path) -> Path:
    """A tiny MNIST folder with both splits (tests/helpers_data.py's bars and boxes)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_tiny_mnist(folder, n=48)
    images, labels = write_tiny_mnist(folder / "t", n=40, seed=1)
    write_idx(folder / "t10k-images-idx3-ubyte.gz", images)
    write_idx(folder / "t10k-labels-idx1-ubyte.gz", labels)
    return folder


def test_one_train_config_runs_for_two_batches_and_loads_as_a_scorer(tmp_path, capsys):
    from flatplay.cli import main

    folder = tiny_mnist(tmp_path / "mnist")
    for serial in (7,):  # a flatnet row with random data (the first test checks the others' settings)
        out = tmp_path / f"runs{serial}"
        assert main(["train", "--config", str(ROOT / f"configs/train/flatnet_mnist_{serial:02d}.yaml"),
                     f"--data.init_args.source=mnist:{folder}", "--data.init_args.random_size=16",
                     "--data.init_args.val_random=8", "--data.init_args.batch_size=16",
                     "--trainer.max_epochs=1", "--trainer.check_val_every_n_epoch=1",
                     "--trainer.limit_train_batches=2", "--trainer.limit_val_batches=1",
                     "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
                     f"--trainer.logger.init_args.save_dir={out}"]) == 0
        (ckpt,) = out.glob(f"flatnet_mnist_{serial:02d}/study/checkpoints/last.ckpt")
        capsys.readouterr()
        scorer = load_scorer(str(ckpt))
        assert scorer.meta["architecture"]["arch"] == TABLE_E1[serial][0]
        assert scorer.meta["train_config"]["model"]["kappa"] == TABLE_E1[serial][2]


def test_compare_config_runs_on_tiny_models_with_mnist_held_out_images(tmp_path, tiny_flatnet_export):
    """The config's settings with its MNIST source on a tiny folder: the true positives are drawn from
    the held-out part of that folder's t10k images (labels 0 and 1 only)."""
    cfg = cli.build_parser().parse_args(["--config", str(ROOT / "configs/compare/table_e1_mnist.yaml"),
                                       "--out", "unused"])
    folder = tiny_mnist(tmp_path / "mnist")
    settings = S.SampleSettings(**{**vars(cfg.samples), "source": f"mnist:{folder}", "n_random": 12, "n_true": 6,
                                   "n_rollouts": 2, "rollout_steps": 4})
    entries = [Cfg.ModelEntry(**dict(m)) for m in cfg.models][:2]
    scorer = load_scorer(str(tiny_flatnet_export))  # a tiny stand-in for the study's checkpoints
    models = [Mo.build_model(e, scorer, e.label) for e in entries]
    doc = run_compare(models, make_core(cfg.env.name, **(cfg.env.params or {})), samples=settings,
                      boot=St.Bootstrap(n=20), seed=cfg.seed)
    assert [m["label"] for m in doc["models"]] == [e.label for e in entries]
    assert doc["samples"]["n_true_drawn"] == 6 and len(doc["models"][0]["noise"]["entropy"]) == 2
    assert 0.0 <= doc["models"][0]["true_positive"]["accuracy"]["mean"] <= 1.0
    assert np.isfinite(doc["models"][0]["false_positive"]["entropy"]["mean"])

