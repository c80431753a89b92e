"""The independent judges (issue 12, Section 1): Tangram silhouettes, ShapeGridWorld chamfer digits,
the calibration they ship with, post hoc judging of run directories and ``flatplay judge``."""

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from flatplay.cli import main as flatplay_main
from flatplay.envs import make_core
from flatplay.errors import ConfigError
from flatplay.figures import figure_names, figure_state
from flatplay.judges import judge, judge_for, summary_verdict
from flatplay.judges.base import Verdicts, youden_threshold
from flatplay.judges.calibrate import stored_entry
from flatplay.judges.tangram import SilhouetteJudge, mirror_state, move_piece, rigid_state
from plan.cli import main as plan_main
from helpers_scripts import SHARED_MNIST

ROOT = Path(__file__).resolve().parent.parent
TINY_PLANNER = {"horizon": 2, "n_trajectories": 8, "elites_size": 2, "n_inner_iterations": 1}


@pytest.fixture(scope="module")
def tangram():
    core = make_core("tangram")
    return core, judge_for(core)


@pytest.fixture(scope="module")
def shapegrid():
    core = make_core("shapegrid")
    return core, judge_for(core)


# --- Tangram ----------------------------------------------------------------------------------------
def test_library_figure_matches_itself_exactly(tangram):
    core, j = tangram
    states = np.stack([figure_state(n, core) for n in figure_names()])
    scores = j.scores(states)
    np.testing.assert_allclose(np.diag(scores), 1.0)  # same mask, same centroid: IoU exactly 1
    v = j.judge(states)
    assert v.category == figure_names() and v.recognized.all()


@pytest.mark.parametrize("angle, shift, mirror", [(0.23, (0.1, -0.05), False), (1.37, (-0.12, 0.08), True),
                                                  (0.0, (0.15, 0.15), True), (0.81, (0.0, -0.2), False)])
def test_figure_recognized_under_rotation_translation_mirror(tangram, angle, shift, mirror):
    core, j = tangram
    states = np.stack([rigid_state(figure_state(n, core), angle, shift, mirror) for n in figure_names()])
    v = j.judge(states)
    assert v.category == figure_names()
    assert v.recognized.all() and (v.score > 0.85).all()  # calibration measured >= 0.89 over 220 placements


def test_mirror_state_reflects_every_corner():
    core = make_core("tangram")
    for name in figure_names():
        state = figure_state(name, core)
        want = core.vertices(state) * np.array([-1.0, 1.0]) + np.array([0.8, 0.0])  # x -> 0.8 - x
        got = core.vertices(mirror_state(state, axis_x=0.4))
        for p in range(7):  # the same corners, possibly listed in another order
            np.testing.assert_allclose(np.sort(got[p], axis=0), np.sort(want[p], axis=0), atol=1e-12)


def test_judge_ignores_piece_identity_and_colour(tangram):
    core, j = tangram
    house = figure_state("house", core)
    swapped = house.copy()  # the two large triangles trade places: another piece, the same outline
    swapped[0:4], swapped[4:8] = house[4:8], house[0:4]
    grey = SilhouetteJudge(make_core("tangram", mode="grayscale", texture=True), j.threshold)
    np.testing.assert_allclose(j.scores(swapped[None]), j.scores(house[None]))
    np.testing.assert_allclose(grey.scores(house[None]), j.scores(house[None]))


def test_random_arrangements_and_broken_figures_are_not_recognized(tangram):
    core, j = tangram
    assert not j.judge(core.reset(np.random.default_rng(7), 60)).recognized.any()
    rng = np.random.default_rng(3)
    broken = np.stack([move_piece(figure_state(n, core), 0, rng) for n in figure_names()])  # a large triangle away
    assert not j.judge(broken).recognized.any()
    small = np.stack([move_piece(figure_state(n, core), 3, rng) for n in figure_names()])   # a small triangle away
    # a small triangle is 1/16 of the area, so IoU <= 15/17 = 0.88 (less: the centroid moves with it);
    # calibration: 94.5% of 220 placed figures stay recognized
    assert j.judge(small).recognized.mean() >= 0.8


def test_tangram_calibration_is_stored(tangram):
    _, j = tangram
    assert j.calibration["stored"] and stored_entry(j.key()) is not None
    assert j.calibration["random"]["recognized"] <= 0.01 and j.calibration["true"]["recognized"] >= 0.99


def test_silhouette_refuses_coarse_rotation_steps():
    from flatplay.errors import ConfigError

    with pytest.raises(ConfigError, match="angle_step"):
        SilhouetteJudge(make_core("tangram"), angle_step=20)


# --- ShapeGridWorld ---------------------------------------------------------------------------------
def test_shapegrid_held_out_digits_recognized_at_the_validated_rate(shapegrid):
    """Both handwriting styles, held out from the templates and registered to the grid: samples of
    scikit-learn's held-out digits and of the bundled held-out MNIST test images are recognized at
    the rates calibration validated on all of them (0.908 of 359, 0.824 of 1000)."""
    from flatplay.judges.shapegrid import mnist_judge_data, registered_states

    core, j = shapegrid
    assert j.calibration["stored"] and j.key()["templates"] == "digits+mnist"
    by_set = j.calibration["true_by_set"]
    states, labels = core.true_creations(np.random.default_rng(0), 120, "heldout")
    assert j.judge(states).recognizes(labels).mean() >= by_set["digits"]["recognized"] - 0.05  # sample: 0.917
    data = mnist_judge_data()
    pick = np.arange(0, 1000, 5)  # 200 of the 1000
    mnist = registered_states(core, data["validation_images"][pick], np.random.default_rng(0))
    hits = j.judge(mnist).recognizes([str(int(v)) for v in data["validation_labels"][pick]])
    assert hits.mean() >= by_set["mnist"]["recognized"] - 0.05  # sample: 0.820
    assert j.calibration["random"]["recognized"] <= 0.01


def test_batched_stroke_samples_are_farthest_points_of_each_stroke():
    from flatplay.judges.shapegrid import stroke_samples
    from flatplay.registration import farthest_points

    rng = np.random.default_rng(5)
    strokes = [rng.normal(size=(int(m), 2)) for m in rng.integers(3, 300, size=40)]
    got = stroke_samples(strokes, 32)
    for stroke, samples in zip(strokes, got):
        np.testing.assert_array_equal(samples, stroke[np.resize(farthest_points(stroke, 32), 32)])


def test_shapegrid_judge_shares_no_data_with_the_digits_models():
    """The judge's MNIST images are test-set (t10k) images: the templates and the validation images
    are disjoint parts of split_indices(10000, 0.2, 0); builtin:digits (and its unregularized twin)
    train on MNIST's training files only (t10k is their held-out set), so no reward model trains on
    the judge's data. Rebuilt from ../shared/data/mnist the bundled file is the same."""
    from flatplay.data.splits import split_indices
    from flatplay.judges.shapegrid import make_mnist_templates, mnist_judge_data
    from flatplay.scorers import load_scorer

    data = mnist_judge_data()
    part, held = split_indices(10000, 0.2, 0)
    assert set(data["template_index"]) <= set(part) and set(data["validation_index"]) <= set(held)
    assert np.bincount(data["template_labels"], minlength=10).tolist() == [600] * 10
    # both writer populations of t10k (its first 5,000 images are NIST SD-3, the last 5,000 SD-1) are
    # in the templates and in the validation images, about half each (drawn at random, not by index)
    for key in ("template_index", "validation_index"):
        assert 0.4 < np.mean(data[key] >= 5000) < 0.6, key
    for config in ("digits_builtin.yaml", "digits_unregularized.yaml"):
        init = yaml.safe_load((ROOT / "configs" / "train" / config).read_text())["data"]["init_args"]
        assert init["source"].startswith("mnist:"), config
    meta = load_scorer("builtin:digits").meta
    assert meta["train_config"]["data"]["source"].startswith("mnist:")  # the shipped model's own record
    if (SHARED_MNIST / "t10k-images-idx3-ubyte.gz").is_file():
        from flatplay.data.mnist import load_mnist

        images, labels = load_mnist(SHARED_MNIST, "test")
        np.testing.assert_array_equal(images[data["template_index"]], data["template_images"])
        np.testing.assert_array_equal(labels[data["validation_index"]], data["validation_labels"])
        with tempfile.TemporaryDirectory() as tmp:
            rebuilt = make_mnist_templates(str(SHARED_MNIST), Path(tmp) / "templates.npz")
        for key, value in rebuilt.items():
            np.testing.assert_array_equal(value, data[key], err_msg=key)


def test_shapegrid_random_arrangements_are_not_recognized(shapegrid):
    core, j = shapegrid
    v = j.judge(core.reset(np.random.default_rng(11), 400))
    # calibrated to recognize at most 1 % of 1000 resets (seed 0); a new sample varies by binomial noise
    # (5 of these 400), so the bound is 2.5 %: a judge that passes random dots more often fails it
    assert v.recognized.mean() <= 0.025
    assert set(v.category) <= set(j.categories)


def test_shapegrid_judge_ignores_object_order_and_grey_values(shapegrid):
    core, j = shapegrid
    states, _ = core.true_creations(np.random.default_rng(1), 4, "heldout")
    n = core.n_objects
    cells = core.cells(states)[:, ::-1]  # the same cells, objects listed the other way round
    np.testing.assert_allclose(j.scores(core.state_from_cells(cells)), j.scores(states), rtol=1e-6)
    grey = make_core("shapegrid", color=True)
    coloured = grey.state_from_cells(core.cells(states), values=np.full((4, n), 0.3))
    np.testing.assert_allclose(judge_for(grey).scores(coloured), j.scores(states), rtol=1e-6)


# --- the shared pieces ------------------------------------------------------------------------------
def test_youden_threshold_by_hand():
    # TPR (correct and >= t) 2/3 for t in (0.5, 0.8], FPR 0 above 0.5: optimum (0.5, 0.8] -> midpoint 0.65
    t, j = youden_threshold(np.array([0.9, 0.8, 0.7]), np.array([True, True, False]), np.array([0.1, 0.5]))
    assert t == pytest.approx(0.65) and j == pytest.approx(2 / 3)


def test_youden_threshold_under_a_cap_on_random_arrangements():
    true, correct = np.array([0.9, 0.6, 0.55]), np.array([True, True, True])
    rand = np.array([0.1, 0.2, 0.3, 0.58])  # plain Youden: t in (0.3, 0.55], J = 1 - 1/4
    t, j = youden_threshold(true, correct, rand)
    assert 0.3 < t <= 0.55 and j == pytest.approx(0.75)
    t, j = youden_threshold(true, correct, rand, max_random=0.0)  # no random one may pass: t in (0.58, 0.6]
    assert 0.58 < t <= 0.6 and j == pytest.approx(2 / 3)


def test_verdicts_recognize_only_their_best_category():
    v = Verdicts(["3", "3", "7"], np.array([0.9, 0.2, 0.8]), np.array([True, False, True]))
    assert v.recognizes(["3", "3", "1"]).tolist() == [True, False, False]
    assert v.recognizes([None, "3", "7"]).tolist() == [False, False, True]


def test_summary_verdict_and_judge_function(tangram):
    core, j = tangram
    house = figure_state("house", core)
    out = summary_verdict(core, house, "house")
    assert out["category"] == "house" and out["recognized"] and out["agreed"] is True
    assert out["score"] == pytest.approx(1.0) and out["threshold"] == j.threshold
    assert summary_verdict(core, house, "horse")["agreed"] is False  # not a figure the judge knows
    assert summary_verdict(core, house)["agreed"] is None
    assert judge(core, house[None]).category == ["house"]


# --- run directories and the CLI ----------------------------------------------------------------------
def _plan(tmp_path, name, cfg):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / name
    assert plan_main(["--config", str(path), "--out", str(out)]) == 0
    return out


def test_cli_judges_a_real_run(tmp_path, tiny_flatnet_export, capsys):
    run = _plan(tmp_path, "digits", {"env": {"name": "shapegrid", "params": {}},
                                      "reward": {"semantics": {"weight": 1.0, "scorer": str(tiny_flatnet_export)}},
                                      "planner": TINY_PLANNER, "run": {"max_steps": 2, "seed": 0}})
    capsys.readouterr()
    assert flatplay_main(["judge", str(run), "--json", "--every", "1", "--out", str(tmp_path / "j")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report == json.loads((tmp_path / "j" / "judge.json").read_text())
    (result,) = report["runs"]
    summary = json.loads((run / "summary.json").read_text())
    final = result["final"]
    assert result["top_class"] == summary["top_class"] and result["steps"] == 2 and final["step"] == 2
    assert final["category"] in [str(d) for d in range(10)]
    assert result["agreed"] == (final["recognized"] and final["category"] == summary["top_class"])
    assert [t["step"] for t in result["trajectory"]] == [0, 1, 2]
    assert result["trajectory"][-1]["category"] == final["category"]
    assert report["agreed"] == int(result["agreed"]) and report["with_top_class"] == 1
    # the line form names the verdict and the agreement
    assert flatplay_main(["judge", str(run)]) == 0
    text = capsys.readouterr().out
    assert ("not agreed" in text) != bool(result["agreed"]) and "agreed: " in text


def test_cli_tangram_run_without_top_class(tmp_path, capsys):
    run = _plan(tmp_path, "house", {"env": {"name": "tangram", "params": {"initial_figure": "house"}},
                                     "reward": {"closeness": {"weight": 1.0, "target": "house"}},
                                     "planner": TINY_PLANNER, "run": {"max_steps": 1, "seed": 0}})
    capsys.readouterr()
    assert flatplay_main(["judge", str(run), "--json"]) == 0
    (result,) = json.loads(capsys.readouterr().out)["runs"]
    assert result["judge"] == "silhouette" and result["top_class"] is None and result["agreed"] is None
    assert 0.0 <= result["final"]["score"] <= 1.0


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert flatplay_main(["judge", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing" in err
    assert flatplay_main(["judge", str(tmp_path)]) == 2  # a folder that is not a run directory
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "run directory" in err
    assert flatplay_main(["judge", str(tmp_path), "--every", "0"]) == 2
    assert "--every" in capsys.readouterr().err


def test_bundled_digits_are_scikit_learns_load_digits():
    """The judge's templates (and training) read scikit-learn's digits file without importing it:
    the same images and labels as load_digits."""
    from sklearn.datasets import load_digits

    from flatplay.data.digits import load_bundled_digits

    images, labels = load_bundled_digits()
    bunch = load_digits()
    assert images.dtype == np.uint8 and images.shape == (1797, 8, 8) and labels.dtype == np.int64
    np.testing.assert_array_equal(images, np.round(bunch.images * (255.0 / 16.0)).astype(np.uint8))
    np.testing.assert_array_equal(labels, bunch.target)


def test_a_calibration_file_named_by_the_variable_is_consulted_first(tmp_path, monkeypatch):
    """FLATPLAY_CALIBRATION: a configuration nobody shipped (three pieces) takes its threshold from the
    file instead of calibrating in memory; the shipped entries still come from the shipped file; a
    missing or broken file is one ConfigError line."""
    import flatplay.judges as J
    from flatplay.judges.calibrate import CALIBRATION_ENV, calibrate

    core = make_core("tangram", pieces=[0, 1, 2])
    judge = J.judge_class("tangram")(core)
    entry = {**calibrate(judge, n_random=50, checks=False), "threshold": 0.4321}
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({"entries": [entry]}))
    monkeypatch.setenv(CALIBRATION_ENV, str(path))
    J._cached.cache_clear()
    try:
        found = J.judge_for(core)
        assert found.calibration["stored"] and found.threshold == 0.4321
        shipped = J.judge_for(make_core("tangram"))
        assert shipped.calibration["stored"] and stored_entry(shipped.key()) is not None
        for bad in (tmp_path / "missing.json", tmp_path / "broken.json"):
            (tmp_path / "broken.json").write_text("{not json")
            monkeypatch.setenv(CALIBRATION_ENV, str(bad))
            J._cached.cache_clear()
            with pytest.raises(ConfigError, match="calibration file") as e:
                J.judge_for(core)
            assert len(str(e.value).splitlines()) == 1
    finally:
        monkeypatch.delenv(CALIBRATION_ENV)
        J._cached.cache_clear()


def test_calibrate_only_one_env_keeps_the_other_stored_entry(tmp_path, capsys):
    """``calibrate --only tangram --out NEW``: the ShapeGridWorld entry comes from the stored
    calibration (NEW has none yet), not from a fresh calibration of its 7,438 templates."""
    from flatplay.judges.calibrate import load_entries, main as calibrate_main

    out = tmp_path / "cal.json"
    assert calibrate_main(["--only", "tangram", "--out", str(out), "--n-random", "50"]) == 0
    entries = {e["key"]["env"]: e for e in load_entries(out)}
    shipped = stored_entry(judge_for(make_core("shapegrid")).key())
    assert entries["shapegrid"] == shipped
    assert entries["tangram"]["key"] == judge_for(make_core("tangram")).key() and entries["tangram"]["random"]["n"] == 50
    assert "shapegrid" not in capsys.readouterr().out  # only the Tangram judge was calibrated
