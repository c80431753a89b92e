"""Issue 11, the input-reader, output-path, env-fit, train and compare-value classes: every bad input
is one line ``flatplay CMD: error: ...`` on stderr, exit status 2, no traceback, and nothing written.
One test per class (tests/test_fuzz_inputs.py generates many more of each)."""

import json
import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from helpers_clip import make_tiny_flatnet_export
from helpers_data import write_tiny_mnist


def refused(capsys, argv, match=None) -> str:
    """Run ``flatplay ARGV`` in-process; assert the bad-input contract; return the message."""
    from flatplay.cli import main

    capsys.readouterr()
    rc = main(list(map(str, argv)))
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"flatplay {argv[0]}: error: "), err
    assert "Traceback" not in err
    if match is not None:
        assert re.search(match, lines[0]), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    import cv2

    path = tmp_path_factory.mktemp("img") / "white.png"
    cv2.imwrite(str(path), np.full((28, 28, 3), 255, np.uint8))
    return path


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    return make_tiny_flatnet_export(tmp_path_factory.mktemp("export") / "flatnet.safetensors")


def _with_meta(src: Path, dst: Path, edit) -> Path:
    """A copy of the export ``src`` whose flatplay metadata went through ``edit(meta)``."""
    data = src.read_bytes()
    n = int.from_bytes(data[:8], "little")
    header = json.loads(data[8:8 + n])
    meta = json.loads(header["__metadata__"]["flatplay"])
    edit(meta)
    header["__metadata__"]["flatplay"] = json.dumps(meta)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    dst.write_bytes(len(text).to_bytes(8, "little") + text + data[8 + n:])
    return dst


class _Marker:
    """Unpickling this would create a file: the code a hostile checkpoint would run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _bad_weights(tmp: Path, export: Path) -> dict[str, tuple[Path, str]]:
    """name -> (file, expected message) for the checkpoint and weights readers."""
    data = export.read_bytes()
    files = {}

    def put(name, content, message):
        (tmp / name).write_bytes(content)
        files[name] = (tmp / name, message)

    put("empty.safetensors", b"", "is empty")
    put("random.safetensors", os.urandom(4096), "not a safetensors file")
    put("pickle.safetensors", pickle.dumps({"state_dict": {}}), "not a safetensors file")
    put("text.ckpt", b"epoch: 3\nweights: none\n", "not a readable torch checkpoint")
    put("truncated.safetensors", data[: len(data) // 2], "unreadable safetensors")
    put("bare_pickle.ckpt", pickle.dumps({"flatplay": {}}), "refused.*bare pickle")
    (tmp / "folder.safetensors").mkdir()
    files["folder.safetensors"] = (tmp / "folder.safetensors", "is a folder")
    files["huge.safetensors"] = (_with_meta(export, tmp / "huge.safetensors",
                                            lambda m: m["architecture"].update(input_size=100000)),
                                 r"architecture\.input_size is 100000; flatnet scorers take an integer in \[1, 512\]")
    files["classes.safetensors"] = (_with_meta(export, tmp / "classes.safetensors",
                                               lambda m: m["architecture"].update(num_classes="ten")),
                                    r"architecture\.num_classes is 'ten'")
    files["fit.safetensors"] = (_with_meta(export, tmp / "fit.safetensors",
                                           lambda m: m["architecture"].update(input_size=400)),
                                "weights do not fit")
    torch.save({"flatplay": {}, "state_dict": {"net.w": _Marker(tmp / "PWNED")}}, tmp / "hostile.ckpt")
    files["hostile.ckpt"] = (tmp / "hostile.ckpt", "refused.*could run code")
    torch.save({"flatplay": json.dumps(_meta_of(export)), "state_dict": {"net.0.weight": torch.zeros(1)}},
               tmp / "good.ckpt")
    raw = bytearray((tmp / "good.ckpt").read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    put("flipped.ckpt", bytes(raw), "damaged or truncated")
    put("cut.ckpt", bytes(raw[: len(raw) // 2]), "damaged or truncated")
    return files


def _meta_of(export: Path) -> dict:
    from flatplay.scorers.checkpoint import read_checkpoint

    return read_checkpoint(export)[1]


def test_damaged_or_foreign_checkpoints_are_one_line_for_score_and_export(tmp_path, export, image, capsys):
    for name, (path, message) in _bad_weights(tmp_path, export).items():
        refused(capsys, ["score", path, image], message)
        out = tmp_path / f"out_{name}.safetensors"
        refused(capsys, ["export", path, out], message)
        assert not out.exists(), name
    assert not (tmp_path / "PWNED").exists()  # nothing in a hostile file ran
    assert not list(tmp_path.glob(".*tmp*"))  # and no temp file was left
    # a text file given to export, and a missing one
    refused(capsys, ["export", image, tmp_path / "x.safetensors"], "not a readable torch checkpoint")
    refused(capsys, ["export", tmp_path / "missing.ckpt", tmp_path / "x.safetensors"], "does not exist")


def test_output_paths_are_checked_before_the_work(tmp_path, export, image, capsys):
    folder = tmp_path / "folder.json"
    folder.mkdir()
    refused(capsys, ["score", export, image, "--json", folder], "is a folder")
    refused(capsys, ["score", export, image, "--json", "/dev/null"], "not a regular file")
    refused(capsys, ["score", export, image, "--json", image / "x.json"], "is a file, not a folder")
    refused(capsys, ["score", export, image, "--json", "/proc/flatplay.json"], "under /proc")
    (tmp_path / "folder.safetensors").mkdir()
    refused(capsys, ["export", export, tmp_path / "folder.safetensors"], "is a folder")
    refused(capsys, ["export", export, "/proc/x.safetensors"], "under /proc")
    refused(capsys, ["register", image, "--out", folder], "is a folder")
    refused(capsys, ["compare", export, "--out", image, "--progress", "false"], "is a file, not a folder")
    refused(capsys, ["compare", export, "--out", tmp_path / "c", "--table_md", folder], "is a folder")
    assert not any(folder.iterdir()) and not (tmp_path / "c").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.json", "folder.safetensors"]


@pytest.fixture(scope="module")
def tangram_run(tmp_path_factory):
    """A finished Tangram free-play run (RaIR only, two steps)."""
    from plan.config import from_dict
    from plan.freeplay import build, run

    cfg = {"env": {"name": "tangram", "params": {}},
           "reward": {"regularity": {"weight": 1.0, "params": {"precision": 1}}},
           "planner": {"horizon": 2, "n_trajectories": 8, "elites_size": 2, "n_inner_iterations": 1},
           "run": {"max_steps": 1, "seed": 0, "cache": True, "animation_frames": 2, "judge": False}}
    out = tmp_path_factory.mktemp("runs") / "tangram"
    run(build(from_dict(cfg)), out)
    return out


def test_env_misfits_are_refused_by_compare_as_by_plan(tmp_path, export, tangram_run, capsys):
    from flatplay.envs import make_core
    from flatplay.errors import ConfigError
    from flatplay.scorers import load_scorer
    from plan.config import check_scorer_fits as plan_check
    from plan.compare.posthoc import check_scorer_fits as compare_check

    assert plan_check is compare_check  # one function, called from both commands
    with pytest.raises(ConfigError, match="trained on 'shapegrid' renders but env.name is 'tangram'"):
        plan_check(load_scorer(str(export)), make_core("tangram"), "tangram")
    small = ["--samples.n_random", 4, "--samples.n_true", 2, "--samples.n_rollouts", 1, "--samples.rollout_steps", 2,
             "--bootstrap.n", 10, "--progress", "false"]
    refused(capsys, ["compare", export, *small, "--env.name", "tangram", "--out", tmp_path / "a"],
            "model .* was trained on 'shapegrid' renders but env.name is 'tangram'")
    refused(capsys, ["compare", export, *small, "--env.params", "{size: 4}", "--out", tmp_path / "b"],
            "renders")
    refused(capsys, ["compare", export, *small, "--posthoc", f"[{tangram_run}]", "--out", tmp_path / "c"],
            r"posthoc run .* was trained on 'shapegrid' renders but env.name is 'tangram'")
    assert not any((tmp_path / d).exists() for d in "abc")


@pytest.fixture(scope="module")
def mnist(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mnist")
    write_tiny_mnist(folder, n=16)
    return folder


def _train(folder, out, *extra):
    return ["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
            f"--data.source=mnist:{folder}", "--data.val_random=4", "--trainer.max_epochs=1",
            f"--trainer.default_root_dir={out}", f"--trainer.logger.init_args.save_dir={out}",
            "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false", *extra]


def test_train_refuses_bad_data_checkpoints_and_configs_before_any_file(tmp_path, mnist, capsys):
    from flatplay.data import write_idx

    out = tmp_path / "runs"
    # a .gz that is not gzip; labels outside the classes (validated before fit, not mid-fit)
    gz = tmp_path / "gz"
    write_tiny_mnist(gz, n=8)
    (gz / "train-images-idx3-ubyte.gz").write_bytes(b"not gzip at all")
    refused(capsys, _train(gz, out), "not a valid gzip file")
    labels = tmp_path / "labels"
    _, y = write_tiny_mnist(labels, n=8)
    write_idx(labels / "train-labels-idx1-ubyte.gz", np.where(np.arange(8) == 3, 12, y).astype(np.uint8))
    refused(capsys, _train(labels, out), "labels outside the classes 0-9 .*12 at index 3")
    # --ckpt_path: missing, truncated, hostile, a weights-only export
    refused(capsys, _train(mnist, out, f"--ckpt_path={tmp_path / 'missing.ckpt'}"), "no such file")
    torch.save({"state_dict": {}, "epoch": 0}, tmp_path / "whole.ckpt")
    raw = (tmp_path / "whole.ckpt").read_bytes()
    (tmp_path / "cut.ckpt").write_bytes(raw[: len(raw) // 2])
    refused(capsys, _train(mnist, out, f"--ckpt_path={tmp_path / 'cut.ckpt'}"), "damaged or truncated")
    torch.save({"state_dict": {"net.x": _Marker(tmp_path / "PWNED")}}, tmp_path / "hostile.ckpt")
    refused(capsys, _train(mnist, out, f"--ckpt_path={tmp_path / 'hostile.ckpt'}"), "refused.*could run code")
    refused(capsys, _train(mnist, out, f"--ckpt_path={tmp_path / 'whole.ckpt'}"), "cannot resume training")
    assert not (tmp_path / "PWNED").exists()
    # an unknown class_path; a YAML syntax error
    refused(capsys, _train(mnist, out, "--model", "train.NoSuchModule"),
            "class_path 'train.NoSuchModule'.*has no attribute 'NoSuchModule'")
    (tmp_path / "bad.yaml").write_text("model: [\n  a: b\n")
    refused(capsys, ["train", "--config", tmp_path / "bad.yaml"], r"bad.yaml: not valid YAML \(.* at line 3, column 1\)")
    refused(capsys, _train(mnist, out, "--trainer.max_epochs", "many"), 'trainer.max_epochs".*int')
    assert not out.exists()


def test_compare_refuses_values_that_collapse_or_explode_before_loading_models(tmp_path, capsys):
    spec = tmp_path / "never_loaded.safetensors"
    for args, message in [(["--bootstrap.n", 0], r"bootstrap.n must be an integer in \[10, 100000\]"),
                          (["--bootstrap.n", 10 ** 7], "bootstrap.n"),
                          (["--bootstrap.level", 1.0], "bootstrap.level"),
                          (["--bootstrap.seed", -1], "bootstrap.seed"),
                          (["--seed", -1], "seed must be"),
                          (["--samples.n_random", 0], "samples.n_random"),
                          (["--samples.n_random", 10 ** 9], r"samples.n_random must be an integer in \[1, 100000\]"),
                          (["--samples.val_fraction", 1.5], "samples.val_fraction"),
                          (["--samples.split_seed", -2], "samples.split_seed"),
                          (["--resolution.sizes", "[0]"], "resolution.sizes"),
                          (["--bootstrap.n", "ten"], 'bootstrap.n".*int')]:
        refused(capsys, ["compare", spec, *args, "--out", tmp_path / "out", "--progress", "false"], message)
    assert not (tmp_path / "out").exists()


def test_a_second_train_on_the_same_output_folder_is_refused(tmp_path, mnist, capsys):
    """The output folder of a running fit is locked (flatplay.atomic.folder_lock): a second
    ``flatplay train`` writing there gets one line, exit 2, and writes nothing."""
    from flatplay.atomic import LOCK_NAME, folder_lock

    root = tmp_path / "runs" / "lightning_logs"  # the logger's root: it holds the version_N run directories
    with folder_lock(root):  # what a running `flatplay train` holds
        refused(capsys, _train(mnist, tmp_path / "runs"), f"{root} is in use by another process .*wait for it to end")
    assert [p.name for p in root.iterdir()] == [LOCK_NAME]
    # the lock is released when a fit ends: the same folder trains again
    from flatplay.cli import main

    assert main(_train(mnist, tmp_path / "runs")) == 0
    assert (root / "version_0" / "checkpoints" / "last.ckpt").exists()
