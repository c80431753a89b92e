"""Acceptance: a scorer kind added from this test module with one registration call loads by spec
in ``flatplay score``, ``flatplay plan`` and ``flatplay compare`` (docs/INTERFACES.md "How to add a
scorer kind"; no other project file knows the kind).

The kind, ``gridlinear``, is a linear classifier in numpy on the grey block means of a render:
``logits = W grid + b`` with ``grid`` the ``s x s`` cell means in [0, 1].
"""

import json

import numpy as np
import pytest
import torch
import yaml
from safetensors.torch import save_file

from flatplay.cli import main as flatplay_main
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers import LoadOptions, load_scorer, register_kind
from flatplay.scorers.checkpoint import save_export, scorer_metadata

CATEGORIES = ["blank", "left", "right"]
GRID = {"width": 6, "height": 6, "n_pixels": 5, "size": 4, "step_x": 2, "step_y": 2}  # 24 px renders


class GridLinear:
    """The ``gridlinear`` scorer (the Scorer protocol: categories, input_size, meta, logits)."""

    def __init__(self, weight: np.ndarray, bias: np.ndarray, meta: dict):
        self.meta = meta
        self.categories = list(meta["categories"])
        side = int(meta["architecture"]["input_size"])
        self.input_size = (side, side)
        self.weight, self.bias = weight, bias

    def logits(self, images: np.ndarray) -> np.ndarray:
        x = np.asarray(images, dtype=np.float64).mean(axis=-1) / 255.0
        n, h, w = x.shape
        s = self.input_size[0]
        grid = x.reshape(n, s, h // s, s, w // s).mean(axis=(2, 4))
        return (grid.reshape(n, -1) @ self.weight.T + self.bias).astype(np.float32)


def gridlinear_from_checkpoint(state_dict, meta, options: LoadOptions) -> GridLinear:
    if options.device != "cpu":
        raise ConfigError(f"device: {options.source} is a gridlinear scorer, which runs on the CPU only")
    return GridLinear(state_dict["weight"].double().numpy(), state_dict["bias"].double().numpy(), meta)


def gridlinear_from_spec(rest: str, options: LoadOptions) -> GridLinear:
    """``gridlinear:SEED``: random weights (a spec without a file)."""
    weight, bias = random_weights(int(rest))
    meta = scorer_metadata("gridlinear", {"input_size": 6, "num_classes": len(CATEGORIES)}, CATEGORIES)
    return GridLinear(weight, bias, meta)


register_kind("gridlinear", architecture=("input_size", "num_classes"), from_checkpoint=gridlinear_from_checkpoint,
              from_spec=gridlinear_from_spec)


def random_weights(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(len(CATEGORIES), 36)), rng.normal(size=len(CATEGORIES))


def write_export(path, seed: int = 0):
    """A ``gridlinear`` checkpoint for ShapeGridWorld with GRID, written like any flatplay export."""
    weight, bias = random_weights(seed)
    meta = scorer_metadata("gridlinear", {"input_size": 6, "num_classes": len(CATEGORIES)}, CATEGORIES,
                           render={"env": "shapegrid", "params": make_core("shapegrid", **GRID).params_dict()})
    save_export(path, {"weight": torch.from_numpy(weight), "bias": torch.from_numpy(bias)}, meta)
    return path, weight, bias


def softmax(z):
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def test_the_kind_loads_from_a_file_and_from_its_prefix(tmp_path):
    path, weight, bias = write_export(tmp_path / "m.safetensors")
    scorer = load_scorer(str(path))
    assert isinstance(scorer, GridLinear) and scorer.meta["kind"] == "gridlinear"
    white = np.full((1, 24, 24, 3), 255, np.uint8)  # every cell mean is 1
    np.testing.assert_allclose(scorer.logits(white)[0], weight.sum(axis=1) + bias, rtol=1e-6)
    assert isinstance(load_scorer("gridlinear:0"), GridLinear)
    # the classifier rules of load_scorer hold for every kind without prompts
    with pytest.raises(ConfigError, match="prefix/suffix: .* gridlinear classifier with fixed classes"):
        load_scorer(str(path), prefix="a ")
    with pytest.raises(ConfigError, match="categories"):
        load_scorer(str(path), categories=["x"])


def test_flatplay_score(tmp_path, capsys):
    from PIL import Image

    path, weight, bias = write_export(tmp_path / "m.safetensors")
    image = np.zeros((24, 24, 3), np.uint8)
    image[:, :12] = 255  # the left three columns of cells are white
    Image.fromarray(image).save(tmp_path / "left.png")
    grid = np.zeros((6, 6))
    grid[:, :3] = 1.0
    expected = softmax(weight @ grid.reshape(-1) + bias)
    for spec, want in ((str(path), expected), ("gridlinear:0", expected)):
        assert flatplay_main(["score", spec, str(tmp_path / "left.png"), "--no-register", "--json",
                              str(tmp_path / "out.json")]) == 0  # the raw image (the export has a grid render)
        result = json.loads((tmp_path / "out.json").read_text())
        (row,) = result["images"]
        assert result["categories"] == CATEGORIES
        np.testing.assert_allclose([row["probs"][c] for c in CATEGORIES], want, rtol=1e-5)
        assert row["top_class"] == CATEGORIES[int(np.argmax(want))]
        entropy = -(want * np.log(want)).sum() / np.log(len(CATEGORIES))
        assert row["entropy"] == pytest.approx(entropy, rel=1e-5)
    capsys.readouterr()


def test_flatplay_plan(tmp_path):
    from plan.cli import main as plan_main

    path, _, _ = write_export(tmp_path / "m.safetensors")
    cfg = {"env": {"name": "shapegrid", "params": dict(GRID)},
           "reward": {"semantics": {"weight": 1.0, "scorer": str(path)}},
           "planner": {"horizon": 2, "n_trajectories": 8, "elites_size": 2, "n_inner_iterations": 1},
           "run": {"max_steps": 2, "seed": 0, "judge": False}}
    (tmp_path / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    assert plan_main(["--config", str(tmp_path / "cfg.yaml"), "--out", str(tmp_path / "run")]) == 0
    records = [json.loads(line) for line in (tmp_path / "run" / "steps.jsonl").read_text().splitlines()]
    with np.load(tmp_path / "run" / "trajectory.npz") as d:
        final = d["states"][-1]
    # the recorded entropy of the last step is this kind's distribution on the final render
    core = make_core("shapegrid", **GRID)
    p = softmax(load_scorer(str(path)).logits(core.render(final[None])).astype(np.float64))[0]
    assert len(records) == 2 and records[-1]["top_class"] == CATEGORIES[int(np.argmax(p))]
    assert records[-1]["entropy"] == pytest.approx(-(p * np.log(p)).sum() / np.log(3), rel=1e-5)


def test_unknown_kinds_and_bad_registrations_are_one_line_errors(tmp_path):
    meta = {"format": "flatplay-scorer", "version": 1, "kind": "nosuchkind", "architecture": {},
            "categories": ["a"], "render": None, "normalization": None, "train_config": {}}
    save_file({"w": torch.zeros(1)}, str(tmp_path / "x.safetensors"), metadata={"flatplay": json.dumps(meta)})
    with pytest.raises(FlatplayError, match="scorer kind 'nosuchkind' is not registered") as e:
        load_scorer(str(tmp_path / "x.safetensors"))
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="already registered"):
        register_kind("gridlinear", architecture=("input_size",), from_checkpoint=gridlinear_from_checkpoint)
    with pytest.raises(ConfigError, match="reserves"):
        register_kind("builtin", architecture=(), from_spec=gridlinear_from_spec)
    with pytest.raises(FlatplayError, match="lacks"):  # the kind's required architecture keys
        scorer_metadata("gridlinear", {"input_size": 6}, CATEGORIES)
    with pytest.raises(ConfigError, match="prompts"):
        scorer_metadata("gridlinear", {"input_size": 6, "num_classes": 3}, CATEGORIES, prompts={"prefix": "a "})


def test_flatplay_compare(tmp_path):
    """The file and the ``gridlinear:0`` spec hold the same weights, so every measure agrees."""
    path, _, _ = write_export(tmp_path / "m.safetensors")
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({
        "models": [{"spec": str(path), "label": "file"}, {"spec": "gridlinear:0", "label": "prefix"}],
        "samples": {"n_random": 12, "n_true": 6, "n_rollouts": 2, "rollout_steps": 4},
        "resolution": {"sizes": []}, "bootstrap": {"n": 20}, "seed": 3}))
    assert flatplay_main(["compare", "--config", str(tmp_path / "c.yaml"), "--progress", "false",
                          "--out", str(tmp_path / "out")]) == 0
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["env"]["name"] == "shapegrid" and [m["label"] for m in doc["models"]] == ["file", "prefix"]
    first, second = (json.dumps({k: v for k, v in m.items() if k not in ("label", "spec")}) for m in doc["models"])
    assert first == second and '"false_positive"' in first  # (as text: NaN, e.g. a lost step never seen, is equal)
