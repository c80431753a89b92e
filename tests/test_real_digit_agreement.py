"""scripts/real_digit_agreement.py: the judge and a reward model on real held-out handwriting (issue
21, part 4's yardstick)."""

import numpy as np
import pytest

from flatplay.judges.base import Verdicts
from helpers_scripts import SHARED_MNIST as MNIST
from helpers_scripts import load_script


def _script():
    return load_script("scripts/real_digit_agreement.py")


def test_rates_by_hand():
    rates = _script().agreement_rates
    cats = ["0", "1", "2"]
    probs = np.array([[0.95, 0.03, 0.02],   # top 0 (0.95): judge recognizes 0 -> agreed
                      [0.05, 0.92, 0.03],   # top 1 (0.92): judge says 2 -> fooled
                      [0.2, 0.2, 0.6],      # top 2 (0.6): judge recognizes 2 -> agreed
                      [0.4, 0.3, 0.3]])     # top 0 (0.4): judge recognizes nothing
    verdicts = Verdicts(["0", "2", "2", "1"], np.array([0.9, 0.7, 0.8, 0.1]), np.array([True, True, True, False]))
    r = rates(probs, cats, np.array(["0", "1", "2", "1"]), verdicts)
    assert r["n"] == 4 and r["accuracy"] == 0.75 and r["judge_right"] == 0.5  # labels 0 and 2 recognized
    by = {row["min_top_prob"]: row for row in r["by_top_prob"]}
    assert (by[0.0]["share"], by[0.0]["agreed"], by[0.0]["fooled"]) == (1.0, 0.5, 0.25)
    assert (by[0.5]["n"], by[0.5]["agreed"], by[0.5]["fooled"]) == (3, pytest.approx(2 / 3), pytest.approx(1 / 3))
    assert (by[0.9]["n"], by[0.9]["agreed"], by[0.9]["fooled"]) == (2, 0.5, 0.5)


def test_a_model_that_knows_the_labels_agrees_exactly_where_the_judge_is_right():
    """One-hot probabilities on the labels: agreed == judge_right, fooled == 1 - agreed (top prob 1)."""
    from flatplay.envs import make_core
    from flatplay.judges import judge_for
    from flatplay.judges.shapegrid import mnist_judge_data, registered_states

    core = make_core("shapegrid")
    data = mnist_judge_data()
    images, labels = data["validation_images"][:60], data["validation_labels"][:60].astype(int)
    verdicts = judge_for(core).judge(registered_states(core, images, np.random.default_rng(0)))
    r = _script().agreement_rates(np.eye(10)[labels], [str(c) for c in range(10)], np.array([str(v) for v in labels]),
                                  verdicts)
    row = r["by_top_prob"][-1]
    assert r["accuracy"] == 1.0 and row["share"] == 1.0
    assert row["agreed"] == pytest.approx(r["judge_right"]) and row["fooled"] == pytest.approx(1 - r["judge_right"])
    assert 0.5 < r["judge_right"] < 1.0


def test_the_test_digits_used_are_those_the_judge_never_saw():
    if not (MNIST / "t10k-images-idx3-ubyte.gz").is_file():
        pytest.skip("../shared/data/mnist is not here")
    from flatplay.judges.shapegrid import mnist_judge_data

    _, labels, index = _script().unused_test_digits(str(MNIST))
    data = mnist_judge_data()
    assert len(index) == 3000 == len(labels)
    assert not set(index) & (set(data["template_index"]) | set(data["validation_index"]))


def test_a_missing_folder_is_one_line_and_exit_2(tmp_path, capsys):
    assert _script().main(["--mnist", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("real_digit_agreement.py: error: ") and "\n" not in err


@pytest.mark.parametrize("argv, message", [(["nope:x"], "cannot read spec"),
                                           (["builtin:tangram"], "are not the digits"),
                                           (["--fooled-prob", "2"], "--fooled-prob must lie in [0, 1]")])
def test_bad_models_fail_in_one_line_before_any_work(argv, message, capsys):
    assert _script().main(argv + ["--n", "5"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("real_digit_agreement.py: error: ") and message in err
    assert err.count("\n") == 1
