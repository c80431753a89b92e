"""Closeness reward (Section 3.3, eq. (3.1), Table C.3) with hand-computed values."""

import numpy as np
import pytest

from flatplay.envs.tangram import TangramCore
from flatplay.errors import ConfigError
from flatplay.figures import figure_state
from flatplay.rewards.closeness import Closeness

SQUARE = 5 * 4  # offset of the square's pose in the state


@pytest.fixture(scope="module")
def core():
    return TangramCore()


def _moved(state, offset, delta):
    s = state.copy()
    s[offset:offset + len(delta)] += delta
    return s


def test_hand_computed_dense_and_sparse(core):
    target = figure_state("square", core)
    dense = Closeness(core, "square", kind="dense")
    sparse = Closeness(core, "square")  # Table C.3 default: sparse, epsilon 0.051
    assert sparse.kind == "sparse" and sparse.epsilon == 0.051 and sparse.n_dims == 46
    far = _moved(target, SQUARE, [0.1, 0.0])     # 4 corners, each x off by 0.1
    near = _moved(target, SQUARE, [0.03, 0.04])  # 4 corners off by (0.03, 0.04): |d| = 0.05 each
    both = _moved(far, 0, [0.0, -0.06])          # + large triangle's 3 corners, y off by 0.06
    states = np.stack([target, far, near, both])
    assert dense(states) == pytest.approx([0.0, -np.sqrt(4 * 0.01), -np.sqrt(4 * 0.0025), -np.sqrt(0.04 + 3 * 0.0036)])
    assert sparse(states).tolist() == [0.0, -4.0, 0.0, -7.0]
    assert sparse.reached(states).tolist() == [True, False, True, False]
    scaled = Closeness(core, target, kind="sparse", epsilon=0.02, scale=0.5)
    assert scaled(states).tolist() == [0.0, -2.0, -4.0, -3.5]  # near: 8 dims > 0.02


def test_symmetric_rotations_count_as_reached(core):
    target = figure_state("square", core)
    dense = Closeness(core, target, kind="dense")
    quarter = _moved(target, SQUARE + 2, [0.5])  # square turned by 90 deg looks the same
    para = _moved(target, 6 * 4 + 2, [1.0])      # parallelogram turned by 180 deg too
    tri = _moved(target, 0 + 2, [1.0])           # a triangle turned by 180 deg does not
    out = dense(np.stack([quarter, para, tri]))
    assert out[:2] == pytest.approx([0.0, 0.0], abs=1e-12) and out[2] < -0.1
    # large triangle (legs L) turned by pi: corners c -> -c about the pivot. A triangle has no
    # rotational symmetry, so its corners are compared as labelled: with c0 = (-L/3, -L/3),
    # c1 = (2L/3, -L/3), c2 = (-L/3, 2L/3) the distance is 2 |c| = 2 sqrt(12 L^2 / 9) = 4L/sqrt(3).
    # (Before the fix the reversal c1 <-> c2, a mirror image the unflipped piece cannot take, gave
    # the smaller 2L/sqrt(3).)
    L = 0.25 / np.sqrt(2)
    assert out[2] == pytest.approx(-4 * L / np.sqrt(3))


def test_only_symmetries_relabel_no_false_minimum(core):
    """Regression: any cyclic shift of a triangle's corners used to count as a match, so a triangle
    turned by about 2/3 pi sat in a false local minimum of the dense distance (pieces settled turned
    the wrong way and jammed the house). Now the distance grows monotonically with the turn."""
    target = figure_state("house", core)
    dense = Closeness(core, target, kind="dense")
    for piece in range(5):  # the five triangles
        turns = np.linspace(0.0, 1.0, 41)
        states = np.repeat(target[None], len(turns), 0)
        states[:, 4 * piece + 2] += turns
        dist = -dense(states)
        assert dist[0] == pytest.approx(0.0, abs=1e-12)
        assert (np.diff(dist) > 0).all(), piece  # no dip near 2/3 pi
    # the square's four rotations and the parallelogram's half turn are still exact matches
    sq, para = target.copy(), target.copy()
    sq[5 * 4 + 2] += 1.5
    para[6 * 4 + 2] += 1.0
    assert dense(np.stack([sq, para])) == pytest.approx([0.0, 0.0], abs=1e-12)


def test_mirror_relabelling_only_for_a_flipped_piece(core):
    """A flipped piece on the target's outline matches through a reflection symmetry; an unflipped
    one never uses a reflection. A flipped parallelogram (no mirror symmetry) never matches."""
    target = figure_state("square", core)
    term = Closeness(core, target, kind="dense")
    from flatplay.envs import geometry as geo

    s = target.copy()
    for piece in (0, 5):  # a triangle and the square: mirror-symmetric pieces
        corners = core.vertices(target)[piece][geo.REAL_VERTEX[piece]]
        pose = geo.pose_from_vertices(piece, corners[::-1])  # same outline, mirrored labels
        if pose[3] < 0.5:  # pose_from_vertices may find the unflipped pose first; force the flip
            pose = None
            base = geo.BASE_SHAPES[piece][geo.REAL_VERTEX[piece]]
            for angle in np.linspace(0, 2, 8, endpoint=False):
                cand = np.array([*corners.mean(0), angle, 1.0])
                if np.allclose(np.sort(geo.transform(base, cand).round(9), 0), np.sort(corners.round(9), 0)):
                    pose = cand
                    break
        s[4 * piece:4 * piece + 4] = pose
    assert term(s[None])[0] == pytest.approx(0.0, abs=1e-9) and term.reached(s[None])[0]
    para = target.copy()
    para[6 * 4 + 3] = 1.0
    assert term(para[None])[0] < -0.01 and not term.reached(para[None])[0]


def test_batched_like_the_cores_and_contract(core):
    rng = np.random.default_rng(0)
    states = core.reset(rng, 12).reshape(3, 4, 30)
    term = Closeness(core, "house", kind="dense")
    out = term(states)
    assert out.shape == (3, 4) and (out < 0).all()
    assert np.allclose(out.reshape(-1), [term(s[None])[0] for s in states.reshape(-1, 30)])
    assert term.name == "closeness" and term.needs_images is False
    term.reset(states[0, 0], None)
    ev = Closeness(core, "house").evaluate(states.reshape(-1, 30))
    assert set(ev) >= {"reward", "reached"} and ev["reward"].shape == (12,)


def test_pieces_subset_and_validation(core):
    sub = TangramCore(pieces=["square"])
    term = Closeness(sub, "square")
    s = _moved(figure_state("square", sub), 0, [0.3, 0.0])  # moving an absent piece changes nothing
    assert term.n_dims == 8 and term(s[None])[0] == 0.0
    with pytest.raises(ConfigError, match="kind"):
        Closeness(core, "square", kind="medium")
    with pytest.raises(ConfigError, match="figure"):
        Closeness(core, "dragon")
    with pytest.raises(ConfigError, match="target"):
        Closeness(core, np.zeros(5))


def test_poses_alone_are_a_target(core):
    poses = figure_state("fish")[:28]
    assert Closeness(core, poses).reached(figure_state("fish", core)[None])[0]


def test_an_env_without_closeness_points_is_refused_in_one_line():
    from flatplay.envs import make_core

    grid = make_core("shapegrid", n_pixels=3)
    for target in ("house", grid.reset(np.random.default_rng(0), 1)[0]):
        with pytest.raises(ConfigError, match=r"^reward.closeness needs an env with target figures .*ShapeGridWorld has none$"):
            Closeness(grid, target)


def test_mirror_test_is_the_orientation_of_the_corners(core):
    """Which relabellings apply is decided from the corners alone (a flipped piece's corners run the
    other way round), the same decision as the piece's flip bit."""
    from flatplay.rewards.closeness import _orientation

    rng = np.random.default_rng(1)
    states = core.reset(rng, 50)
    states[:, 3:28:4] = rng.integers(0, 2, (50, 7))
    states[:, 2:28:4] = rng.uniform(0, 2, (50, 7))
    corners = core.closeness_points(states)
    for p, group in enumerate(core.closeness_groups()):
        sign = _orientation(corners[:, group])
        assert np.array_equal(sign < 0, states[:, 4 * p + 3] > 0.5), p  # base shapes run counter-clockwise
