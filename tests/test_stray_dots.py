"""scripts/stray_dots.py: free play's stray cells, their history and the landscape a reward model
gives them (issue 21, part 4)."""

import numpy as np

from flatplay.envs import make_core
from helpers_clip import make_tiny_flatnet_export
from helpers_rundir import config_data
from helpers_scripts import load_script
from plan.config import from_dict
from plan.freeplay import build, run


def test_stray_objects_are_cells_with_no_other_within_three():
    core = make_core("shapegrid", n_pixels=6)
    cells = np.array([[5, 5], [8, 5], [5, 8], [20, 20], [24, 20], [0, 27]])
    state = core.state_from_cells(cells)
    # (5,5)-(8,5) and (5,8) are 3 apart (Chebyshev): neighbours; (20,20)-(24,20) are 4 apart: both stray
    assert np.flatnonzero(core.stray_objects(state)).tolist() == [3, 4, 5]
    assert np.flatnonzero(core.stray_objects(state, radius=4)).tolist() == [5]
    assert core.stray_cells(state) == 3 and core.stray_cells(state, radius=4) == 1  # what it counts


def test_report_gives_each_stray_its_history_and_a_landscape_over_every_free_cell(tmp_path, capsys):
    stray = load_script("scripts/stray_dots.py")
    model = make_tiny_flatnet_export(tmp_path / "m.safetensors")
    data = config_data(max_steps=25, seed=1)
    data["env"]["params"] = {}                                   # the default 28 x 28 grid, 20 pixels
    data["reward"] = {"semantics": {"weight": 1.0, "scorer": str(model)}}
    run(build(from_dict(data)), tmp_path / "r")
    records = stray.stray_report(str(tmp_path / "r"))
    with np.load(tmp_path / "r" / "trajectory.npz") as d:
        states, valid = d["states"], d["valid"]
    core = make_core("shapegrid")
    cells = core.cells(states)
    assert [r["object"] for r in records] == np.flatnonzero(core.stray_objects(states[-1])).tolist() and records
    for r in records:
        i = r["object"]
        turns = np.flatnonzero(states[:-1, -2] == i)              # round robin: steps i and i + 20
        assert r["turns"] == len(turns) == (2 if i < 5 else 1) and r["rejected"] == int((~valid[turns]).sum())
        assert r["at_start"] == bool((cells[-1, i] == cells[0, i]).all())
        assert r["free_cells"] == 28 * 28 - 19 == sum(n for _, _, n in r["bands"].values())
        assert all(0.0 <= m <= x <= 1.0 for m, x, _ in r["bands"].values())
        assert 0 <= r["judge_cells"] <= r["free_cells"]
    assert stray.main([str(tmp_path / "r")]) == 0
    assert capsys.readouterr().out.count("\n") == 2 + len(records)


def test_a_run_without_a_semantic_scorer_is_one_line_and_exit_2(tmp_path, capsys):
    from helpers_rundir import finished_run

    stray = load_script("scripts/stray_dots.py")
    data = config_data(max_steps=2)
    run_dir = finished_run(tmp_path / "r", max_steps=2)   # RaIR only
    assert data["reward"].get("semantics") is None
    assert stray.main([str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stray_dots.py: error: ") and "no semantic scorer" in err[0], err
