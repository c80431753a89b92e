"""plan.tracking: wandb logging of free play, compare and sweeps, checked in the offline run files.

Offline runs need no account and no network: wandb writes ``WANDB_DIR/wandb/offline-run-*/`` with a
``run-<id>.wandb`` log (records in LevelDB's log format, each a ``wandb_internal_pb2.Record``) and
the logged media under ``files/media/``. :func:`read_offline_run` reads them back so the tests can
assert what a run logged: its config, every history row, its summary and its media files.
"""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("wandb")

from flatplay.errors import ConfigError, FlatplayError  # noqa: E402
from plan import tracking as T  # noqa: E402

BLOCK = 32768  # LevelDB log blocks: 7-byte chunk headers (crc32 4, length 2, type 1), full/first/middle/last


def _records(path: Path):
    from wandb.proto import wandb_internal_pb2 as pb

    data = path.read_bytes()
    assert data[:4] == b":W&B"
    pos, buf = 7, b""
    while pos + 7 <= len(data):
        left = BLOCK - pos % BLOCK
        if left < 7:  # block trailer padding
            pos += left
            continue
        _, n, kind = struct.unpack("<IHB", data[pos:pos + 7])
        if n == 0 and kind == 0:
            pos += left
            continue
        buf += data[pos + 7:pos + 7 + n]
        pos += 7 + n
        if kind in (1, 4):  # a full record, or the last chunk of one
            record = pb.Record()
            record.ParseFromString(buf)
            buf = b""
            yield record


def _key(item) -> str:
    """A logged key; the parts of a nested one (a media entry: ``final/_type``) joined by "/"."""
    return "/".join(item.nested_key) if item.nested_key else item.key


def read_offline_run(run_dir: Path) -> dict:
    """``{"id", "project", "group", "tags", "name", "job_type", "config", "history", "summary", "media"}``
    of one offline run folder."""
    (log,) = list(run_dir.glob("run-*.wandb"))
    out = {"config": {}, "history": [], "summary": {}, "media": sorted(
        str(p.relative_to(run_dir / "files" / "media")) for p in (run_dir / "files" / "media").rglob("*")
        if p.is_file()) if (run_dir / "files" / "media").is_dir() else []}
    for r in _records(log):
        kind = r.WhichOneof("record_type")
        if kind == "run":
            out.update(id=r.run.run_id, project=r.run.project, group=r.run.run_group, tags=list(r.run.tags),
                       name=r.run.display_name, job_type=r.run.job_type)
            for item in r.run.config.update:
                out["config"][_key(item)] = json.loads(item.value_json)
        elif kind == "config":
            for item in r.config.update:
                out["config"][_key(item)] = json.loads(item.value_json)
        elif kind == "history":
            row = {}
            for item in r.history.item:
                row[_key(item)] = json.loads(item.value_json)
            out["history"].append(row)
        elif kind == "summary":
            for item in r.summary.update:
                out["summary"][_key(item)] = json.loads(item.value_json)
    return out


def offline_runs(wandb_dir: Path) -> list[Path]:
    """The offline run folders, once wandb's service has written everything (``run.finish()`` returns
    before its background process has flushed the log; ``wandb.teardown()`` waits for it)."""
    import wandb

    wandb.teardown()
    return sorted((wandb_dir / "wandb").glob("offline-run-*"))


@pytest.fixture
def wandb_env(tmp_path, monkeypatch):
    """Offline wandb in tmp_path: no account, no network, nothing outside the test's folder."""
    d = tmp_path / "wandb_dir"
    monkeypatch.setenv("WANDB_DIR", str(d))
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb_config"))
    monkeypatch.setenv("WANDB_CACHE_DIR", str(tmp_path / "wandb_cache"))
    monkeypatch.setenv("WANDB_DATA_DIR", str(tmp_path / "wandb_data"))
    return d


# --- settings ---------------------------------------------------------------------------------------
def test_settings_and_milestones_by_hand():
    assert T.as_config(None) == T.WandbConfig() and not T.WandbConfig().enabled
    assert T.as_config("offline").mode == "offline"
    assert T.as_config({"mode": "online", "project": "p", "tags": ["a"]}).tags == ["a"]
    with pytest.raises(ConfigError, match="run.wandb.mode must be one of"):
        T.as_config({"mode": "sometimes"})
    with pytest.raises(ConfigError, match="run.wandb.colour is not a known parameter"):
        T.as_config({"colour": "red"})
    assert T.milestone_steps(12, 4) == {3, 6, 9, 12}
    assert T.milestone_steps(3, 6) == {1, 2, 3}  # never more milestones than steps
    assert T.milestone_steps(10, 0) == set()
    record = {"step": 2, "reward": -1.5, "terms": {"semantics": -1.0, "regularity": -1.0},
              "weights": {"semantics": 1.0, "regularity": 0.5}, "entropy": 1.0, "top_class": "7",
              "top_prob": 0.25, "evaluations": 300, "unique_evaluations": 120, "seconds": 0.5, "action": [0.1]}
    assert T.step_metrics(record) == {"reward": -1.5, "terms/semantics": -1.0, "terms/regularity": -1.0,
                                      "weights/semantics": 1.0, "weights/regularity": 0.5, "entropy": 1.0,
                                      "top_class": "7", "top_prob": 0.25, "evaluations": 300,
                                      "unique_evaluations": 120, "seconds": 0.5, "evals_per_s": 600.0}


def test_disabled_needs_no_wandb(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "wandb", None)  # as if wandb were not installed
    assert T.start_plan({"mode": "disabled"}, {"run": {"max_steps": 3}}, tmp_path / "run") is None
    assert T.log_compare(None, tmp_path) is None
    assert not (tmp_path / "run").exists()
    with pytest.raises(FlatplayError, match="wandb is not installed") as e:
        T.start_plan({"mode": "offline"}, {}, tmp_path / "run")
    assert "\n" not in str(e.value)


# --- a free-play run, offline -----------------------------------------------------------------------
class TinyCore:
    """Renders a state [x] as a 4x4 image whose every pixel is x (enough to check milestone images)."""

    def render(self, states):
        states = np.asarray(states)
        return np.broadcast_to(states[:, :1, None, None].astype(np.uint8), (len(states), 4, 4, 3)).copy()


def _records_for(steps):
    return [{"step": t, "reward": -1.0 + 0.1 * t, "terms": {"semantics": -1.0 + 0.1 * t},
             "weights": {"semantics": 1.0}, "entropy": 1.0 - 0.1 * t, "top_class": str(t % 3),
             "top_prob": 0.1 * t, "evaluations": 100, "unique_evaluations": 40, "seconds": 0.25} for t in steps]


def _finish_files(run_dir: Path, steps: int):
    import imageio.v2 as imageio

    from flatplay import atomic

    frames = [np.full((8, 8, 3), 40 * k, np.uint8) for k in range(steps + 1)]
    imageio.imwrite(run_dir / "final.png", frames[-1])
    imageio.mimsave(run_dir / "animation.gif", frames, format="GIF", duration=0.1)
    imageio.imwrite(run_dir / "rewards.png", np.zeros((20, 30, 3), np.uint8))
    atomic.write_json(run_dir / "summary.json", {"steps": steps, "reward": -0.6, "top_class": "1",
                                                 "top_prob": 0.4, "final_state": [1.0, 2.0]})


def test_plan_tracker_logs_steps_milestones_and_outputs_offline(tmp_path, wandb_env):
    cfg = {"env": {"name": "tiny", "params": {"n": 1}}, "run": {"max_steps": 4, "seed": 3,
                                                              "wandb": {"mode": "offline"}}}
    run_dir = tmp_path / "run"
    tracker = T.start_plan({"mode": "offline", "project": "fp-test", "tags": ["t1"], "milestones": 2}, cfg,
                           run_dir, core=TinyCore())
    for record in _records_for(range(1, 5)):
        tracker.on_step(record, state=np.array([10.0 * record["step"]]))
    _finish_files(run_dir, 4)
    tracker.on_end(run_dir)
    tracker.close()

    stored = json.loads((run_dir / T.ID_FILE).read_text())
    (folder,) = offline_runs(wandb_env)
    got = read_offline_run(folder)
    assert got["id"] == stored["id"] and stored["mode"] == "offline"
    assert got["project"] == "fp-test" and got["tags"] == ["t1"] and got["name"] == "run" and got["job_type"] == "plan"
    assert got["config"]["env"] == {"name": "tiny", "params": {"n": 1}}
    assert got["config"]["run"] == {"max_steps": 4, "seed": 3}  # the logger setting itself is not config
    rows = {row["_step"]: row for row in got["history"]}
    assert sorted(rows) == [1, 2, 3, 4]
    for t in (1, 2, 3, 4):
        assert rows[t]["reward"] == pytest.approx(-1.0 + 0.1 * t)
        assert rows[t]["terms/semantics"] == pytest.approx(-1.0 + 0.1 * t)
        assert rows[t]["top_class"] == str(t % 3) and rows[t]["evals_per_s"] == 400.0
    # two milestones of 4 steps: steps 2 and 4, each a 4x4 image of the state's value
    assert [t for t in rows if "milestone/_type" in rows[t]] == [2, 4]
    assert rows[2]["milestone/_type"] == "image-file" and rows[2]["milestone/caption"] == "t=2 2 (0.20)"
    milestone_files = [m for m in got["media"] if m.startswith("images/milestone_")]
    assert len(milestone_files) == 2
    import imageio.v2 as imageio

    values = sorted(int(imageio.imread(folder / "files" / "media" / m)[0, 0, 0]) for m in milestone_files)
    assert values == [20, 40]
    # the outputs at the end: final image, animation, rewards plot; the summary without the state
    assert rows[4]["final/_type"] == "image-file" and rows[4]["animation/_type"] == "video-file"
    assert rows[4]["rewards_plot/_type"] == "image-file" and rows[4]["final/caption"] == "1 (0.400)"
    assert any(m.startswith("videos/animation_") and m.endswith(".gif") for m in got["media"])
    assert got["summary"]["top_class"] == "1" and got["summary"]["steps"] == 4
    assert "final_state" not in got["summary"]


def test_resumed_plan_continues_the_same_wandb_run(tmp_path, wandb_env):
    cfg = {"run": {"max_steps": 4}}
    run_dir = tmp_path / "run"
    first = T.start_plan("offline", cfg, run_dir)
    for record in _records_for(range(1, 3)):
        first.on_step(record)
    first.close()
    again = T.start_plan("offline", cfg, run_dir, resume=True)
    for record in _records_for(range(3, 5)):
        again.on_step(record)
    again.close()
    fresh = T.start_plan("offline", cfg, tmp_path / "other")
    fresh.close()
    a, b, c = (read_offline_run(f) for f in offline_runs(wandb_env))
    ids = {a["id"], b["id"], c["id"]}
    assert len(ids) == 2  # the resumed run kept its id, the other run has its own
    resumed = [r for r in (a, b, c) if r["id"] == json.loads((run_dir / T.ID_FILE).read_text())["id"]]
    assert sorted(row["_step"] for r in resumed for row in r["history"]) == [1, 2, 3, 4]


def test_bad_project_name_is_one_line(tmp_path, wandb_env):
    with pytest.raises(FlatplayError) as e:
        T.start_plan({"mode": "offline", "project": "a/b"}, {}, tmp_path / "run")
    text = str(e.value)
    assert "\n" not in text and "Invalid project name" in text and text.startswith("wandb (offline)")
    assert not (tmp_path / "run").exists()  # nothing written for a run that did not start


def test_online_without_login_is_one_line(tmp_path, wandb_env, monkeypatch):
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # no ~/.netrc, no stored key
    monkeypatch.setenv("NETRC", str(tmp_path / "home" / ".netrc"))
    with pytest.raises(FlatplayError) as e:
        T.start_plan({"mode": "online"}, {}, tmp_path / "run")
    text = str(e.value)
    assert "\n" not in text and "wandb (online)" in text and "wandb login" in text


# --- compare and sweeps -------------------------------------------------------------------------------
def test_log_compare_writes_the_metrics_table_and_plots(tmp_path, wandb_env):
    import imageio.v2 as imageio

    out = tmp_path / "cmp"
    out.mkdir()
    (out / "metrics.csv").write_text("model,fp_entropy,tp_entropy,preferred\nflatnet,0.9,0.2,7\nclip,0.5,0.4,house\n")
    imageio.imwrite(out / "fp_vs_tp.png", np.zeros((10, 10, 3), np.uint8))
    run_id = T.log_compare({"mode": "offline", "project": "cmp"}, out, config={"seed": 5})
    (folder,) = offline_runs(wandb_env)
    got = read_offline_run(folder)
    assert got["id"] == run_id and got["job_type"] == "compare" and got["config"]["seed"] == 5
    (table,) = [m for m in got["media"] if m.endswith(".table.json")]
    doc = json.loads((folder / "files" / "media" / table).read_text())
    assert doc["columns"] == ["model", "fp_entropy", "tp_entropy", "preferred"]
    assert doc["data"] == [["flatnet", 0.9, 0.2, "7"], ["clip", 0.5, 0.4, "house"]]  # one type a column
    assert any(m.startswith("images/plots/fp_vs_tp") for m in got["media"])
    assert got["summary"]["flatnet/fp_entropy"] == 0.9 and got["summary"]["clip/tp_entropy"] == 0.4


def test_sweep_run_settings_by_hand():
    section = T.sweep_run_settings({"mode": "offline", "project": "sw", "tags": ["x"]}, sweep="tau_sweep",
                                   setting_id="tau-2", setting={"reward.semantics.params.tau": 2.0}, seed=3)
    assert section["group"] == "tau_sweep" and section["name"] == "tau-2/seed_3" and section["job_type"] == "sweep"
    assert section["tags"] == ["x", "sweep"] and section["project"] == "sw" and section["mode"] == "offline"
    assert section["config"] == {"sweep": "tau_sweep", "setting": "tau-2", "seed": 3,
                                 "reward.semantics.params.tau": 2.0}
    assert T.as_config(section) == T.WandbConfig(**section)  # a valid run.wandb section
    assert T.sweep_run_overrides(None, sweep="s", setting_id="a", setting={}, seed=0) == []
    args = T.sweep_run_overrides("offline", sweep="s", setting_id="a", setting={"k": 1}, seed=0)
    assert args[0] == "--run.wandb"
    assert json.loads(args[1])["config"] == {"sweep": "s", "setting": "a", "seed": 0, "k": 1}


# --- wired into flatplay plan ------------------------------------------------------------------------
TINY_PLANNER = {"horizon": 3, "n_trajectories": 12, "elites_size": 3, "n_inner_iterations": 2}


def _plan_config(tmp_path, tiny_flatnet_export, max_steps=4, **wandb):
    import yaml

    cfg = {"env": {"name": "shapegrid", "params": {}},
           "reward": {"semantics": {"weight": 1.0, "scorer": str(tiny_flatnet_export)},
                      "regularity": {"weight": 0.5, "params": {"precision": 1}}},
           "planner": dict(TINY_PLANNER), "run": {"max_steps": max_steps, "seed": 0}}
    if wandb:
        cfg["run"]["wandb"] = wandb
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_plan_logs_every_step_and_resume_continues_the_run(tmp_path, wandb_env, tiny_flatnet_export, capsys):
    from flatplay.cli import main
    from flatplay.runs import read_steps

    path = _plan_config(tmp_path, tiny_flatnet_export, project="fp-plan", tags=["ci"], milestones=2)
    out = tmp_path / "run"
    assert main(["plan", "--config", str(path), "--out", str(out), "--wandb", "offline", "--run.max_steps", "2"]) == 0
    assert main(["plan", "--config", str(path), "--out", str(out), "--wandb", "offline", "--resume",
                 "--run.max_steps", "2"]) == 0  # already finished: nothing new, same wandb run
    first_id = json.loads((out / T.ID_FILE).read_text())["id"]
    runs = [read_offline_run(f) for f in offline_runs(wandb_env)]
    assert {r["id"] for r in runs} == {first_id}
    got = runs[0]
    assert got["project"] == "fp-plan" and got["tags"] == ["ci"] and got["job_type"] == "plan"
    saved = yaml_config(out)
    assert got["config"]["env"] == saved["env"] and got["config"]["planner"] == saved["planner"]
    assert got["config"]["reward"]["semantics"]["weight"] == 1.0 and "wandb" not in got["config"]["run"]
    records = read_steps(out / "steps.jsonl")
    rows = {row["_step"]: row for row in got["history"]}
    for r in records:
        row = rows[r["step"]]
        assert row["reward"] == pytest.approx(r["reward"]) and row["top_class"] == r["top_class"]
        assert row["terms/regularity"] == pytest.approx(r["terms"]["regularity"])
        assert row["entropy"] == pytest.approx(r["entropy"]) and row["top_prob"] == pytest.approx(r["top_prob"])
        assert row["evals_per_s"] == pytest.approx(r["evaluations"] / r["seconds"])
    assert rows[1]["milestone/_type"] == "image-file" and rows[2]["final/_type"] == "image-file"
    summary = json.loads((out / "summary.json").read_text())
    assert got["summary"]["reward"] == pytest.approx(summary["reward"])


def yaml_config(run_dir):
    import yaml

    return yaml.safe_load((run_dir / "config.yaml").read_text())


def test_interrupted_plan_resumes_into_the_same_wandb_run(tmp_path, wandb_env, tiny_flatnet_export):
    from plan.cli import main
    from plan.freeplay import FreePlay

    path = _plan_config(tmp_path, tiny_flatnet_export, max_steps=4)
    out = tmp_path / "run"
    original = FreePlay.step
    calls = {"n": 0}

    def crash_on_third(self):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self)
    FreePlay.step = crash_on_third
    try:
        with pytest.raises(KeyboardInterrupt):
            main(["--config", str(path), "--out", str(out), "--wandb", "offline"])
    finally:
        FreePlay.step = original
    assert main(["--config", str(path), "--out", str(out), "--wandb", "offline", "--resume"]) == 0
    first, second = (read_offline_run(f) for f in offline_runs(wandb_env))
    assert first["id"] == second["id"] == json.loads((out / T.ID_FILE).read_text())["id"]
    assert [row["_step"] for row in first["history"]] == [1, 2]
    assert [row["_step"] for row in second["history"] if "reward" in row] == [3, 4]


def test_plan_refuses_a_bad_wandb_setting_before_the_run(tmp_path, wandb_env, tiny_flatnet_export, capsys):
    from flatplay.cli import main

    path = _plan_config(tmp_path, tiny_flatnet_export, mode="offline", project="bad/name")
    capsys.readouterr()
    assert main(["plan", "--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Invalid project name" in err and "Traceback" not in err
    assert not (tmp_path / "run" / "config.yaml").exists()  # refused before the run started
    assert main(["plan", "--config", str(path), "--out", str(tmp_path / "run"), "--wandb", "sometimes"]) == 2
    assert "--wandb" in capsys.readouterr().err


def test_disabled_by_default_and_resume_ignores_the_logger_setting(tmp_path, wandb_env, tiny_flatnet_export):
    from plan.cli import main

    path = _plan_config(tmp_path, tiny_flatnet_export, max_steps=2)
    out = tmp_path / "run"
    assert main(["--config", str(path), "--out", str(out)]) == 0
    assert not (out / T.ID_FILE).exists() and not (wandb_env / "wandb").exists()
    assert yaml_config(out)["run"]["wandb"]["mode"] == "disabled"
    # turning logging on for a resumed run is allowed (it changes what is logged, not the run)
    assert main(["--config", str(path), "--out", str(out), "--resume", "--wandb", "offline"]) == 0


def test_sweep_overrides_reach_the_plan_run(tmp_path, wandb_env, tiny_flatnet_export):
    from plan.cli import main

    path = _plan_config(tmp_path, tiny_flatnet_export, max_steps=1)
    args = T.sweep_run_overrides({"mode": "offline", "project": "sw"}, sweep="rair", setting_id="w-1.0",
                                 setting={"reward.regularity.weight": 1.0}, seed=2)
    out = tmp_path / "sweep" / "w-1.0" / "seed_2"
    assert main(["--config", str(path), "--out", str(out), "--run.seed", "2",
                 "--reward.regularity.weight", "1.0", *args]) == 0
    (folder,) = offline_runs(wandb_env)
    got = read_offline_run(folder)
    assert got["group"] == "rair" and got["name"] == "w-1.0/seed_2" and got["job_type"] == "sweep"
    assert got["config"]["setting"] == "w-1.0" and got["config"]["seed"] == 2
    assert got["config"]["reward.regularity.weight"] == 1.0 and got["config"]["sweep"] == "rair"
    assert got["config"]["reward"]["regularity"]["weight"] == 1.0  # the resolved config as well


# --- wired into flatplay compare ---------------------------------------------------------------------
COMPARE_SMALL = ["--samples.n_random", "16", "--samples.n_true", "8", "--samples.n_rollouts", "2",
                 "--samples.rollout_steps", "5", "--bootstrap.n", "50", "--progress", "false"]


def test_compare_logs_its_metrics_table(tmp_path, wandb_env, tiny_flatnet_export, capsys):
    import csv

    from flatplay.cli import main

    out = tmp_path / "cmp"
    assert main(["compare", str(tiny_flatnet_export), *COMPARE_SMALL, "--out", str(out),
                 "--wandb", '{"mode": "offline", "project": "cmp", "tags": ["e1"]}']) == 0
    (folder,) = offline_runs(wandb_env)
    got = read_offline_run(folder)
    assert got["job_type"] == "compare" and got["project"] == "cmp" and got["tags"] == ["e1"]
    assert got["config"]["models"][0]["spec"].endswith("flatnet.safetensors")
    (table,) = [m for m in got["media"] if m.endswith(".table.json")]
    doc = json.loads((folder / "files" / "media" / table).read_text())
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert doc["columns"] == list(rows[0]) and [r[0] for r in doc["data"]] == [r["model"] for r in rows]
    fp = doc["columns"].index("fp_entropy")
    assert doc["data"][0][fp] == pytest.approx(float(rows[0]["fp_entropy"]))
    plots = sorted(p.stem for p in out.glob("*.png"))
    assert plots and all(any(m.startswith(f"images/plots/{stem}") for m in got["media"]) for stem in plots)
    # a bad setting is one line, before anything is measured or written
    capsys.readouterr()
    assert main(["compare", str(tiny_flatnet_export), *COMPARE_SMALL, "--out", str(tmp_path / "cmp2"),
                 "--wandb", '{"mode": "offline", "project": "a#b"}']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Invalid project name" in err
    assert not (tmp_path / "cmp2").exists()
