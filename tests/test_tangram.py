"""Tangram core and wrapper (Sections 2.6.2, A.2; Table A.4)."""

import gymnasium as gym
import numpy as np
import pytest

import flatplay  # noqa: F401  (registers the Gymnasium ids)
from flatplay.envs import geometry as geo
from flatplay.envs.tangram import TangramCore, TangramParams
from flatplay.errors import ConfigError, FlatplayError
from flatplay.figures import figure_state

# --- an independent overlap check: Sutherland-Hodgman clipping + shoelace area --------------------


def _clip(subject, clipper):
    """Intersection polygon of convex ``subject`` and convex ``clipper`` (lists of (x, y))."""
    def area2(poly):
        return sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1]))

    if area2(clipper) < 0:
        clipper = clipper[::-1]
    out = list(subject)
    for (ax, ay), (bx, by) in zip(clipper, clipper[1:] + clipper[:1]):
        if not out:
            break
        side = lambda p: (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax)  # noqa: E731  (>= 0: inside)
        src, out = out, []
        for p, q in zip(src, src[1:] + src[:1]):
            sp, sq = side(p), side(q)
            if sp >= 0:
                out.append(p)
            if (sp >= 0) != (sq >= 0):
                t = sp / (sp - sq)
                out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def _area(poly):
    if len(poly) < 3:
        return 0.0
    return abs(sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1]))) / 2


def intersection_area(a, b):
    a, b = [tuple(map(float, p)) for p in a], [tuple(map(float, p)) for p in b]
    if (max(p[0] for p in a) <= min(p[0] for p in b) or max(p[0] for p in b) <= min(p[0] for p in a)
            or max(p[1] for p in a) <= min(p[1] for p in b) or max(p[1] for p in b) <= min(p[1] for p in a)):
        return 0.0
    return _area(_clip(a, b))


def assert_legal(core, states):
    """No vertex outside the canvas, no two active pieces with a positive intersection area."""
    states = states.reshape(-1, core.state_dim)
    verts = core.vertices(states)
    act = np.flatnonzero(core.active)
    corners = [[verts[n, p][geo.REAL_VERTEX[p]] for p in range(7)] for n in range(len(states))]
    assert (verts[:, act] >= -1e-9).all() and (verts[:, act] <= 1 + 1e-9).all()
    for n in range(len(states)):
        for i in act:
            for j in act[act > i]:
                assert intersection_area(corners[n][i], corners[n][j]) < 1e-9, (n, i, j)


def test_independent_check_detects_overlap():
    sq = [(0, 0), (1, 0), (1, 1), (0, 1)]
    assert intersection_area(sq, [(0.5, 0.5), (1.5, 0.5), (1.5, 1.5), (0.5, 1.5)]) == pytest.approx(0.25)
    assert intersection_area(sq, [(1, 0), (2, 0), (2, 1), (1, 1)]) == 0.0


# --- geometry ------------------------------------------------------------------------------------


def test_piece_areas_sum_to_S_squared_and_reference_sizes():
    areas = geo.polygon_areas(geo.BASE_SHAPES)
    assert areas.sum() == pytest.approx(0.0625)
    assert areas[0] == pytest.approx(0.015625) and areas[3] == pytest.approx(0.00390625)
    side = np.linalg.norm(np.diff(geo.BASE_SHAPES[6], axis=0), axis=-1)
    assert side[0] == pytest.approx(0.125) and side[1] == pytest.approx(0.25 / np.sqrt(8))
    assert geo.N_VERTICES.sum() == 23


def test_touching_is_allowed_overlap_is_not():
    core = TangramCore()
    verts = core.vertices(figure_state("square"))  # all pieces touch along shared edges
    ov = geo.overlaps(verts[:, None], verts[None])
    np.fill_diagonal(ov, False)
    assert not ov.any()
    moved = verts[0] + np.array([1e-4, 0.0])  # slide the large triangle into its neighbours
    assert geo.overlaps(moved[None], verts[1:]).any()


def test_pose_order_flip_rotate_translate():
    # a square rotated by pi/4 about its pivot (0.5, 0.5) has a corner straight above the pivot
    v = geo.transform(geo.BASE_SHAPES[5], np.array([0.5, 0.5, 0.25, 0.0]))
    assert np.isclose(v[:, 0], 0.5).sum() == 2 and v[:, 1].max() == pytest.approx(0.5 + 0.0625)
    # flipping a right triangle mirrors it about the vertical axis through the pivot
    base = geo.BASE_SHAPES[0]
    flipped = geo.transform(base, np.array([0.0, 0.0, 0.0, 1.0]))
    assert np.allclose(flipped[:, 0], -base[:, 0]) and np.allclose(flipped[:, 1], base[:, 1])


# --- actions -------------------------------------------------------------------------------------


def _single_piece_state(core):
    """Only the square (piece 5), at the centre; the other pieces are absent."""
    state = figure_state("square", core).copy()
    state[5 * 4:5 * 4 + 4] = (0.5, 0.5, 0.0, 0.0)
    return state


def test_full_action_maps_to_plus_step_continuous_and_discrete():
    cont = TangramCore(pieces=[5], x_step=5, y_step=4)
    s = _single_piece_state(cont)
    nxt, valid = cont.step(s, np.array([1.0, -1.0, 0.0]))
    assert valid and nxt[20] == pytest.approx(0.5 + 1 / 5) and nxt[21] == pytest.approx(0.5 - 1 / 4)
    disc = TangramCore(pieces=[5], x_size=28, y_size=28, x_step=5, y_step=5, r_size=4, r_step=1)
    s = _single_piece_state(disc)
    nxt, valid = disc.step(s, np.array([1.0, 0.0, 1.0]))  # +5 grid steps, +1 rotation step (45 deg)
    assert valid and nxt[20] == pytest.approx(0.5 + 5 / 28) and nxt[21] == pytest.approx(0.5)
    assert nxt[22] == pytest.approx(0.25)
    # 11 bins of width 2/11: +1 step is [1/11, 3/11), +2 steps is [3/11, 5/11)
    for a, k in ((0.2, 1), (0.3, 2), (-0.05, 0)):
        nxt, _ = disc.step(s, np.array([a, 0.0, 0.0]))
        assert nxt[20] == pytest.approx(0.5 + k / 28), a


def test_flip_only_for_positive_action():
    core = TangramCore(pieces=[6], rotate=False, flip=True)
    s = figure_state("square", core).copy()
    s[24:28] = (0.5, 0.5, 0.0, 0.0)
    for a, flipped in ((0.0, 0.0), (-1.0, 0.0), (1e-6, 1.0), (1.0, 1.0)):
        nxt, valid = core.step(s, np.array([0.0, 0.0, a]))
        assert valid and nxt[27] == flipped, a
    twice, _ = core.step(core.step(s, np.array([0.0, 0.0, 1.0]))[0], np.array([0.0, 0.0, 1.0]))
    assert np.allclose(twice[:28], s[:28])


def test_rejected_moves_keep_the_piece_and_advance_focus():
    core = TangramCore(persistency=2)
    s = figure_state("square", core)
    nxt, valid = core.step(s, np.array([0.0, 1.0, 0.0]))  # moving piece 0 up by 0.2 hits piece 1
    assert not valid and np.array_equal(nxt[:28], s[:28]) and nxt[28:].tolist() == [0, 1]
    nxt, valid = core.step(nxt, np.array([-1.0, 0.0, 0.0]))  # left by 0.2 onto free canvas
    assert valid and nxt[0] == pytest.approx(s[0] - 0.2) and nxt[28:].tolist() == [1, 0]
    off = s.copy()
    off[0] = 0.1  # near the left edge: moving left leaves the canvas
    nxt, valid = core.step(off, np.array([-1.0, 0.0, 0.0]))
    assert not valid and np.array_equal(nxt, np.r_[off[:28], 0, 1])


@pytest.mark.parametrize("params", [
    dict(),                                                          # continuous, persistency 1
    dict(x_size=28, y_size=28, x_step=3, y_step=3, r_size=4, r_step=1, flip=True, persistency=3),
    dict(persistency=0, x_step=20, y_step=20, r_step=8),             # all pieces at once
    dict(selection="agent", flip=True, x_size=16, y_size=16, x_step=4, y_step=4),
])
def test_random_actions_never_overlap_or_leave_canvas(params):
    core = TangramCore(**params)
    rng = np.random.default_rng(7)
    n, steps = 125, 20  # 4 settings x 2,500 actions = 10,000 random actions
    states = core.reset(rng, n)
    assert_legal(core, states)
    n_valid = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, core.action_dim))
        nxt, valid = core.step(states, actions)
        assert np.array_equal(nxt[~valid, :28], states[~valid, :28])  # rejected whole
        n_valid += valid.sum()
        states = nxt
        assert_legal(core, states)
    assert n_valid > 0.02 * n * steps  # moves do happen


def test_round_robin_and_agent_selection():
    core = TangramCore(pieces=[0, 3, 6], persistency=2)
    s = figure_state("square", core)
    assert s[28] == 0
    seen = []
    for _ in range(6):
        seen.append(tuple(s[28:]))
        s, _ = core.step(s, np.zeros(core.action_dim))
    assert seen == [(0, 0), (0, 1), (3, 0), (3, 1), (6, 0), (6, 1)] and tuple(s[28:]) == (0, 0)
    agent = TangramCore(selection="agent")
    assert agent.action_dim == 4
    s = figure_state("house", agent)
    nxt, valid = agent.step(s, np.array([0.0, 1.0, 0.0, 1.0]))  # last dim 1.0 -> piece 6, up 0.2
    assert valid and nxt[28] == 6 and nxt[25] == pytest.approx(s[25] + 0.2)
    assert np.array_equal(nxt[:24], s[:24])


def test_control_limited_and_controlled_reset():
    box = (0.0, 0.0, 0.5, 1.0)
    core = TangramCore(initial_figure="square", control_boundaries=box, control="limited", max_reset_dist=0.2)
    init = figure_state("square")
    pivots = init[:28].reshape(7, 4)[:, :2]
    assert np.array_equal(core.marked, pivots[:, 0] <= 0.5)
    states = core.reset(np.random.default_rng(0), 50)
    poses = states[:, :28].reshape(50, 7, 4)
    fixed = ~core.marked
    assert np.array_equal(poses[:, fixed], np.broadcast_to(init[:28].reshape(7, 4)[fixed], poses[:, fixed].shape))
    assert (poses[:, core.marked, 0] <= 0.5 + 1e-9).all()
    assert (np.linalg.norm(poses[:, :, :2] - pivots, axis=-1) <= 0.2 + 1e-9).all()
    assert np.allclose(poses[:, :, 2:], init[:28].reshape(7, 4)[:, 2:])  # orientation kept
    assert_legal(core, states)
    assert set(core.movable) == set(np.flatnonzero(core.marked))


SQUARE = 5 * 4  # offset of the square's pose in the state


def test_reset_gives_up_with_a_clear_error():
    x, y = figure_state("square")[SQUARE:SQUARE + 2]
    box = (x - 1e-3, y - 1e-3, x + 1e-3, y + 1e-3)  # the square's pivot; its four edges touch neighbours
    core = TangramCore(initial_figure="square", control_boundaries=box)
    assert core.marked.tolist() == [False] * 5 + [True, False]
    with pytest.raises(FlatplayError, match="no free position for square"):
        core.reset(np.random.default_rng(0), 4, max_tries=50)
    with pytest.raises(ConfigError, match="no piece can be moved"):
        TangramCore(control_boundaries=(0.0, 0.0, 0.05, 0.05), control="limited")


def test_discrete_reset_is_on_the_grid():
    core = TangramCore(x_size=28, y_size=28, x_step=1, y_step=1)
    s = core.reset(np.random.default_rng(3), 20)
    xy = s[:, :28].reshape(20, 7, 4)[..., :2] * 28
    assert np.allclose(xy, np.round(xy))


def test_validation_names_the_parameter():
    for kwargs, word in ((dict(x_size=0), "x_size"), (dict(persistency=-1), "persistency"),
                         (dict(control_criteria="middle"), "control_criteria"), (dict(mode="rgb"), "mode"),
                         (dict(selection="agent", persistency=0), "selection"),
                         (dict(staging_boundaries=(0.5, 0, 0.2, 1)), "staging_boundaries"),
                         (dict(pieces=[9]), "pieces"), (dict(x_size=28, x_step=1.5), "x_step"),
                         (dict(max_reset_dist=0), "max_reset_dist"), (dict(control="limited"), "control"),
                         (dict(initial_state=[0.0] * 5), "initial_state")):
        with pytest.raises(ConfigError, match=word):
            TangramParams(**kwargs) if "initial_state" not in kwargs else TangramCore(**kwargs)
    overlapping = figure_state("square").copy()
    overlapping[4:6] = overlapping[0:2]
    with pytest.raises(ConfigError, match="initial_state"):
        TangramCore(initial_state=overlapping.tolist())


# --- observation ---------------------------------------------------------------------------------


def test_entities_and_info_vertices():
    core = TangramCore()
    s = figure_state("fish", core)
    assert core.entities(s).shape == (23, 2) and core.entities(s, kind="pivots").shape == (7, 2)
    info = core.info_for(s, True)
    assert [v.shape for v in info["vertices"]] == [(3, 2)] * 5 + [(4, 2)] * 2
    assert np.allclose(np.concatenate(info["vertices"]), core.entities(s))
    sub = TangramCore(pieces=["square", "parallelogram"])
    assert sub.entities(s).shape == (8, 2)
    assert [len(v) for v in sub.info_for(s, True)["vertices"]] == [0] * 5 + [4, 4]
    assert core.rollout(s, np.zeros((3, 5, 3)))[0].shape == (3, 5, 30)


def test_render_colour_grayscale_invert_texture():
    s = figure_state("square")
    color = TangramCore().render(s)
    assert color.shape == (224, 224, 3) and color.dtype == np.uint8
    assert tuple(color[0, 0]) == (255, 255, 255)
    # the assembled square is 0.25 x 0.25 at the centre: 56 x 56 px of colour
    piece_px = (color != 255).any(-1)
    assert abs(piece_px.sum() - 56 * 56) < 3 * 56
    assert {tuple(c) for c in color[piece_px]} <= set(geo.COLORS)
    gray = TangramCore(mode="grayscale").render(s)
    assert set(np.unique(gray)) == {0, 255} and np.array_equal(gray[..., 0] == 0, piece_px)
    inv = TangramCore(invert=True).render(s)
    assert np.array_equal(inv, 255 - color)
    tex = TangramCore(texture=True).render(s)
    assert np.array_equal(tex[~piece_px], color[~piece_px]) and not np.array_equal(tex, color)
    assert (tex[piece_px].astype(int) >= color[piece_px]).all()
    batch = TangramCore().render(np.stack([s, s])[None])
    assert batch.shape == (1, 2, 224, 224, 3) and np.array_equal(batch[0, 1], color)


def test_staging_boundaries_crop_and_hide():
    s = figure_state("square")
    box = (0.375, 0.375, 0.625, 0.625)  # exactly the assembled square
    staged = TangramCore(staging_boundaries=box).render(s)
    assert (staged != 255).any(-1).mean() > 0.97  # the square fills the whole image
    half = TangramCore(staging_boundaries=(0.0, 0.0, 0.5, 1.0)).render(s)
    core = TangramCore(staging_boundaries=(0.0, 0.0, 0.5, 1.0))
    shown = core.drawn(s[None])[0]
    assert shown.any() and not shown.all()
    colours = {tuple(c) for c in half.reshape(-1, 3)} - {(255, 255, 255)}
    assert colours == {geo.COLORS[p] for p in np.flatnonzero(shown)}


def test_key_ignores_bookkeeping():
    core = TangramCore()
    s = figure_state("bird", core)
    t = s.copy()
    t[28:] = (3, 0)
    assert core.key(s) == core.key(t)
    t[0] += 0.01
    assert core.key(s) != core.key(t)


# --- Gymnasium -----------------------------------------------------------------------------------


def test_gymnasium_checker_and_seeded_reset():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("flatplay/Tangram-v0", render_mode="rgb_array", flip=True)
    check_env(env.unwrapped, skip_render_check=False)
    a, info = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert len(info["vertices"]) == 7 and env.observation_space.contains(a)
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and isinstance(info["valid"], bool)
    assert env.render().shape == (224, 224, 3)
    with pytest.raises(ConfigError, match="x_step"):
        gym.make("flatplay/Tangram-v0", x_step=0)


def test_objects_focus_and_true_creations_are_core_knowledge():
    from flatplay.figures import figure_names

    sub = TangramCore(pieces=["square", "large_triangle_2"])
    assert TangramCore().n_objects == 7 and sub.n_objects == 2
    s = sub.reset(np.random.default_rng(0), 2)
    focused = sub.focus(s, np.array([0, 1]))  # the i-th piece in play: large_triangle_2 (1), square (5)
    assert focused[:, -2:].tolist() == [[1, 0], [5, 0]] and np.array_equal(focused[:, :-2], s[:, :-2])
    assert np.array_equal(TangramCore(persistency=0).focus(s, 3), s)
    poses = figure_state("fish")[:28]
    assert np.array_equal(TangramCore().as_state(poses), figure_state("fish", TangramCore()))
    with pytest.raises(ConfigError, match="must have 30 values"):
        TangramCore().as_state(np.zeros(7))

    core = TangramCore()
    names = figure_names()
    assert core.creation_categories() == names
    n = len(names) + 3
    states, labels = core.true_creations(np.random.default_rng(0), n)
    assert labels == [names[k % len(names)] for k in range(n)]
    for k, name in enumerate(names):  # the library first, exactly
        assert np.array_equal(states[k], core.creation_state(name))
    for k in range(len(names), n):  # then rigidly moved copies: same corner distances, other place
        a, b = core.closeness_points(states[k]), core.closeness_points(core.creation_state(labels[k]))
        dist = lambda p: np.linalg.norm(p[:, None] - p[None], axis=-1)  # noqa: E731
        assert np.allclose(dist(a), dist(b)) and not np.allclose(a, b)
    assert core.closeness_points(states).shape == (n, 23, 2)
    assert [len(g) for g in core.closeness_groups()] == [3, 3, 3, 3, 3, 4, 4]
    assert [g.tolist() for g in sub.closeness_groups()] == [[0, 1, 2], [3, 4, 5, 6]]


def test_compactness_by_hand():
    """Convex hull area over piece area: the assembled square fills its hull (1), so does one convex
    piece alone, wherever it lies; loose pieces never do."""
    from flatplay.figures import figure_state

    core = TangramCore()
    square = figure_state("square", core)
    assert core.compactness(square) == pytest.approx(1.0)
    alone = TangramCore(pieces=[5])  # the square piece: convex, fills its hull wherever it lies
    assert alone.compactness(alone.reset(np.random.default_rng(1), 5)) == pytest.approx(np.ones(5))
    random = core.reset(np.random.default_rng(0), 200)
    c = core.compactness(random)
    assert c.shape == (200,) and (c > 1.5).all()  # loose pieces never fill their hull
    shifted = square.copy()
    shifted[:28].reshape(7, 4)[:, 0] += 0.3  # a rigid move keeps it
    assert core.compactness(np.stack([square, shifted])) == pytest.approx([1.0, 1.0])
    assert core.rair_defaults() == {"precision": 28, "entities": "vertices"}
