"""The agreement study (issue 12, Section 3): the judge's verdict in summary.json, the agreement table
(plan.compare.agreement), the study command (`flatplay agreement`, plan.compare.recognizability) on
tiny settings, and the judge's agreement in `flatplay compare`'s post hoc section."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from flatplay.cli import main as flatplay_main
from flatplay.envs import make_core
from flatplay.errors import ConfigError
from flatplay.judges import judge_for, summary_verdict
from flatplay.judges.base import youden_threshold
from flatplay.judges.run import judge_run
from flatplay.rewards.semantics import SemanticsReward
from helpers_clip import make_tiny_flatnet_export
from helpers_stubs import ConfidentScorer
from plan.compare import agreement as A
from plan.compare import recognizability as R
from plan.compare import report as Rep
from plan.compare.models import RewardModel
from plan.compare.run import run_compare
from plan.compare.samples import SampleSettings
from plan.compare.statistics import Bootstrap

TINY_PLANNER = {"horizon": 2, "n_trajectories": 8, "elites_size": 2, "n_inner_iterations": 1}
BOOT = Bootstrap(n=200, seed=0)


def tiny_plan(path, max_steps=2, **run):
    """A default-grid ShapeGridWorld plan (its judge is calibrated and stored), semantics only."""
    cfg = {"env": {"name": "shapegrid", "params": {}},
           "reward": {"semantics": {"weight": 1.0, "scorer": "builtin:digits"}},
           "planner": dict(TINY_PLANNER), "run": {"max_steps": max_steps, "seed": 0, **run}}
    path.write_text(yaml.safe_dump(cfg))
    return path


def row(seed, agreed, top_prob, score, fooled_prob=0.9):
    return {"run": f"r{seed}", "seed": seed, "steps": 2, "top_class": "3", "top_prob": top_prob,
            "judge_category": "3", "judge_score": score, "recognized": agreed, "agreed": agreed,
            "fooled": A.is_fooled(top_prob, agreed, fooled_prob)}


# --- the table's arithmetic ---------------------------------------------------------------------------
def test_fooled_means_confident_and_not_recognized():
    assert A.is_fooled(0.95, False) and A.is_fooled(0.9, False)
    assert not A.is_fooled(0.95, True) and not A.is_fooled(0.89, False) and not A.is_fooled(None, False)
    assert A.is_fooled(0.6, False, fooled_prob=0.5)


def test_group_summary_by_hand():
    rows = [row(0, True, 0.95, 0.7), row(1, False, 0.95, 0.4), row(2, False, 0.5, 0.3), row(3, True, 0.8, 0.6)]
    g = A.group_summary("m", rows, BOOT)
    assert (g["n"], g["n_agreed"], g["n_fooled"]) == (4, 2, 1)
    assert g["agreement"]["mean"] == pytest.approx(0.5) and g["fooled"]["mean"] == pytest.approx(0.25)
    assert g["top_prob"]["mean"] == pytest.approx(0.8) and g["judge_score"]["mean"] == pytest.approx(0.5)
    assert set(A.measures(rows)) == set(A.MEASURES) - set(A.OPTIONAL)  # rows without RaIR / compactness
    assert "rair" not in g and "compactness" not in g
    for name in A.measures(rows):
        assert g[name]["lo"] <= g[name]["mean"] <= g[name]["hi"] and g[name]["n"] == 4
    # the interval of a 0/1 rate stays inside [0, 1]
    assert 0.0 <= g["agreement"]["lo"] and g["agreement"]["hi"] <= 1.0
    with pytest.raises(Exception, match="no runs"):
        A.group_summary("empty", [], BOOT)


def test_rair_and_compactness_are_averaged_and_paired_where_every_run_has_them():
    rows = [{**row(0, True, 0.9, 0.7), "rair": -0.5, "compactness": 1.5},
            {**row(1, False, 0.9, 0.3), "rair": -0.7, "compactness": 6.5}]
    g = A.group_summary("m", rows, BOOT)
    assert g["rair"]["mean"] == pytest.approx(-0.6) and g["compactness"]["mean"] == pytest.approx(4.0)
    other = [{**row(0, True, 0.9, 0.7), "rair": -0.4, "compactness": 1.0},
             {**row(1, False, 0.9, 0.3), "rair": -0.2, "compactness": 2.5}]
    d = A.paired_difference(rows, other, BOOT)
    assert d["rair"]["mean"] == pytest.approx(0.3) and d["compactness"]["mean"] == pytest.approx(-2.25)
    # a group whose runs lack a measure shows none of it, and the table leaves the column out
    plain = A.group_summary("p", [row(0, True, 0.9, 0.7)], BOOT)
    doc = {"fooled_prob": 0.9, "bootstrap": {"n": 10, "level": 0.95}, "groups": [g, plain], "differences": []}
    assert "compactness" not in A.table_markdown(doc)
    assert "compactness" in A.table_markdown({**doc, "groups": [g]})


def test_paired_difference_matches_seeds():
    base = [row(0, True, 0.9, 0.7), row(1, True, 0.9, 0.6), row(2, False, 0.5, 0.2)]
    other = [row(2, True, 0.7, 0.6), row(1, False, 0.99, 0.3), row(3, True, 1.0, 0.9)]
    d = A.paired_difference(base, other, BOOT)
    assert d["seeds"] == [1, 2]
    # seed 1: agreed 0 - 1, seed 2: 1 - 0 -> mean 0; top prob (0.99 - 0.9, 0.7 - 0.5) -> 0.145
    assert d["agreement"]["mean"] == pytest.approx(0.0)
    assert d["top_prob"]["mean"] == pytest.approx(0.145)
    assert d["judge_score"]["mean"] == pytest.approx(((0.3 - 0.6) + (0.6 - 0.2)) / 2)
    assert d["fooled"]["mean"] == pytest.approx(0.5)  # seed 1 fooled now, seed 2 neither
    assert A.paired_difference(base, [row(7, True, 1.0, 1.0)], BOOT) is None


def test_markdown_section_is_replaced_and_the_rest_kept():
    text = "# Title\n\nhand-written\n"
    once = R.replace_section(text, "shapegrid", "table 1")
    assert once.startswith(text.rstrip()) and "table 1" in once
    twice = R.replace_section(once + "\nafter\n", "shapegrid", "table 2")
    assert "table 1" not in twice and "table 2" in twice and twice.endswith("after\n")
    both = R.replace_section(twice, "tangram", "tangram table")
    assert "table 2" in both and "tangram table" in both
    assert R.replace_section(both, "tangram", "new").count("table 2") == 1
    begin, _ = R.markers("shapegrid")
    with pytest.raises(Exception, match="markers"):
        R.replace_section(text + begin, "shapegrid", "x")


def test_youden_without_separation_recognizes_nothing():
    # every random score passes every threshold a true creation passes: no t beats "nothing recognized"
    t, j = youden_threshold(np.array([0.2, 0.1]), np.array([False, True]), np.array([0.5, 0.3]))
    assert np.isnan(t) and j == 0.0


# --- the study config ---------------------------------------------------------------------------------
def study_data(plan, scorers, **top):
    return {"out": "runs/x", "seeds": "0-1", "bootstrap": {"n": 50},
            "envs": [{"name": "shapegrid", "plan": str(plan),
                      "models": [{"id": f"m{i}", "label": f"model {i}", "scorer": str(s)} for i, s in enumerate(scorers)]}],
            **top}


@pytest.mark.parametrize("change, words", [
    (lambda d: d.update(colour=1), "config.colour"),
    (lambda d: d["envs"][0]["models"][0].update(overrides={"planner.horizon": 4}), "reward.semantics"),
    (lambda d: d["envs"][0]["models"][1].update(id="m0"), "distinct"),
    (lambda d: d["envs"][0]["models"][0].update(id="../up"), "folder name"),
    (lambda d: d["envs"][0].pop("plan"), "envs[0].plan is required"),
    (lambda d: d.update(seeds="9-1"), "--seeds"),
    (lambda d: d.update(fooled_prob=1.5), "fooled_prob"),
])
def test_study_config_refusals_name_the_key(change, words):
    data = study_data("p.yaml", ["a", "b"])
    change(data)
    with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        R.study_from_dict(data)


def test_plan_arguments_keep_the_planner_equal():
    study = R.study_from_dict(study_data("p.yaml", ["a", "b"]))
    env = study.envs[0]
    env.overrides = {"run.max_steps": 5}
    env.models[1].overrides = {"reward.semantics.categories": ["1", "7"]}
    a = R.plan_argv(env, env.models[0], "0-1", R.model_dir(Path("o"), env, env.models[0]))
    b = R.plan_argv(env, env.models[1], "0-1", R.model_dir(Path("o"), env, env.models[1]))
    assert a[:4] == b[:4] == ["--config", "p.yaml", "--run.max_steps", "5"]
    assert a[a.index("--reward.semantics.scorer") + 1] == "a" and b[b.index("--reward.semantics.scorer") + 1] == "b"
    assert b[b.index("--reward.semantics.categories") + 1] == '["1", "7"]'
    assert a[-5:] == ["--seeds", "0-1", "--out", "o/shapegrid/m0", "--resume"]


# --- end to end on tiny settings ----------------------------------------------------------------------
def test_summary_json_holds_the_judge_verdict(tmp_path):
    from plan.cli import main as plan_main

    cfg = tiny_plan(tmp_path / "p.yaml")
    assert plan_main(["--config", str(cfg), "--out", str(tmp_path / "on")]) == 0
    summary = json.loads((tmp_path / "on" / "summary.json").read_text())
    core = make_core("shapegrid")
    verdict = summary["judge"]
    assert verdict == summary_verdict(core, np.array(summary["final_state"]), summary["top_class"])
    assert verdict["judge"] == "chamfer" and verdict["threshold"] == judge_for(core).threshold
    assert verdict["agreed"] == (verdict["recognized"] and verdict["category"] == summary["top_class"])
    # the post hoc judge reads the same verdict from the run directory
    assert judge_run(tmp_path / "on")["final"] == {"step": 2, **{k: verdict[k] for k in ("category", "score", "recognized")}}
    # run.judge false: no verdict; the switch is reporting only, so --resume does not compare it
    assert plan_main(["--config", str(cfg), "--out", str(tmp_path / "off"), "--run.judge", "false"]) == 0
    assert json.loads((tmp_path / "off" / "summary.json").read_text())["judge"] is None
    assert plan_main(["--config", str(cfg), "--out", str(tmp_path / "off"), "--resume"]) == 0
    with pytest.raises(ConfigError, match="run.judge"):
        plan_main(["--config", str(cfg), "--out", str(tmp_path / "bad"), "--run.judge", "maybe"])


def test_agreement_study_on_tiny_settings(tmp_path, tiny_flatnet_export, capsys):
    other = make_tiny_flatnet_export(tmp_path / "other.safetensors", seed=1)
    plan = tiny_plan(tmp_path / "plan.yaml")
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(study_data(plan, [tiny_flatnet_export, other], out=str(tmp_path / "out"))))
    doc_file = tmp_path / "doc.md"
    doc_file.write_text("# Recognizability\n\nkept\n")
    assert flatplay_main(["agreement", "--config", str(config), "--doc", str(doc_file)]) == 0
    out = capsys.readouterr().out
    assert "| model 0 | 2 |" in out and "model 1 - model 0 (paired by seed)" in out
    saved = json.loads((tmp_path / "out" / "shapegrid" / "agreement.json").read_text())
    assert [g["label"] for g in saved["groups"]] == ["model 0", "model 1"]
    for g, model_id in zip(saved["groups"], ["m0", "m1"]):
        assert g["n"] == 2 and [r["seed"] for r in g["runs"]] == [0, 1]
        assert g["n_agreed"] == sum(r["agreed"] for r in g["runs"])
        assert g["agreement"]["mean"] == pytest.approx(g["n_agreed"] / 2)
        for seed, r in enumerate(g["runs"]):
            run = tmp_path / "out" / "shapegrid" / model_id / f"seed_{seed}"
            summary = json.loads((run / "summary.json").read_text())
            # the table's row is the summary's judge verdict and the reward model's final class
            assert r["run"] == str(run) and r["top_class"] == summary["top_class"]
            assert r["top_prob"] == pytest.approx(summary["top_prob"])
            assert r["agreed"] == summary["judge"]["agreed"] and r["judge_category"] == summary["judge"]["category"]
            assert r["fooled"] == A.is_fooled(r["top_prob"], r["agreed"])
    assert saved["differences"][0]["seeds"] == [0, 1] and saved["steps"] == 2
    montage = tmp_path / "out" / "shapegrid" / "montage.png"
    assert montage.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = doc_file.read_text()
    assert text.startswith("# Recognizability\n\nkept\n") and "![" in text and "doc_shapegrid.png" in text
    assert (tmp_path / "doc_shapegrid.png").read_bytes() == montage.read_bytes()
    # a second call plays nothing (finished runs are left untouched) and writes the same table
    before = (tmp_path / "out" / "shapegrid" / "agreement.json").read_text()
    assert flatplay_main(["agreement", "--config", str(config), "--doc", str(doc_file)]) == 0
    assert "finished before" in capsys.readouterr().out
    assert (tmp_path / "out" / "shapegrid" / "agreement.json").read_text() == before
    assert doc_file.read_text() == text
    # missing runs are named, not played, with --no-play
    assert flatplay_main(["agreement", "--config", str(config), "--no-play", "--seeds", "0-2"]) == 2
    assert "seed_2" in capsys.readouterr().err


def test_compare_posthoc_reports_the_judge(tmp_path):
    from plan.cli import main as plan_main

    assert plan_main(["--config", str(tiny_plan(tmp_path / "p.yaml")), "--out", str(tmp_path / "run")]) == 0
    term = SemanticsReward(ConfidentScorer(8.0))
    model = RewardModel(term=term, label="confident", categories=list(term.categories))
    doc = run_compare([model], make_core("shapegrid"), samples=SampleSettings(n_random=8, n_true=4, n_rollouts=1,
                                                                               rollout_steps=2),
                      posthoc=[str(tmp_path / "run")], boot=Bootstrap(n=20))
    (entry,) = doc["posthoc"][0]["models"]
    final = judge_run(tmp_path / "run")["final"]
    assert entry["judge"]["category"] == final["category"] and entry["judge"]["score"] == pytest.approx(final["score"])
    assert entry["judge_agreed"] == (final["recognized"] and final["category"] == entry["top_class"][-1])
    md = Rep.report_markdown(doc, "t", {})
    assert "judge on the final state" in md and "FP entropy" in md  # the FP table is still there
    assert "of 1 models" in md


def test_seed_text():
    assert R.seed_text(list(range(10))) == "0-9" and R.seed_text([1, 4, 7]) == "1, 4, 7" and R.seed_text([0, 1]) == "0, 1"


def test_a_changed_scorer_file_is_refused(tmp_path):
    model_file = make_tiny_flatnet_export(tmp_path / "m.safetensors", seed=0)
    model = R.ModelRun(id="m", scorer=str(model_file))
    folder = tmp_path / "out"
    folder.mkdir()
    first = R.check_scorer_unchanged(folder, model)
    assert first["sha256"] == R.scorer_digest(str(model_file)) and len(first["sha256"]) == 64
    (folder / R.SCORER_FILE).write_text(json.dumps(first))
    assert R.check_scorer_unchanged(folder, model) == first
    make_tiny_flatnet_export(model_file, seed=1)  # retrained behind the same spec
    with pytest.raises(Exception, match="another scorer file"):
        R.check_scorer_unchanged(folder, model)
    assert R.scorer_digest("openclip:ViT-B-32:laion2b") is None
    assert R.scorer_digest("builtin:digits") is not None


def test_judge_writes_the_reward_model_s_false_positives(tmp_path, capsys):
    """`flatplay judge RUN --false-positives FILE.npz --min-prob P`: every judged state (every state by
    default) where the reward model's top prob is >= P and the judge does not recognize its class,
    once each, with where it came from; the file is what ClipRendersDataModule(negatives=...) reads."""
    from plan.cli import main as plan_main
    from flatplay.judges.run import false_positives

    assert plan_main(["--config", str(tiny_plan(tmp_path / "p.yaml", max_steps=4)), "--out", str(tmp_path / "run")]) == 0
    fp = tmp_path / "neg" / "fp.npz"
    assert flatplay_main(["judge", str(tmp_path / "run"), "--false-positives", str(fp), "--min-prob", "0"]) == 0
    out = capsys.readouterr().out
    full = judge_run(tmp_path / "run", every=1)
    trajectory = np.asarray(np.load(tmp_path / "run" / "trajectory.npz")["states"])
    wanted = [e for e in full["trajectory"] if e["agreed"] is False]
    with np.load(fp, allow_pickle=False) as data:
        assert str(data["env"]) == "shapegrid" and data["states"].shape[1] == trajectory.shape[1]
        distinct = {trajectory[e["step"]].tobytes() for e in wanted}
        assert len(data["states"]) == len(distinct) == len(data["step"]) and set(data["run"]) <= {0}
        for state, step, prob in zip(data["states"], data["step"], data["top_prob"]):
            assert np.array_equal(state, trajectory[step]) and prob >= 0.0
    assert f"wrote {fp}: {len(distinct)} false positives (top prob >= 0, not recognized) of 5 judged states" in out
    # a higher bar keeps only the surer states
    strict = false_positives([full], 0.9)
    assert all(p >= 0.9 for p in strict["top_prob"]) and len(strict["states"]) <= len(distinct)
    for bad, message in ((["--false-positives", str(tmp_path / "x.txt")], "expected a .npz file name"),
                         (["--false-positives", str(fp), "--min-prob", "1.5"], "--min-prob must lie in [0, 1]")):
        assert flatplay_main(["judge", str(tmp_path / "run"), *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err
