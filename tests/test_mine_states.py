"""Hard negatives mined from free play without a judge (scripts/mine_states.py) and the digits
DataModule's ``negatives`` (issue 21, part 4)."""

import numpy as np
import pytest
import torch

from flatplay.errors import ConfigError
from helpers_rundir import finished_run
from helpers_scripts import load_script


def _script():
    return load_script("scripts/mine_states.py")


def test_mined_states_are_the_trajectory_rows_from_start_every_k_and_the_last(tmp_path, capsys):
    mine = _script()
    a = finished_run(tmp_path / "a", max_steps=12)
    b = finished_run(tmp_path / "b", max_steps=12, seed=4)
    out = tmp_path / "mined.npz"
    assert mine.main([str(a), str(b), "--start", "4", "--every", "3", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with np.load(out) as d:
        mined = {k: d[k] for k in d.files}
    assert str(mined["env"]) == "shapegrid"
    assert mined["steps"].tolist() == [4, 7, 10, 12] * 2  # 4, 7, 10 and the last state (12)
    for k, run in enumerate((a, b)):
        with np.load(run / "trajectory.npz") as d:
            states = d["states"]
        np.testing.assert_array_equal(mined["states"][4 * k:4 * k + 4], states[[4, 7, 10, 12]])
        assert set(mined["runs"][4 * k:4 * k + 4]) == {str(run)}
    # start beyond the run: the last state only
    assert mine.main([str(a), "--start", "50", "--out", str(tmp_path / "late.npz")]) == 0
    with np.load(tmp_path / "late.npz") as d:
        assert d["steps"].tolist() == [12]


@pytest.mark.parametrize("argv, message", [
    (["{missing}", "--out", "{out}"], "is not a run directory"),
    (["{run}", "--every", "0", "--out", "{out}"], "--every >= 1"),
    (["{run}", "--out", "{tmp}/x.txt"], ".npz"),
    (["{run}"], "--out"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    mine = _script()
    run = finished_run(tmp_path / "r", max_steps=3)
    fill = dict(missing=str(tmp_path / "nope"), run=str(run), out=str(tmp_path / "m.npz"), tmp=str(tmp_path))
    assert mine.main([a.format(**fill) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mine_states.py: error: ") and message in err[0], err
    assert not (tmp_path / "m.npz").exists()


def test_digits_negatives_are_drawn_once_each_with_a_uniform_target(tmp_path):
    from helpers_data import write_tiny_mnist
    from flatplay.data.arrangements import render_in_chunks
    from train import DigitsGridDataModule

    write_tiny_mnist(tmp_path, n=40)
    plain = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, val_random=4)
    states = plain.core.reset(np.random.default_rng(5), 7)
    np.savez(tmp_path / "neg.npz", states=states, env=np.array("shapegrid"))
    mined = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, val_random=4,
                                 negatives=[str(tmp_path / "neg.npz")])
    plain.setup("fit")
    mined.setup("fit")
    x0, t0, l0 = plain._tensors["train"]
    x1, t1, l1 = mined._tensors["train"]
    assert len(x1) == len(x0) + 7 and int((~l1).sum()) == int((~l0).sum()) + 7 and (t1[~l1] == -1).all()
    want = torch.cat([mined.to_input(im) for im in render_in_chunks(mined.core, states)])
    torch.testing.assert_close(x1[len(x0):], want, rtol=0, atol=0)  # the seven states, drawn once each
    assert mined.hparams.negatives == [str(tmp_path / "neg.npz")]
    # with scrambled digits the targets are rows: the negatives' rows are uniform
    soft = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, val_random=4, scrambled_size=5,
                                negatives=[str(tmp_path / "neg.npz")])
    soft.setup("fit")
    _, target, labelled = soft._tensors["train"]
    assert target.shape == (32 + 6 + 7 + 5, soft.num_classes)
    torch.testing.assert_close(target[38:45], torch.full((7, soft.num_classes), 0.1))


def test_digits_negatives_labelled_by_a_teacher_get_its_belief(tmp_path):
    """negatives_target = a reward-model spec: each negative's soft target is that model's softmax
    belief on the state (here an ensemble of the shipped model with itself, whose mean belief is the
    model's own), the rows sum to 1 and the rows are trained without the entropy term."""
    from helpers_data import write_tiny_mnist
    from flatplay.scorers import load_scorer
    from train import DigitsGridDataModule

    write_tiny_mnist(tmp_path, n=40)
    states = make_core_states(5, 7)
    np.savez(tmp_path / "neg.npz", states=states, env=np.array("shapegrid"))
    dm = DigitsGridDataModule(source=f"mnist:{tmp_path}", random_size=6, val_random=4,
                              negatives=[str(tmp_path / "neg.npz")],
                              negatives_target="ensemble:builtin:digits,builtin:digits")
    dm.setup("fit")
    x, target, labelled = dm._tensors["train"]
    assert target.shape == (32 + 6 + 7, dm.num_classes) and int((~labelled).sum()) == 6 + 7
    scorer = load_scorer("builtin:digits")
    z = torch.as_tensor(scorer.state_logits(dm.core)(states), dtype=torch.float64)
    torch.testing.assert_close(target[38:], torch.softmax(z, -1).float(), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(target.sum(-1), torch.ones(len(target)))
    torch.testing.assert_close(target[32:38], torch.full((6, dm.num_classes), 0.1))  # random: uniform


@pytest.mark.parametrize("options, message", [
    ({"negatives_target": "builtin:digits"}, "give data.negatives too"),
    ({"negatives_target": "builtin:nope", "negatives": ["N"]}, "negatives_target: "),
    ({"negatives_target": "builtin:tangram", "negatives": ["N"]}, "has categories"),
    ({"negatives_target": "", "negatives": ["N"]}, "negatives_target must be"),
])
def test_bad_negatives_targets_are_one_line(tmp_path, options, message):
    from train import DigitsGridDataModule

    np.savez(tmp_path / "neg.npz", states=make_core_states(1, 2), env=np.array("shapegrid"))
    options = {k: ([str(tmp_path / "neg.npz")] if k == "negatives" else v) for k, v in options.items()}
    with pytest.raises(ConfigError, match=message):
        DigitsGridDataModule(**options)


def make_core_states(seed, n):
    from flatplay.envs import make_core

    return make_core("shapegrid").reset(np.random.default_rng(seed), n)


def test_digits_negatives_of_another_env_are_one_line(tmp_path):
    from train import DigitsGridDataModule

    np.savez(tmp_path / "neg.npz", states=np.zeros((3, 30)), env=np.array("tangram"))
    with pytest.raises(ConfigError, match="holds tangram states, not shapegrid"):
        DigitsGridDataModule(negatives=[str(tmp_path / "neg.npz")])


def test_a_checkpoint_records_negatives_only_when_given():
    """LATER_DEFAULTS: an argument added after builtin:digits was shipped (negatives) is left out of
    the train config while it holds its default, so models trained without it keep their bytes."""
    import inspect

    from train import DigitsGridDataModule, FlatnetModule
    from train.flatnet_module import LATER_DEFAULTS, _without_later_defaults

    for part, cls in (("model", FlatnetModule), ("data", DigitsGridDataModule)):  # the real defaults
        params = inspect.signature(cls.__init__).parameters
        assert {k: params[k].default for k in LATER_DEFAULTS[part]} == LATER_DEFAULTS[part]
    plain = {"model": {"kappa": 0.4, "members": 1}, "data": {"random_size": 3, "negatives": None}, "trainer": {}}
    assert _without_later_defaults(plain) == {"model": {"kappa": 0.4}, "data": {"random_size": 3}, "trainer": {}}
    mined = {"model": {"members": 3}, "data": {"negatives": ["a.npz"]}}
    assert _without_later_defaults(mined) == {"model": {"members": 3}, "data": {"negatives": ["a.npz"]}}
