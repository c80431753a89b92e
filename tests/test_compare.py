"""plan.compare (run, cli, report, models, samples): the `flatplay compare` command and its report."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flatplay.envs import make_core
from flatplay.errors import ConfigError
from flatplay.rewards.semantics import SemanticsReward
from plan.compare import cli
from plan.compare import config as Cfg
from plan.compare import models as Mo
from plan.compare import report as R
from plan.compare import samples as S
from plan.compare import statistics as St
from plan.compare.run import run_compare

from helpers_stubs import DIGITS, ConfidentScorer, UniformScorer
SMALL = S.SampleSettings(n_random=16, n_true=8, n_rollouts=2, rollout_steps=5)
SMALL_ARGS = ["--samples.n_random", "16", "--samples.n_true", "8", "--samples.n_rollouts", "2",
              "--samples.rollout_steps", "5", "--bootstrap.n", "50", "--progress", "false"]


def stub_models():
    out = []
    for label, scorer, tau in (("hash tau 1", ConfidentScorer(8.0), 1.0), ("hash tau 4", ConfidentScorer(8.0), 4.0),
                               ("uniform", UniformScorer(), 1.0)):
        term = SemanticsReward(scorer, tau=tau)
        out.append(Mo.RewardModel(term=term, label=label, categories=list(term.categories)))
    return out


def test_report_files_from_stub_models_and_same_seed_same_bytes(tmp_path):
    core = make_core("shapegrid")
    for run in ("a", "b"):
        doc = run_compare(stub_models(), core, samples=SMALL, boot=St.Bootstrap(n=50), seed=3)
        R.write_report(doc, tmp_path / run, plots=(run == "a"))
    a = (tmp_path / "a" / "metrics.json").read_bytes()
    assert a == (tmp_path / "b" / "metrics.json").read_bytes()
    doc = json.loads(a)
    by = {m["label"]: m for m in doc["models"]}
    # a higher temperature flattens the distribution: higher entropy on everything
    assert by["hash tau 4"]["false_positive"]["entropy"]["mean"] > by["hash tau 1"]["false_positive"]["entropy"]["mean"]
    assert by["uniform"]["false_positive"]["entropy"]["mean"] == pytest.approx(1.0)
    rows = list(csv.DictReader((tmp_path / "a" / "metrics.csv").open()))
    assert [r["model"] for r in rows] == ["hash tau 1", "hash tau 4", "uniform"]
    assert float(rows[2]["roughness"]) == pytest.approx(0.0)
    md = (tmp_path / "a" / "report.md").read_text()
    assert "| hash tau 4 |" in md and "fp_vs_tp.png" in md
    for name in ("entropy_trajectories.png", "fp_vs_tp.png", "class_preference.png"):
        assert (tmp_path / "a" / name).stat().st_size > 1000
    other = run_compare(stub_models(), core, samples=SMALL, boot=St.Bootstrap(n=50), seed=4)
    assert other["models"][0]["false_positive"] != doc["models"][0]["false_positive"]


def test_image_folders_as_true_positive_and_adversarial_sets(tmp_path):
    import cv2

    for label in ("3", "7"):
        (tmp_path / "tp" / label).mkdir(parents=True)
        cv2.imwrite(str(tmp_path / "tp" / label / "a.png"), np.full((40, 30, 3), int(label) * 20, np.uint8))
    (tmp_path / "adv").mkdir()
    cv2.imwrite(str(tmp_path / "adv" / "x.png"), np.zeros((10, 10, 3), np.uint8))
    core = make_core("shapegrid")
    sets = [Cfg.ImageSetEntry(path=str(tmp_path / "tp"), kind="true_positive"),
            Cfg.ImageSetEntry(path=str(tmp_path / "adv"), kind="adversarial", name="fp")]
    doc = run_compare(stub_models()[2:], core, samples=SMALL, image_sets=sets, boot=St.Bootstrap(n=10))
    entry = doc["models"][0]["image_sets"]
    assert entry["tp"]["kind"] == "true_positive" and entry["tp"]["accuracy"]["n"] == 2
    assert entry["fp"]["entropy"]["mean"] == pytest.approx(1.0)
    assert doc["samples"]["image_sets"] == {"tp": {"kind": "true_positive", "n": 2},
                                            "fp": {"kind": "adversarial", "n": 1}}
    loaded = S.load_image_folder(tmp_path / "tp", "true_positive", (224, 224))
    assert loaded.images.shape == (2, 224, 224, 3) and loaded.names == ["3", "7"]
    assert (loaded.images[0] == 60).all() and (loaded.images[1] == 140).all()


def test_image_folder_reads_alpha_on_white_and_refuses_unreadable_files(tmp_path):
    """Image sets read files through flatplay.images.read_image: a transparent pixel is the white
    canvas, a half-transparent black one mid grey (0.5 * 0 + 0.5 * 255 = 127.5 -> 128)."""
    import cv2

    from flatplay.errors import FlatplayError

    rgba = np.zeros((4, 4, 4), np.uint8)  # black, alpha 0 (left half) and 128/255 (right half)
    rgba[:, 2:, 3] = 128
    (tmp_path / "a").mkdir()
    cv2.imwrite(str(tmp_path / "a" / "x.png"), rgba)
    img = S.load_image_folder(tmp_path / "a", "adversarial", (4, 4)).images[0]
    assert (img[:, :2] == 255).all()
    assert (img[:, 2:] == round(255 * (1 - 128 / 255))).all()
    (tmp_path / "a" / "y.png").write_bytes(b"not a png")
    with pytest.raises(FlatplayError, match="image_sets"):
        S.load_image_folder(tmp_path / "a", "adversarial", (4, 4))


def test_reward_settings_are_checked():
    assert Mo.reward_kwargs({"tau": 0.02, "prompts": {"prefix": "a ", "suffix": "!"}}) == \
        {"prefix": "a ", "suffix": "!", "tau": 0.02}
    with pytest.raises(ConfigError, match="prompts"):
        Mo.reward_kwargs({"prompts": {"prefx": "a"}})
    with pytest.raises(ConfigError, match="taus"):
        Mo.build_model(Cfg.ModelEntry(spec="x", reward={"taus": 1}), ConfidentScorer(8.0), "x")
    with pytest.raises(ConfigError, match="alpha_l"):  # classifiers have fixed classes
        Mo.build_model(Cfg.ModelEntry(spec="x", reward={"alpha_l": 0.2}), ConfidentScorer(8.0), "x")


def test_cli_user_mistakes_are_one_line(capsys):
    from flatplay.cli import main

    assert main(["compare", "--progress", "false"]) == 2  # no --out
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["compare", "--out", "/tmp/flatplay-unused", "--samples.n_true", "0", "x.safetensors"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "n_true" in err


def _tiny_flatnet_exports(tmp_path, n=2):
    """Two tiny flatnet exports with different random weights (load_scorer specs)."""
    torch = pytest.importorskip("torch")
    from flatplay.scorers.checkpoint import make_meta, save_export
    from flatplay.scorers.flatnet import build_flatnet

    paths = []
    for k in range(n):
        torch.manual_seed(k)
        net = build_flatnet("compact", 10, 28)
        meta = make_meta("flatnet", {"arch": "compact", "input_size": 28, "num_classes": 10}, DIGITS,
                         normalization={"mean": [0.5], "std": [0.5]},
                         render={"env": "shapegrid", "params": {}})
        paths.append(str(save_export(tmp_path / f"net{k}" / "export.safetensors", net.state_dict(), meta)))
    return paths


def test_cli_two_checkpoints_same_seed_same_metrics(tmp_path):
    from flatplay.cli import main

    a, b = _tiny_flatnet_exports(tmp_path)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"models:\n  - {{spec: {a}, label: first, reward: {{tau: 2.0}}}}\n"
                   "resolution: {sizes: [14, 28]}\nseed: 5\n")
    for out in ("o1", "o2"):
        assert main(["compare", b, "--config", str(cfg), *SMALL_ARGS, "--out", str(tmp_path / out)]) == 0
    j1 = (tmp_path / "o1" / "metrics.json").read_bytes()
    assert j1 == (tmp_path / "o2" / "metrics.json").read_bytes()
    doc = json.loads(j1)
    assert [m["label"] for m in doc["models"]] == ["first", "net1"]
    assert [r["size"] for r in doc["models"][0]["resolution"]] == [14, 28]
    assert doc["env"]["name"] == "shapegrid" and doc["seed"] == 5


def test_clip_temperature_config_on_tangram_with_a_tiny_clip(tmp_path):
    """configs/compare/clip_temperature.yaml parses; its lowest and highest tau on a tiny random CLIP
    in Tangram: the higher temperature gives the flatter distributions (Section 3.4.3)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from helpers_clip import make_tiny_clip_dir

    from flatplay.scorers import load_scorer

    root = Path(__file__).resolve().parents[1]
    cfg = cli.build_parser().parse_args(["--config", str(root / "configs/compare/clip_temperature.yaml"),
                                       "--out", str(tmp_path)])
    entries = [Cfg.ModelEntry(**dict(m)) for m in cfg.models]
    taus = [e.reward["tau"] for e in entries]
    assert taus == sorted(taus) and taus[0] < 0.01 < 0.02 < taus[-1]
    scorer = load_scorer(make_tiny_clip_dir(tmp_path / "clip"))
    models = [Mo.build_model(e, scorer, e.label) for e in (entries[0], entries[-1])]
    doc = run_compare(models, make_core("tangram"), boot=St.Bootstrap(n=20),
                        samples=S.SampleSettings(n_random=6, n_true=3, n_rollouts=1, rollout_steps=3))
    low, high = doc["models"]
    assert high["false_positive"]["entropy"]["mean"] > low["false_positive"]["entropy"]["mean"]
    assert len(low["noise"]["entropy"][0]) == 4
