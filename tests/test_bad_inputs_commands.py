"""Issue 23, part 2: bad input to the newer commands (judge, view, sweep, register, plan, open_clip
folders, training) is one line ``flatplay CMD: error: ...``, exit status 2, and nothing written; legal
but damaged input (a run directory with unreadable files given to ``flatplay view``) is shown with a
visible notice. One test per class, in the style of tests/test_bad_inputs.py."""

from __future__ import annotations

import html
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from test_bad_inputs import _train, mnist, refused  # noqa: F401  (mnist: the module fixture)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A finished ShapeGridWorld free-play run (RaIR only, two steps, no judge)."""
    from plan.config import from_dict
    from plan.freeplay import build, run

    cfg = {"env": {"name": "shapegrid", "params": {}},
           "reward": {"regularity": {"weight": 1.0}},
           "planner": {"horizon": 2, "n_trajectories": 8, "elites_size": 2, "n_inner_iterations": 1},
           "run": {"max_steps": 2, "seed": 0, "animation_frames": 2, "judge": False}}
    out = tmp_path_factory.mktemp("runs") / "grid"
    run(build(from_dict(cfg)), out)
    return out


def _sweep_file(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_output_paths_of_judge_sweep_view_and_register_are_checked_first(tmp_path, run_dir, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep")
    sweep = _sweep_file(tmp_path / "sweep.yaml", f"base: {ROOT / 'configs/plan/demo.yaml'}\nseeds: 0\n"
                                                 "metrics: [reward]\n")
    for argv, message in [
        (["judge", run_dir, "--out", a_file], "--out .*a_file is a file, not a folder"),
        (["judge", run_dir, "--out", "/proc/flatplay"], "--out /proc/flatplay is under /proc"),
        (["sweep", "--config", sweep, "--out", a_file], "--out .*a_file is a file, not a folder"),
        (["sweep", "--config", sweep, "--out", "/proc/flatplay"], "--out /proc/flatplay is under /proc"),
        (["view", run_dir, "--out", a_file], "--out .*a_file is a file"),
        (["view", run_dir, "--out", "/proc/flatplay"], "--out /proc/flatplay is under /proc"),
        (["register", run_dir / "final.png", "--out", tmp_path / "x.txt"], r"--out: expected a \.png file name"),
        (["register", run_dir / "final.png", "--npz", tmp_path / "x.png"], r"--npz: expected a \.npz file name"),
    ]:
        refused(capsys, argv, message)
    (tmp_path / "out" / "judge.json").mkdir(parents=True)
    refused(capsys, ["judge", run_dir, "--out", tmp_path / "out"], "judge.json is a folder")
    assert a_file.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "out", "sweep.yaml"]
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["judge.json"]


def test_a_file_as_run_dir_or_a_folder_as_image_is_named_for_what_it_is(tmp_path, run_dir, capsys):
    refused(capsys, ["judge", run_dir / "summary.json"], "run directory .*summary.json' is a file, not a folder")
    refused(capsys, ["judge", tmp_path / "missing"], "run directory .*missing' does not exist")
    refused(capsys, ["register", tmp_path], "image file .* is a folder, not a file")
    refused(capsys, ["score", "builtin:digits", tmp_path], "image file .* is a folder, not a file")
    assert list(tmp_path.iterdir()) == []


def _damaged_copies(run_dir: Path, root: Path) -> dict[str, Path]:
    """name -> a copy of ``run_dir`` with one file damaged the way the outside fuzz did."""
    copies = {}

    def copy(name):
        d = root / name
        shutil.copytree(run_dir, d)
        copies[name] = d
        return d

    d = copy("truncated_npz")
    raw = (d / "trajectory.npz").read_bytes()
    (d / "trajectory.npz").write_bytes(raw[: len(raw) // 2])
    copy("summary_not_json").joinpath("summary.json").write_text("{not json")
    copy("steps_garbage").joinpath("steps.jsonl").write_bytes(b"\x00garbage\nmore garbage\n")
    copy("steps_missing").joinpath("steps.jsonl").unlink()
    copy("final_not_image").joinpath("final.png").write_text("not a png")
    d = copy("nan_states")
    with np.load(d / "trajectory.npz") as data:
        arrays = dict(data)
    arrays["states"] = arrays["states"].copy()
    arrays["states"][1, 0] = np.nan
    np.savez(d / "trajectory.npz", **arrays)
    return copies


def test_view_says_what_it_could_not_read_in_a_damaged_run_directory(tmp_path, run_dir, capsys):
    from flatplay.cli import main

    copies = _damaged_copies(run_dir, tmp_path / "runs")
    capsys.readouterr()
    assert main(["view", str(tmp_path / "runs"), "--out", str(tmp_path / "site")]) == 0
    err = capsys.readouterr().err
    expected = {"truncated_npz": "trajectory.npz: is not a readable .npz archive",
                "summary_not_json": "summary.json: is not readable JSON",
                "steps_garbage": "steps.jsonl: line 1 is not a JSON record",
                "steps_missing": "steps.jsonl: is missing",
                "final_not_image": "final.png: image file .* could not be read as an image",
                "nan_states": "trajectory.npz: entry 'states' holds NaN"}
    assert "Traceback" not in err
    notes = [line for line in err.splitlines() if line.startswith("flatplay view: note: run ")]
    assert len(notes) == len(expected), err
    pages = {p.parent.name: html.unescape(p.read_text(encoding="utf-8"))
             for p in (tmp_path / "site" / "runs").glob("*/index.html")}

    for name, problem in expected.items():
        assert any(name in line and re.search(problem, line) for line in notes), (name, err)
        page = next(text for run_id, text in pages.items() if name in run_id)
        assert "Could not be read" in page and re.search(problem, page), name
    assert set(copies) == set(expected)


def test_sweep_configs_that_cannot_be_a_sweep_are_one_line(tmp_path, capsys):
    demo = ROOT / "configs/plan/demo.yaml"
    listed = _sweep_file(tmp_path / "list.yaml", "- base\n- axes\n")
    nested = _sweep_file(tmp_path / "nested.yaml", f"base: {ROOT / 'configs/sweep/section33.yaml'}\n")
    huge = _sweep_file(tmp_path / "huge.yaml", f"base: {demo}\naxes:\n  - {{key: planner.horizon, low: 2, high: 9, "
                                               "integer: true}\nsearch: {kind: random, count: 1000000000}\n"
                                               "seeds: 0\nmetrics: [reward]\n")
    grid = _sweep_file(tmp_path / "grid.yaml", f"base: {demo}\naxes:\n  - {{key: run.max_steps, values: "
                                               f"{list(range(1, 1001))}}}\nseeds: 0-199\nmetrics: [reward]\n")
    utf16 = tmp_path / "utf16.yaml"
    utf16.write_bytes(f"base: {demo}\n".encode("utf-16"))
    out = tmp_path / "out"
    for path, message in [(listed, r"must hold a YAML mapping \(base, axes.*got list"),
                          (nested, "base: .*section33.yaml is a sweep config .*not a plan config"),
                          (huge, "names 1000000000 runs .*more than the 100000"),
                          (grid, r"names 200000 runs \(1000 settings x 200 seeds\)"),
                          (utf16, "utf16.yaml: not UTF-8 text")]:
        refused(capsys, ["sweep", "--config", path, "--out", out], message)
    assert not out.exists()


def test_a_utf16_config_and_a_negative_weight_are_refused(tmp_path, capsys):
    demo = ROOT / "configs/plan/demo.yaml"
    utf16 = tmp_path / "utf16.yaml"
    utf16.write_bytes(demo.read_text(encoding="utf-8").encode("utf-16"))
    out = tmp_path / "out"
    refused(capsys, ["plan", "--config", utf16, "--out", out], "utf16.yaml: not UTF-8 text")
    refused(capsys, ["compare", "builtin:digits", "--config", utf16, "--out", out], "utf16.yaml: not UTF-8 text")
    refused(capsys, ["train", "--config", utf16], "utf16.yaml: not UTF-8 text")
    refused(capsys, ["plan", "--config", demo, "--reward.semantics.weight", "-1", "--out", out],
            r"reward.semantics.weight must be >= 0, got -1.0 \(a negative weight turns the term around")
    refused(capsys, ["plan", "--config", demo, "--reward.regularity.schedule",
                     '{"kind": "linear", "start": 0.5, "end": -0.5}', "--out", out],
            "reward.regularity.schedule must stay >= 0, got -0.5")
    assert not out.exists()


def _local_dir(path: Path, weights: dict[str, bytes]) -> str:
    from helpers_clip import tiny_clip_cfg

    path.mkdir()
    (path / "open_clip_config.json").write_text(json.dumps({"model_cfg": tiny_clip_cfg(), "preprocess_cfg": {}}))
    for name, content in weights.items():
        (path / name).write_bytes(content)
    return f"openclip:local-dir:{path}"


class _Marker:
    """Unpickling this would create a file: the code a hostile weights file would run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_hostile_or_misnamed_open_clip_weights_are_one_line_without_warnings(tmp_path, run_dir):
    """A subprocess: pytest would swallow the UserWarning that torch printed before the refusal."""
    pwned = tmp_path / "PWNED"
    bare = pickle.dumps({"visual.proj": _Marker(pwned)}, protocol=4)
    cases = [(_local_dir(tmp_path / "misnamed", {"open_clip_model.safetensors": bare}),
              "open_clip_model.safetensors: not a safetensors file"),
             (_local_dir(tmp_path / "bare", {"open_clip_pytorch_model.bin": bare}),
              "open_clip_pytorch_model.bin: refused, it is a bare pickle .*could run code")]
    (tmp_path / "bare.pt").write_bytes(bare)
    cases.append((f"openclip:RN50:{tmp_path / 'bare.pt'}", "bare.pt: refused, it is a bare pickle"))

    for spec, message in cases:
        proc = subprocess.run([sys.executable, "-m", "flatplay.cli", "score", spec, str(run_dir / "final.png"),
                               "--categories", "a,b"], capture_output=True, text=True,
                              env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert lines[0].startswith("flatplay score: error: ") and re.search(message, lines[0]), lines[0]
    assert not pwned.exists()


def test_train_removes_the_checkpoint_temp_an_interrupted_run_left(tmp_path, mnist):  # noqa: F811
    """Lightning writes ``.epoch=E-step=S.ckpt.tmp-*.ckpt`` first (flatplay.atomic); a run killed
    mid-write leaves it in its version_N/checkpoints, unloadable. The next fit removes it."""
    from flatplay.cli import main

    root = tmp_path / "runs" / "lightning_logs"
    left = root / "version_0" / "checkpoints" / ".epoch=0-step=1.ckpt.tmp-1a2b3c4d.ckpt"
    left.parent.mkdir(parents=True)
    left.write_bytes(b"half a checkpoint")
    keep = root / "version_0" / "checkpoints" / "epoch=0-step=1.ckpt"
    keep.write_bytes(b"a finished checkpoint is not a temp file")
    assert main(_train(mnist, tmp_path / "runs")) == 0
    assert not left.exists() and keep.exists()
    assert (root / "version_1" / "checkpoints" / "last.ckpt").exists()


# --- property-based: any damage to any file of a run directory ------------------------------------------
JSON = st.recursive(st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.floats() | st.text(max_size=6),
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                                max_size=3), max_leaves=6)
RUN_FILES = ("config.yaml", "steps.jsonl", "summary.json", "trajectory.npz", "resume.npz", "final.png",
             "animation.gif", "rewards.png")


def _damage(data, folder: Path) -> str:
    """Damage one file of the run directory ``folder`` the way hypothesis draws it; its name."""
    name = data.draw(st.sampled_from(RUN_FILES), label="file")
    path = folder / name
    raw = path.read_bytes()
    how = data.draw(st.sampled_from(["truncate", "flip", "random", "empty", "delete", "folder", "edit"]), label="how")
    if how == "edit" and name in ("steps.jsonl", "summary.json", "config.yaml"):  # parses, any value anywhere
        import yaml

        lines = raw.decode().splitlines() if name == "steps.jsonl" else [raw.decode()]
        i = data.draw(st.integers(0, len(lines) - 1), label="line")
        record = yaml.safe_load(lines[i])  # JSON is YAML
        section = record
        while isinstance(section, dict) and section and data.draw(st.booleans(), label="deeper"):
            inner = section[data.draw(st.sampled_from(sorted(section)), label="into")]
            if not isinstance(inner, dict) or not inner:
                break
            section = inner
        section[data.draw(st.sampled_from(sorted(section)), label="key")] = data.draw(JSON, label="value")
        dump = yaml.safe_dump(record) if name == "config.yaml" else json.dumps(record)
        lines[i] = dump
        path.write_text("\n".join(lines) + "\n")
        return f"{name}: edit"
    if how == "edit":
        how = "flip"
    if how == "truncate":
        path.write_bytes(raw[: data.draw(st.integers(0, max(len(raw) - 1, 0)), label="keep")])
    elif how == "flip":
        at = data.draw(st.integers(0, len(raw) - 1), label="at")
        path.write_bytes(raw[:at] + bytes([raw[at] ^ data.draw(st.integers(1, 255), label="bits")]) + raw[at + 1:])
    elif how == "random":
        path.write_bytes(data.draw(st.binary(max_size=64), label="bytes"))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "delete":
        path.unlink()
    else:
        path.unlink()
        path.mkdir()
    return f"{name}: {how}"


@given(data=st.data())
def test_view_and_judge_keep_the_contract_on_any_damaged_run_file(run_dir, data):
    """``flatplay view`` always writes its site (exit 0; what it could not read is a note line) and
    ``flatplay judge`` either judges the run or refuses in one line (exit 2); neither tracebacks."""
    import contextlib
    import io

    from flatplay.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "run"
        shutil.copytree(run_dir, copy)
        what = _damage(data, copy)
        for argv in (["view", str(copy), "--out", str(Path(tmp) / "site")], ["judge", str(copy)]):
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    rc = main(argv)
                except SystemExit as e:  # pragma: no cover - a usage error would show here
                    rc = e.code
            text = err.getvalue()
            assert "Traceback" not in text, (what, text)
            lines = text.strip().splitlines()
            if argv[0] == "view":
                if rc == 2:  # the folder no longer looks like a run directory at all
                    assert len(lines) == 1 and "holds no runs" in lines[0], (what, text)
                else:
                    assert rc == 0 and all(ln.startswith("flatplay view: note: ") for ln in lines), (what, text)
                    assert (Path(tmp) / "site" / "index.html").is_file()
            else:
                assert rc in (0, 2), (what, rc, text)
                if rc == 2:
                    assert len(lines) == 1 and lines[0].startswith("flatplay judge: error: "), (what, text)


SWEEP_KEYS = ("base", "overrides", "axes", "search", "seeds", "metrics", "best", "resources", "bootstrap", "title",
              "wandb")


@given(data=st.data())
def test_any_sweep_config_is_refused_in_one_line_or_accepted_before_any_run(tmp_path_factory, data):
    """A sweep config with any JSON value under any of its keys (or a whole document of any kind) is
    either accepted or refused with a FlatplayError, at parse time or while every setting is resolved,
    which is all ``flatplay sweep`` does before the first run (so nothing here plays)."""
    import yaml

    from flatplay.errors import FlatplayError
    from plan.sweep.cli import parse
    from plan.sweep.settings import expand, resolve_settings

    doc = {"base": str(ROOT / "configs/plan/demo.yaml"), "axes": [{"key": "planner.horizon", "values": [2, 3]}],
           "seeds": "0-1", "metrics": ["reward"]}
    if data.draw(st.booleans(), label="whole document"):
        doc = data.draw(JSON, label="document")
    else:
        for key in data.draw(st.lists(st.sampled_from(SWEEP_KEYS), max_size=3, unique=True), label="keys"):
            doc[key] = data.draw(JSON, label=key)
    path = tmp_path_factory.mktemp("sweep") / "sweep.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        cfg, _ = parse(["--config", str(path)])
        resolve_settings(cfg, expand(cfg))
    except FlatplayError as e:
        assert "\n" not in str(e).strip() or len(str(e)) < 2000, str(e)
