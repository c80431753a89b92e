"""Property-based inputs of ``flatplay score``, ``export`` and ``compare`` (issue 11): damaged
checkpoints (truncations, byte flips, metadata edits of a small valid export and of a Lightning-style
checkpoint), odd images (sizes, modes, formats, truncations) and bad arguments all keep the contract

    exit status 0 (the input was usable after all: a flipped weight byte is still a weight), or
    exit status 2 with exactly one line ``flatplay CMD: error: ...`` on stderr and no traceback;
    the output file absent unless the command succeeded (and then it loads).

Calls are in-process (``flatplay.cli.main``), so a traceback surfaces here as the exception itself.
The profiles of tests/conftest.py set how many examples run (``--hypothesis-profile deep``).
"""

import contextlib
import io
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from flatplay.cli import main as flatplay_main
from helpers_clip import make_tiny_flatnet_export

JSON = st.recursive(st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.floats() | st.text(max_size=6),
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                                max_size=3), max_leaves=6)
META_PATHS = [("format",), ("version",), ("kind",), ("architecture",), ("architecture", "arch"),
              ("architecture", "input_size"), ("architecture", "num_classes"), ("categories",), ("normalization",),
              ("normalization", "mean"), ("normalization", "std"), ("render",), ("render", "env"),
              ("render", "params"), ("prompts",), ("train_config",)]


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = flatplay_main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def assert_contract(argv, output: Path | None = None) -> int:
    """Run ``argv``; assert the contract of the module docstring; return the exit status."""
    rc, _, err = run_cli(argv)
    assert "Traceback" not in err, err
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"flatplay {argv[0]}: error: "), err
        assert output is None or not output.exists(), f"{output} written by a refused command"
    else:
        assert rc == 0, (rc, err)
    return rc


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A folder with a valid tiny export, a Lightning-style checkpoint and a white image."""
    import cv2

    from flatplay.scorers.checkpoint import read_checkpoint

    root = tmp_path_factory.mktemp("fuzz")
    export = make_tiny_flatnet_export(root / "flatnet.safetensors")
    weights, meta = read_checkpoint(export)
    torch.save({"epoch": 0, "global_step": 1, "flatplay": meta,
                "state_dict": {f"net.{k}": v for k, v in weights.items()}}, root / "model.ckpt")
    cv2.imwrite(str(root / "white.png"), np.full((28, 28, 3), 255, np.uint8))
    return root


def _fresh(work: Path) -> Path:
    return Path(tempfile.mkdtemp(dir=work))


def _score_and_export(work: Path, damaged: Path) -> None:
    assert_contract(["score", damaged, work / "white.png", "--json", damaged.parent / "scores.json"],
                    damaged.parent / "scores.json")
    out = damaged.parent / "out.safetensors"
    if assert_contract(["export", damaged, out], out) == 0:
        from flatplay.scorers import load_scorer

        load_scorer(str(out))  # what export writes loads


def _damage(data: bytes, draw, header: int) -> bytes:
    kind = draw(st.sampled_from(["truncate", "flip", "flip_header"]))
    if kind == "truncate":
        return data[:draw(st.integers(0, len(data) - 1))]
    raw = bytearray(data)
    span = max(1, min(header, len(raw))) if kind == "flip_header" else len(raw)
    for pos in draw(st.lists(st.integers(0, span - 1), min_size=1, max_size=6)):
        raw[pos] = draw(st.integers(0, 255))
    return bytes(raw)


@given(data=st.data())
def test_damaged_exports(work, data):
    raw = (work / "flatnet.safetensors").read_bytes()
    damaged = _fresh(work) / "damaged.safetensors"
    damaged.write_bytes(_damage(raw, data.draw, 8 + int.from_bytes(raw[:8], "little")))
    _score_and_export(work, damaged)


@given(path=st.sampled_from(META_PATHS), value=JSON, delete=st.booleans())
def test_metadata_edits(work, path, value, delete):
    raw = (work / "flatnet.safetensors").read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8:8 + n])
    meta = json.loads(header["__metadata__"]["flatplay"])
    node = meta
    for key in path[:-1]:
        node = node.get(key) if isinstance(node, dict) else None
    if isinstance(node, dict):
        if delete:
            node.pop(path[-1], None)
        else:
            node[path[-1]] = value
    header["__metadata__"]["flatplay"] = json.dumps(meta)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    damaged = _fresh(work) / "edited.safetensors"
    damaged.write_bytes(len(text).to_bytes(8, "little") + text + raw[8 + n:])
    _score_and_export(work, damaged)


@given(data=st.data())
def test_damaged_lightning_checkpoints(work, data):
    raw = (work / "model.ckpt").read_bytes()
    damaged = _fresh(work) / "damaged.ckpt"
    damaged.write_bytes(_damage(raw, data.draw, 1024))
    _score_and_export(work, damaged)


MODES = {"L": 1, "LA": 2, "RGB": 3, "RGBA": 4, "P": 1, "1": 1, "I;16": 1, "I": 1, "F": 1}


@given(mode=st.sampled_from(sorted(MODES)), fmt=st.sampled_from(["PNG", "JPEG", "GIF", "BMP", "TIFF"]),
       height=st.integers(1, 48), width=st.integers(1, 48), seed=st.integers(0, 2 ** 16),
       cut=st.one_of(st.none(), st.floats(0.0, 0.99)))
def test_odd_images(work, mode, fmt, height, width, seed, cut):
    from PIL import Image

    rng = np.random.default_rng(seed)
    if mode in ("I;16", "I"):
        pixels = rng.integers(0, 65536, (height, width)).astype(np.uint16 if mode == "I;16" else np.int32)
    elif mode == "F":
        pixels = rng.random((height, width)).astype(np.float32)
    else:
        shape = (height, width) if MODES[mode] == 1 else (height, width, MODES[mode])
        pixels = rng.integers(0, 256, shape).astype(np.uint8)
    image = Image.fromarray(pixels, mode="L" if mode in ("P", "1") else None)
    if mode in ("P", "1"):
        image = image.convert(mode)
    buffer = io.BytesIO()
    try:
        image.save(buffer, format=fmt)
    except (OSError, ValueError, KeyError):
        return  # Pillow cannot write this mode in this format: nothing to test
    content = buffer.getvalue()
    if cut is not None:
        content = content[:int(len(content) * cut)]
    path = _fresh(work) / f"odd.{fmt.lower()}"
    path.write_bytes(content)
    out = path.parent / "scores.json"
    if assert_contract(["score", work / "flatnet.safetensors", path, "--json", out], out) == 0:
        assert json.loads(out.read_text())["images"][0]["image"] == str(path)


NUMBERS = st.one_of(st.integers(-10 ** 15, 10 ** 15).map(str), st.floats().map(str),
                    st.sampled_from(["", "nan", "inf", "-inf", "1e309", "1e-320", "abc", "0", "-1", "0.5", "[]"]))


@given(data=st.data())
def test_bad_score_arguments(work, data):
    folder = _fresh(work)
    (folder / "dir.json").mkdir()
    (folder / "notes.txt").write_text("not an image")
    spec = data.draw(st.sampled_from([work / "flatnet.safetensors", "builtin:digits", "builtin:nope", folder,
                                      folder / "missing.safetensors", folder / "notes.txt", "openclip:", "x:y:z"]))
    images = data.draw(st.lists(st.sampled_from([work / "white.png", folder / "missing.png", folder,
                                                 folder / "notes.txt"]), min_size=1, max_size=3))
    options = data.draw(st.lists(st.sampled_from(["--tau", "--alpha-l", "--beta-i", "--batch-size", "--precision",
                                                  "--device", "--categories", "--prefix", "--baseline-mode",
                                                  "--image-baseline", "--json"]), max_size=4, unique=True))
    argv = ["score", spec, *images]
    json_out = None
    for option in options:
        if option == "--json":
            json_out = data.draw(st.sampled_from([folder / "dir.json", folder / "out.json", Path("/dev/null"),
                                                  folder / "notes.txt" / "x.json", Path("/proc/x.json")]))
            value = json_out
        elif option == "--precision":
            value = data.draw(st.sampled_from(["fp32", "bf16", "fp8", "", "FP32"]))
        elif option == "--device":
            value = data.draw(st.sampled_from(["cpu", "cuda:7", "meta", "abc", ""]))
        elif option == "--categories":
            value = data.draw(st.sampled_from(["0,1", "", ",", "0,0", "x", "0," * 40]))
        elif option == "--baseline-mode":
            value = data.draw(st.sampled_from(["text", "negation", "other"]))
        elif option in ("--prefix", "--image-baseline"):
            value = data.draw(st.sampled_from(["a ", str(folder), str(work / "white.png")]))
        else:
            value = data.draw(NUMBERS)
        argv += [option, value]
    before = sorted(p.name for p in folder.iterdir())
    rc = assert_contract(argv)
    if rc == 2 or json_out is None:
        assert sorted(p.name for p in folder.iterdir()) == before  # a refused command writes nothing


@given(data=st.data())
def test_bad_export_arguments(work, data):
    folder = _fresh(work)
    (folder / "dir.safetensors").mkdir()
    (folder / "file.txt").write_text("x")
    ckpt = data.draw(st.sampled_from([work / "model.ckpt", work / "flatnet.safetensors", work / "white.png",
                                      folder, folder / "missing.ckpt"]))
    out = data.draw(st.sampled_from([folder / "out.safetensors", folder / "dir.safetensors", folder / "out.txt",
                                     folder / "file.txt" / "x.safetensors", Path("/dev/null"),
                                     Path("/proc/x.safetensors"), folder / "new" / "deep" / "x.safetensors", "",
                                     work / "model.ckpt"]))
    before = (work / "model.ckpt").read_bytes()
    if assert_contract(["export", ckpt, out]) == 0:
        from flatplay.scorers import load_scorer

        assert load_scorer(str(out)).categories == list("0123456789")
    assert (work / "model.ckpt").read_bytes() == before  # the input is never overwritten


COMPARE_FIELDS = ["--bootstrap.n", "--bootstrap.level", "--bootstrap.seed", "--seed", "--samples.n_random",
                  "--samples.n_true", "--samples.n_rollouts", "--samples.rollout_steps", "--samples.val_fraction",
                  "--samples.split_seed", "--samples.threshold_ratio", "--resolution.sizes", "--batch_size",
                  "--device", "--env.name", "--env.params", "--posthoc", "--image_sets", "--models"]


@given(data=st.data())
def test_bad_compare_values(work, data):
    """Whatever the values, a spec that does not exist is never loaded: exit 2, one line, no output."""
    folder = _fresh(work)
    fields = data.draw(st.lists(st.sampled_from(COMPARE_FIELDS), min_size=1, max_size=4, unique=True))
    argv = ["compare", folder / "missing.safetensors", "--progress", "false", "--out", folder / "out"]
    for field in fields:
        argv += [field, data.draw(st.one_of(NUMBERS, JSON.map(json.dumps)))]
    rc, _, err = run_cli(argv)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("flatplay compare: error: "), err
    assert not (folder / "out").exists()
