"""ShapeGridWorld core (Section 2.6.1, Tables A.1/A.2): dynamics invariants, reset, render, errors."""

import numpy as np
import pytest

from flatplay.envs import make_core
from flatplay.envs.actions import to_steps
from flatplay.envs.shapegrid import ShapeGridCore, ShapeGridParams
from flatplay.errors import ConfigError


def act(k, step):
    """The action in [-1, 1] whose bin (flatplay.envs.actions.to_steps) is the integer k."""
    return (k + step + 0.5) * 2.0 / (2 * step + 1) - 1.0


def state(core, cells, current=0, t=0):
    s = core.state_from_cells(np.asarray(cells))
    s[-2:] = current, t
    return s


def assert_legal(core, states):
    cells = core.cells(states).reshape(-1, core.n, 2)
    p = core.params
    assert (cells >= 0).all() and (cells[..., 0] < p.width).all() and (cells[..., 1] < p.height).all()
    ids = np.sort(cells[..., 1] * p.width + cells[..., 0], axis=1)
    assert (np.diff(ids, axis=1) > 0).all(), "two objects share a cell"


def test_rejected_moves_leave_state_unchanged():
    core = ShapeGridCore(width=5, height=4, n_pixels=3, step_x=2, step_y=2)
    s = state(core, [[0, 0], [1, 0], [4, 3]])
    cases = [  # (dx, dy) for object 0 -> valid
        ((-1, 0), False),  # off the left edge
        ((0, -2), False),  # off the top
        ((1, 0), False),   # onto object 1
        ((2, 0), True),    # jumps over object 1 to the free cell (2, 0)
        ((0, 0), True),    # staying put is allowed
        ((2, 2), True),
    ]
    for (dx, dy), expect in cases:
        nxt, valid = core.step(s, np.array([act(dx, 2), act(dy, 2)]))
        assert bool(valid) == expect
        moved = core.cells(nxt)
        want = np.array([[0, 0], [1, 0], [4, 3]])
        if expect:
            want[0] += (dx, dy)
        np.testing.assert_array_equal(moved, want)
        assert nxt[-2:].tolist() == [1, 0]  # bookkeeping advances either way (persistency 1)

    # object 2 at the corner cannot move right or down
    s2 = state(core, [[0, 0], [1, 0], [4, 3]], current=2)
    nxt, valid = core.step(s2, np.array([act(1, 2), act(1, 2)]))
    assert not valid and np.array_equal(nxt[:6], s2[:6])


@pytest.mark.parametrize("params", [
    dict(persistency=1),
    dict(persistency=3, step_x=2, step_y=3),
    dict(persistency=0),
    dict(persistency=2, selection="agent"),
    dict(persistency=0, width=6, height=6, n_pixels=30, step_x=1, step_y=1),  # crowded all-at-once
])
def test_objects_never_share_a_cell_or_leave_the_grid(params):
    core = ShapeGridCore(**{"width": 10, "height": 8, "n_pixels": 12, **params})
    rng = np.random.default_rng(1)
    start = core.reset(rng, 1)[0]
    actions = rng.uniform(-1, 1, size=(16, 200, core.action_dim))  # 3200 random actions
    states, valid = core.rollout(start, actions)
    assert_legal(core, states)
    prev = np.concatenate([np.broadcast_to(start, (16, 1, core.state_dim)), states[:, :-1]], axis=1)
    moved = (core.cells(states) != core.cells(prev)).any(-1)  # [P, H, n]
    changed = moved.sum(-1)
    if core.params.persistency == 0:
        p = core.params
        requested = (to_steps(actions[..., 0::2], p.step_x) != 0) | (to_steps(actions[..., 1::2], p.step_y) != 0)
        assert not (moved & ~requested).any()                      # nothing moves unasked
        assert (moved == requested)[valid].all()                   # valid: every requested move applied
        assert ((moved != requested).any(-1))[~valid].all()        # invalid: some move was rejected
    else:
        assert (changed[~valid] == 0).all()  # a rejected move changes nothing
        assert (changed <= 1).all()          # one object at a time
    assert moved.any() and (~valid).any()  # things happen, and some moves are rejected


def test_persistency_cycles_objects_round_robin():
    core = ShapeGridCore(width=6, height=6, n_pixels=4, persistency=3)
    s = core.state_from_cells(np.array([[0, 0], [2, 0], [4, 0], [0, 2]]))
    zero = np.zeros(2)
    seen = []
    for _ in range(14):
        seen.append(tuple(int(v) for v in s[-2:]))
        s, _ = core.step(s, zero)
    assert seen == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2),
                    (3, 0), (3, 1), (3, 2), (0, 0), (0, 1)]


def test_limited_control_cycles_and_moves_only_marked_objects():
    cells = ((0, 0), (5, 5), (1, 1), (2, 0))
    core = ShapeGridCore(width=6, height=6, n_pixels=4, persistency=1, initial_cells=cells,
                         control_boundaries=(0, 0, 2, 2), control="limited", max_reset_dist=0)
    np.testing.assert_array_equal(core.controllable, [True, False, True, True])
    s = core.reset(np.random.default_rng(0), 1)[0]
    np.testing.assert_array_equal(core.cells(s), cells)  # max_reset_dist 0: the original arrangement
    focus = []
    for _ in range(5):
        focus.append(int(s[-2]))
        s, _ = core.step(s, np.zeros(2))
    assert focus == [0, 2, 3, 0, 2]
    # all-at-once: the unmarked object ignores its action
    core0 = ShapeGridCore(core.params, persistency=0)
    s0 = core0.state_from_cells(np.array(cells))
    nxt, valid = core0.step(s0, np.full(8, act(-1, 7)))
    assert core0.cells(nxt)[1].tolist() == [5, 5]


def test_all_at_once_conflict_rule():
    core = ShapeGridCore(width=4, height=1, n_pixels=3, persistency=0, step_x=1, step_y=1)
    s = core.state_from_cells(np.array([[0, 0], [1, 0], [3, 0]]))

    def move(dxs):
        a = np.zeros(6)
        a[0::2] = [act(d, 1) for d in dxs]
        nxt, valid = core.step(s, a)
        return core.cells(nxt)[:, 0].tolist(), bool(valid)

    assert move([1, 1, 0]) == ([1, 2, 3], True)     # follow into a vacated cell
    assert move([1, 0, 0]) == ([0, 1, 3], False)    # onto a standing object: rejected
    assert move([1, -1, 0]) == ([1, 0, 3], True)    # swap
    assert move([0, 1, -1]) == ([0, 1, 3], False)   # two objects claim cell 2: both rejected
    assert move([1, 1, 1]) == ([1, 2, 3], False)    # object 2 would leave the grid and stays
    s = core.state_from_cells(np.array([[1, 0], [2, 0], [3, 0]]))
    assert move([1, 1, 1]) == ([1, 2, 3], False)    # ... and the chain behind it backs off
    assert move([-1, -1, -1]) == ([0, 1, 2], True)
    assert move([0, 0, 0]) == ([1, 2, 3], True)


def test_seeded_resets_repeat_and_perturbation_respects_max_reset_dist():
    core = ShapeGridCore()
    a = core.reset(np.random.default_rng(7), 50)
    b = core.reset(np.random.default_rng(7), 50)
    c = core.reset(np.random.default_rng(8), 50)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert_legal(core, a)
    assert (a[:, -2:] == 0).all()

    base = np.array([[x, 10] for x in range(5, 25)])
    core = ShapeGridCore(initial_cells=tuple(map(tuple, base)), control_boundaries=(0, 0, 14, 27),
                         max_reset_dist=2)
    s = core.reset(np.random.default_rng(3), 200)
    assert_legal(core, s)
    moved = np.abs(core.cells(s) - base).max(-1)  # Chebyshev distance from the original cell
    marked = base[:, 0] <= 14
    assert (moved[:, marked] <= 2).all() and moved[:, marked].max() == 2
    assert (moved[:, ~marked] == 0).all()          # only marked objects are reset


def test_state_from_cells_and_key():
    core = ShapeGridCore(width=5, height=5, n_pixels=3)
    with pytest.raises(ConfigError, match="rng"):
        core.state_from_cells(np.array([[0, 0]]))
    s = core.state_from_cells(np.array([[0, 0]]), rng=np.random.default_rng(0))
    assert core.cells(s)[0].tolist() == [0, 0]
    assert_legal(core, s[None])
    p = core.state_from_cells(np.array([[0, 0], [1, 2], [3, 4]]))
    q = core.state_from_cells(np.array([[3, 4], [0, 0], [1, 2]]))  # same picture, other order
    r = core.state_from_cells(np.array([[3, 4], [0, 0], [1, 3]]))
    q[-2:] = 2, 0  # focus does not change the picture
    keys = core.key(np.stack([p, q, r]))
    assert keys[0] == keys[1] and keys[0] != keys[2]
    assert len({k.tobytes() for k in keys}) == 2
    np.testing.assert_array_equal(core.entities(p), [[0, 0], [1, 2], [3, 4]])


def test_render_shape_dtype_and_colours():
    core = ShapeGridCore(width=6, height=5, n_pixels=2, size=8)
    s = core.state_from_cells(np.array([[3, 2], [0, 0]]))
    img = core.render(s)
    assert img.shape == (40, 48, 3) and img.dtype == np.uint8
    assert (img[..., 0] == img[..., 1]).all() and (img[..., 1] == img[..., 2]).all()
    dark = img[..., 0] == 0
    assert dark.sum() == 2 * 52  # a circle of radius 4 through pixel centres covers 52 of 64 px
    assert dark[16:24, 24:32].sum() == 52 and dark[20, 28] and not dark[16, 24]  # cell (x=3, y=2)
    assert set(np.unique(img).tolist()) == {0, 255}

    white = ShapeGridCore(core.params, invert=False, shape="square").render(s)
    assert (white[..., 0] == 255).sum() == 2 * 64 and white[0, 0, 0] == 255 and white[39, 47, 0] == 0

    grey = ShapeGridCore(core.params, color=True)
    gs = grey.state_from_cells(np.array([[3, 2], [0, 0]]), values=np.array([0.5, 1.0]))
    gi = grey.render(gs)
    assert gi[20, 28, 0] == 255 - 128 and gi[4, 4, 0] == 0 and gi[39, 47, 0] == 255
    assert ShapeGridCore(grey.params, invert=False).render(gs)[20, 28, 0] == 128

    batch = core.render(np.stack([[s, s], [s, s]]))  # leading batch dims
    assert batch.shape == (2, 2, 40, 48, 3) and (batch == img).all()
    assert ShapeGridCore(size=7).image_shape == (196, 196, 3)
    assert ShapeGridCore().render(ShapeGridCore().reset(np.random.default_rng(0), 1)).shape == (1, 224, 224, 3)


def test_render_cells_skips_absent_cells():
    core = ShapeGridCore(width=4, height=4, n_pixels=1, size=2, invert=False, shape="square")
    img = core.render_cells(np.array([[[1, 1], [-1, -1]]]))[0, ..., 0]
    assert img.sum() == 4 * 255 and (img[2:4, 2:4] == 255).all()


def test_sizes_and_bounds():
    assert ShapeGridCore().state_dim == 42 and ShapeGridCore().action_dim == 2
    assert ShapeGridCore(persistency=0).action_dim == 40
    assert ShapeGridCore(selection="agent").action_dim == 3
    assert ShapeGridCore(color=True).state_dim == 62
    low, high = ShapeGridCore(persistency=3).state_bounds()
    assert high[:2].tolist() == [27, 27] and high[-2:].tolist() == [19, 2] and (low == 0).all()
    assert ShapeGridCore(persistency=1).state_bounds()[1][-1] == 1  # t is always 0: [0, 1]
    assert make_core("shapegrid", n_pixels=5).n == 5


@pytest.mark.parametrize("kwargs, name", [
    (dict(width=-1), "width"),
    (dict(height=0), "height"),
    (dict(size=-8), "size"),
    (dict(n_pixels=900), "n_pixels"),
    (dict(n_pixels=2.5), "n_pixels"),
    (dict(shape="triangle"), "shape"),
    (dict(control="some"), "control"),
    (dict(persistency=-1), "persistency"),
    (dict(step_x=0), "step_x"),
    (dict(color="yes"), "color"),
    (dict(max_reset_dist=-2), "max_reset_dist"),
    (dict(selection="agent", persistency=0), "selection"),
    (dict(control_boundaries=(0, 0, 5, 5)), "control_boundaries"),
    (dict(n_pixels=2, initial_cells=((0, 0), (0, 0))), "initial_cells"),
    (dict(n_pixels=2, initial_cells=((0, 0), (28, 0))), "initial_cells"),
    (dict(n_pixels=1, initial_cells=((0, 0),), control_boundaries=(0, 0, 30, 3)), "control_boundaries"),
    (dict(n_pixels=1, initial_cells=((9, 9),), control_boundaries=(0, 0, 3, 3), control="limited"), "control"),
    (dict(bogus=1), "bogus"),
])
def test_bad_params_raise_config_error_naming_the_parameter(kwargs, name):
    with pytest.raises(ConfigError, match=name) as info:
        ShapeGridCore(**kwargs)
    assert str(info.value).startswith("ShapeGridWorld:") and "\n" not in str(info.value)


def test_params_dict_is_plain_and_round_trips():
    core = ShapeGridCore(n_pixels=2, initial_cells=[[1, 2], [3, 4]], control_boundaries=[0, 0, 2, 2])
    d = core.params_dict()
    assert d["initial_cells"] == [[1, 2], [3, 4]] and d["control_boundaries"] == [0, 0, 2, 2]
    assert ShapeGridParams(**d) == core.params


def test_objects_focus_and_true_creations_are_core_knowledge():
    from flatplay.data.grid import grid_dataset
    from flatplay.data.splits import split_indices

    core = make_core("shapegrid", width=14, height=14, size=4, n_pixels=30)
    assert core.n_objects == 30
    s = core.state_from_cells(np.array([[0, 0], [3, 4]]), rng=np.random.default_rng(0))
    moved = core.focus(np.stack([s, s]), np.array([1, 7]))
    assert moved[:, -2:].tolist() == [[1, 0], [7, 0]] and np.array_equal(moved[:, :-2], np.stack([s, s])[:, :-2])
    nxt, valid = core.step(core.focus(s, 1), np.array([1.0, 0.0]))  # object 1 moves, +7 cells in x
    assert valid and core.cells(nxt)[1].tolist() == [10, 4] and core.cells(nxt)[0].tolist() == [0, 0]
    all_at_once = make_core("shapegrid", persistency=0, n_pixels=3)
    s0 = all_at_once.reset(np.random.default_rng(0), 2)
    assert np.array_equal(all_at_once.focus(s0, 2), s0)  # nothing to focus: current, t stay 0

    assert core.creation_categories() == [str(d) for d in range(10)]
    assert core.creation_categories(source="glyphs")[-1] == "Z"
    states, names = core.true_creations(np.random.default_rng(3), 5, val_fraction=0.25, split_seed=2)
    # the held-out digits of the training split (split_indices), picked in index order
    ds = grid_dataset("digits", core.params_dict())
    _, held = split_indices(len(ds), 0.25, 2)
    pick = np.sort(np.random.default_rng(3).choice(len(held), 5, replace=False))
    assert names == [str(int(ds.labels[held[i]])) for i in pick] and states.shape == (5, core.state_dim)
    for state, i in zip(states, pick):
        lit = ds.cells[held[i]][ds.cells[held[i], :, 0] >= 0]
        assert np.array_equal(core.cells(state)[:len(lit)], lit)  # the digit's cells first, then random ones
    train_states, _ = core.true_creations(np.random.default_rng(3), 5, split="train", val_fraction=0.25, split_seed=2)
    assert not np.array_equal(train_states, states)
    with pytest.raises(ConfigError, match="split must be one of"):
        core.true_creations(np.random.default_rng(0), 2, split="test")
    with pytest.raises(ConfigError, match="needs an env with target figures"):
        core.closeness_points(states)
