"""scripts/judge_template_counts.py: the judge calibrated with other MNIST template counts, nothing stored."""

import pytest

from helpers_scripts import SHARED_MNIST as MNIST
from helpers_scripts import load_script


def _script():
    return load_script("scripts/judge_template_counts.py")


@pytest.mark.parametrize("argv, message", [(["600"], "COUNT,K"), (["a,3"], "COUNT,K"), (["0,3"], ">= 1"),
                                           (["600,3", "--mnist", "/nonexistent"], "does not exist")])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert _script().main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("judge_template_counts.py: error: ") and message in err and "\n" not in err


def test_a_small_count_is_calibrated_and_the_shipped_judge_is_left_as_it_was():
    if not (MNIST / "t10k-images-idx3-ubyte.gz").is_file():
        pytest.skip("../shared/data/mnist is not here")
    import flatplay.judges.shapegrid as sg

    shipped = sg.MNIST_TEMPLATES
    entry = _script().measure(str(MNIST), 10, 1)
    assert entry["true_by_set"]["mnist"]["n"] == 1000 and 0 < entry["threshold"] < 1
    assert entry["random"]["recognized"] <= 0.01  # the cap holds whatever the templates
    assert entry["build_cpu_s"] > 0 and entry["match_ms"] > 0
    assert sg.MNIST_TEMPLATES == shipped and len(sg.mnist_judge_data()["template_labels"]) == 6000
