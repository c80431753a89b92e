"""The Tangram figure library (flatplay/data/files/figures.json) and the gallery command."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from flatplay.envs import geometry as geo
from flatplay.envs.tangram import TangramCore
from flatplay.errors import ConfigError
from flatplay.figures import figure_names, figure_poses, figure_state
from test_tangram import assert_legal


def test_library_has_the_named_figures():
    names = figure_names()
    assert len(names) >= 10 and len(set(names)) == len(names)
    assert {"house", "tree", "bird", "fish", "boat", "cat", "rabbit", "swan", "candle", "heart"} <= set(names)
    with pytest.raises(ConfigError, match="figure"):
        figure_state("dragon")


@pytest.mark.parametrize("name", figure_names())
def test_figure_is_legal_reachable_and_renders(name):
    core = TangramCore()
    state = figure_state(name, core)
    assert state.shape == (30,) and state[28] == core.movable[0]
    assert_legal(core, state[None])  # in the canvas, no overlap (independent clip-area check)
    poses = figure_poses(name)
    assert ((poses[:, 2] >= 0) & (poses[:, 2] < 2)).all()
    assert (poses[:, 3] == 0).all()  # no flipped piece: reachable with the default flip=False
    assert TangramCore(initial_figure=name).reset(np.random.default_rng(0), 1).shape == (1, 30)
    image = core.render(state)
    coloured = (image != 255).any(-1)
    # all seven pieces are visible: area 0.0625 of the canvas -> ~3136 px at 224 px
    assert abs(coloured.sum() - 0.0625 * 224 ** 2) < 0.1 * 0.0625 * 224 ** 2
    assert {tuple(c) for c in image[coloured]} == set(geo.COLORS)


def test_gallery_command_writes_the_image(tmp_path):
    out = tmp_path / "gallery.png"
    run = subprocess.run([sys.executable, "-m", "flatplay.cli", "gallery", "--out", str(out),
                          "--figures", "house", "tree", "heart", "--columns", "2", "--size", "112"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    image = cv2.imread(str(out))
    assert image.shape == (2 * (112 + 28), 2 * 112, 3)
    assert (image[:112, :112] != 255).any() and (image[112 + 28:, 112:] == 255).all()  # 3 tiles, 1 empty
    bad = subprocess.run([sys.executable, "-m", "flatplay.cli", "gallery", "--out", str(out), "--mode", "sepia"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--mode" in bad.stderr and "Traceback" not in bad.stderr


# --- graded assemblies (issue 20): nudged figures and their targets -----------------------------------
def test_nudged_figures_are_valid_states_with_the_errors_they_claim():
    from flatplay.figures import nudge_pieces, place_figure

    core = TangramCore()
    rng = np.random.default_rng(0)
    for name in figure_names():
        base = place_figure(figure_state(name, core), rng, 0.15, mirror=True)
        for _ in range(5):
            k = int(rng.integers(1, 8))
            pieces = rng.choice(7, size=k, replace=False)
            shift, turn = rng.uniform(0.0, 0.2, k), rng.uniform(0.0, 0.2, k)
            state, errors = nudge_pieces(base, rng, pieces, shift, turn)
            assert_legal(core, state[None])  # inside the canvas, no two pieces overlap
            verts, slots = core.vertices(state), core.vertices(base)
            for p in range(7):  # each piece's error is its mean corner distance from its slot
                real = geo.REAL_VERTEX[p]
                moved = np.linalg.norm(verts[p][real] - slots[p][real], axis=-1).mean()
                assert errors[p] == pytest.approx(moved, abs=1e-12), (name, p)
                if p not in pieces:
                    assert moved == 0.0


def test_a_nudge_that_would_leave_the_canvas_is_halved_until_it_fits_or_dropped():
    from flatplay.figures import nudge_pieces

    core = TangramCore()
    state = figure_state("square", core)
    for seed in range(5):
        out, errors = nudge_pieces(state, np.random.default_rng(seed), [0], np.array([5.0]), np.array([0.0]))
        assert_legal(core, out[None])  # a jump of five canvases, halved until it fits, or dropped
        halvings = [5.0 / 2 ** k for k in range(8)]
        assert errors[0] == 0.0 or (errors[0] < 1.0 and min(abs(errors[0] - h) for h in halvings) < 1e-9)


def test_assembly_weight_by_hand():
    from flatplay.figures import assembly_weight, piece_area_fractions

    area = piece_area_fractions()
    assert area.sum() == pytest.approx(1.0) and area[0] == pytest.approx(0.25) and area[3] == pytest.approx(1 / 16)
    assert assembly_weight(np.zeros(7), 0.03) == pytest.approx(1.0)
    far = np.zeros(7)
    far[0] = 1.0  # one large triangle far from its slot: the other 3/4 of the area is in place
    assert assembly_weight(far, 0.03) == pytest.approx(0.75)
    one_sigma = np.zeros(7)
    one_sigma[0] = 0.03  # a large triangle one sigma off counts exp(-1)
    assert assembly_weight(one_sigma, 0.03) == pytest.approx(0.75 + 0.25 * np.exp(-1.0))
    assert assembly_weight(np.full(7, 10.0), 0.03) == pytest.approx(0.0)


def test_nudged_training_targets_grow_as_pieces_come_home():
    """ClipRendersDataModule(nudge_size=...): soft targets ``w * onehot + (1 - w) * uniform`` with
    ``w = assembly_weight ** partial_power``, recomputed here from the states it drew."""
    from train.datamodules import ClipRendersDataModule

    from flatplay.figures import assembly_weight, nudged_figures
    from flatplay.data.splits import split_indices

    dm = ClipRendersDataModule(labelled="figures", env="tangram", random_size=0, val_random=2, image_size=32,
                               figure_augmentations=2, max_shift=None, nudge_size=40, seed=3)
    dm.setup()
    x, target, labelled = dm._tensors["train"]
    nudged = target[-40:].numpy()
    assert np.allclose(nudged.sum(1), 1.0) and not labelled[-40:].any()
    # the same draw again (seed + 6 on the training split) gives the states; their targets by hand
    states, labels, _ = dm._figure_states()
    tr, _ = split_indices(len(states), dm.hparams.val_fraction, dm.hparams.seed)
    pick, drawn, errors = nudged_figures(states[tr], np.random.default_rng(3 + 6), 40, 0.005, 0.25, 0.25)
    assert_legal(TangramCore(), drawn)
    w = assembly_weight(errors, 0.03) ** 1.0
    expect = np.repeat(((1 - w) / 11)[:, None], 11, axis=1)
    expect[np.arange(40), labels[tr][pick]] += w
    assert np.allclose(nudged, expect, atol=1e-6)
    assert w.std() > 0.05  # graded, not all or nothing


def test_figure_likeness_by_hand():
    """1 for a figure wherever it lies and however it is turned; one large triangle (1/4 of the area)
    far from its slot leaves the best anchor (a small piece, 1/16) with (3/4 - 1/16) / (15/16)."""
    from flatplay.figures import figure_likeness, place_figure, rotate_figure

    core = TangramCore()
    rng = np.random.default_rng(0)
    house = figure_state("house", core)
    moved = [place_figure(house, rng, 1.0) for _ in range(3)] + [rotate_figure(house, 0.5)]
    like = figure_likeness(np.stack(moved), 0.05)
    names = figure_names()
    assert like[:, names.index("house")] == pytest.approx(np.ones(4), abs=1e-9)
    assert (like.argmax(1) == names.index("house")).all()
    one_away = house.copy()
    one_away[:28].reshape(7, 4)[0, :2] = (0.9, 0.1)  # a large triangle to a far corner, nowhere near a slot
    value = figure_likeness(one_away[None], 0.02, ["house"])[0, 0]
    assert value == pytest.approx((0.75 - 1 / 16) / (15 / 16), abs=1e-6)
    random = figure_likeness(core.reset(rng, 100), 0.05)
    assert random.max() < 0.5 and np.median(random.max(1)) < 0.2  # no random arrangement is half a figure


def test_likeness_training_data_is_valid_and_labelled_by_its_likeness():
    from flatplay.figures import figure_likeness
    from train.datamodules import ClipRendersDataModule

    dm = ClipRendersDataModule(labelled="figures", env="tangram", random_size=0, val_random=2, image_size=32,
                               figure_augmentations=1, likeness_size=40, likeness_sigma=0.08, seed=2)
    states, targets = dm.likeness_states(40, 9)
    assert_legal(TangramCore(), states)
    assert np.allclose(targets.sum(1), 1.0)
    like = figure_likeness(states, 0.08, dm.categories)
    assert (targets.argmax(1)[like.max(1) > 0.01] == like.argmax(1)[like.max(1) > 0.01]).all()
    assert np.allclose(targets.max(1) - targets.min(1), like.max(1))  # w = L ** nudge_power (1)
    assert like[:20].max(1).mean() > like[20:].max(1).mean()  # nudged figures above random and heaps


def test_mined_states_can_be_labelled_by_their_likeness(tmp_path):
    """negatives_target='likeness': the planner's own states get the likeness targets, not uniform."""
    from train.datamodules import ClipRendersDataModule

    core = TangramCore()
    house = figure_state("house", core)
    states = np.stack([house, core.reset(np.random.default_rng(0), 1)[0]])
    np.savez(tmp_path / "mined.npz", states=states, env=np.array("tangram"))
    kw = dict(labelled="figures", env="tangram", random_size=0, val_random=2, image_size=32, figure_augmentations=1,
              negatives=[str(tmp_path / "mined.npz")])
    dm = ClipRendersDataModule(**kw, negatives_target="likeness")
    dm.setup()
    target = dm._tensors["train"][1][-2:].numpy()
    assert target[0].argmax() == dm.categories.index("house") and target[0].max() == pytest.approx(1.0)
    assert np.allclose(target, dm.likeness_targets(states))
    uniform = ClipRendersDataModule(**kw)  # the default: uniform targets (class index -1)
    uniform.setup()
    assert (uniform._tensors["train"][1][-2:] == -1).all()
    with pytest.raises(ConfigError, match="negatives_target"):
        ClipRendersDataModule(**kw, negatives_target="judge")


def test_the_tangram_diagnosis_script_refuses_bad_input_in_one_line(tmp_path, capsys):
    from helpers_scripts import load_script

    module = load_script("scripts/tangram_diagnosis.py")
    (tmp_path / "empty").mkdir()
    for argv in (["--closeness", str(tmp_path / "missing")], ["--oracle", str(tmp_path / "empty")], ["--bogus"]):
        assert module.main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("tangram_diagnosis.py: error: "), (argv, err)


# --- designing figures on the pieces' lattice (issue 20: more figures in the library) ----------------
LATTICE_SHAPES = {"triangle": [(0, 0), (4, 0), (0, 4)], "rectangle": [(0, 0), (4, 0), (4, 2), (0, 2)],
                  "arrow": [(1, 0), (3, 0), (3, 2), (4, 2), (2, 4), (0, 2), (1, 2)]}


@pytest.mark.parametrize("name", sorted(LATTICE_SHAPES))
def test_a_lattice_silhouette_is_filled_exactly_by_the_seven_pieces(name):
    from flatplay.figures import LATTICE_UNIT, lattice_figure
    from flatplay.judges.tangram import SilhouetteJudge

    poly = np.array(LATTICE_SHAPES[name], dtype=float)
    poses = lattice_figure(poly)
    core = TangramCore()
    state = np.zeros(30)
    state[:28] = poses.reshape(-1)
    state[28] = core.movable[0]
    assert_legal(core, state[None])  # in the canvas, no overlap
    assert (poses[:, 3] == 0).all()  # reachable without flipping
    # every piece lies inside the silhouette, and together they cover its area 8 (lattice units)
    corners = geo.piece_vertices(poses)[geo.REAL_VERTEX]
    rel = (corners - 0.5) / LATTICE_UNIT + poly.mean(0)
    mirrored = rel * (-1, 1) + (2 * poly.mean(0)[0], 0)
    inside = [cv2.pointPolygonTest(poly.astype(np.float32), tuple(map(float, p)), True) >= -1e-6 for p in rel]
    inside_m = [cv2.pointPolygonTest(poly.astype(np.float32), tuple(map(float, p)), True) >= -1e-6 for p in mirrored]
    assert all(inside) or all(inside_m)  # the figure, or its mirror image (see lattice_figure)
    assert geo.polygon_areas(geo.piece_vertices(poses)).sum() / LATTICE_UNIT ** 2 == pytest.approx(8.0)
    # the judge, given the silhouette as its only figure, sees it exactly
    judge = SilhouetteJudge(core, figures=["square"])
    judge._build([geo.piece_vertices(poses)])
    assert judge.scores(state[None])[0, 0] > 0.95


def test_lattice_silhouettes_that_cannot_be_filled_say_why_in_one_line():
    from flatplay.figures import lattice_figure

    for poly, word in [([(0, 0), (8, 0), (8, 1), (0, 1)], "cannot fill"),  # too thin for a large triangle
                       ([(0, 0), (4, 0), (0, 3)], "diagonals"), ([(0, 0), (2, 0), (2, 2), (0, 2)], "area 8"),
                       ([(0, 0), (4.5, 0), (0, 4)], "integers"), ([(0, 0), (1, 1)], "at least 3")]:
        with pytest.raises(ConfigError, match=word):
            lattice_figure(poly)


def test_lattice_figures_script_writes_a_library_that_everything_reads(tmp_path, monkeypatch):
    """scripts/lattice_figures.py appends solved figures to a copy of the library (never the shipped
    file); FLATPLAY_FIGURES makes the library, its states and the judge's categories follow it."""
    from flatplay import figures as F
    from flatplay.judges.tangram import SilhouetteJudge

    out = tmp_path / "lib.json"
    shipped = F.FIGURES_FILE.read_bytes()
    run = subprocess.run([sys.executable, "scripts/lattice_figures.py", "--out", str(out), "triangle",
                          "hexagon=0,1 1,0 4,0 5,1 4,2 1,2"], capture_output=True, text=True, cwd=F.FIGURES_FILE.parents[3])
    assert run.returncode == 0, run.stderr
    assert F.FIGURES_FILE.read_bytes() == shipped
    monkeypatch.setenv(F.FIGURES_ENV, str(out))
    names = F.figure_names()
    assert names[-2:] == ["triangle", "hexagon"] and len(names) == len(json.loads(shipped)["figures"]) + 2
    core = TangramCore()
    for name in ("triangle", "hexagon"):
        assert_legal(core, F.figure_state(name, core)[None])
    judge = SilhouetteJudge(core)
    assert judge.categories[-2:] == ["triangle", "hexagon"]
    scores = judge.scores(np.stack([F.figure_state(n, core) for n in ("triangle", "hexagon")]))
    assert list(np.argmax(scores, 1)) == [len(names) - 2, len(names) - 1] and scores.max(1).min() > 0.95
    for args, word in [(["nope"], "one of"), (["a=0,0 8,0 8,1 0,1"], "cannot fill"), (["square=0,0 4,0 0,4"], "already has")]:
        bad = subprocess.run([sys.executable, "scripts/lattice_figures.py", "--out", str(tmp_path / "x.json"), *args],
                             capture_output=True, text=True, cwd=F.FIGURES_FILE.parents[3])
        assert bad.returncode == 2 and word in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert not (tmp_path / "x.json").exists()
    monkeypatch.setenv(F.FIGURES_ENV, str(tmp_path / "missing.json"))
    with pytest.raises(ConfigError, match="cannot read the figure library"):
        F.figure_names()
    for i, bad in enumerate([{"format": "flatplay-tangram-figures", "figures": {"a": [1, 2]}}, {"figures": {}},
                             {"format": "flatplay-tangram-figures", "figures": {"a": {"poses": [[0, 0, 0]]}}}]):
        (tmp_path / f"bad{i}.json").write_text(json.dumps(bad))
        monkeypatch.setenv(F.FIGURES_ENV, str(tmp_path / f"bad{i}.json"))
        with pytest.raises(ConfigError, match="is not a flatplay figure library"):
            F.figure_names()


def _library_with_more_houses(tmp_path):
    """The shipped library plus two more figures of the category "house": the shipped house mirrored
    and the shipped house turned by a quarter, both moved back into the canvas."""
    from flatplay import figures as F

    data = json.loads(F.FIGURES_FILE.read_text())
    house = F.figure_state("house")
    for name, state in (("house-mirrored", F.mirror_figure(house)), ("house-turned", F.rotate_figure(house, 0.5))):
        low, high = F.figure_bounds(state)
        state[:28].reshape(7, 4)[:, :2] += 0.5 - (low + high) / 2
        assert F.legal(state[None])[0]
        data["figures"][name] = {"category": "house", "poses": state[:28].reshape(7, 4).tolist()}
    path = tmp_path / "houses.json"
    path.write_text(json.dumps(data))
    return path


def test_several_figures_of_one_category_are_one_class_everywhere(tmp_path, monkeypatch):
    """A library with three houses: the categories stay the shipped eleven; the judge scores a category
    by its best figure; the env's creations and the likeness are labelled by category; training data
    shares a category's augmentations among its figures."""
    from flatplay import figures as F
    from flatplay.judges.tangram import SilhouetteJudge
    from train.datamodules import ClipRendersDataModule

    shipped = F.figure_names()
    monkeypatch.setenv(F.FIGURES_ENV, str(_library_with_more_houses(tmp_path)))
    assert F.figure_categories() == shipped and len(F.figure_names()) == len(shipped) + 2
    assert F.category_figures("house") == ["house", "house-mirrored", "house-turned"]
    assert F.figure_category("house-turned") == "house" and F.figure_category("cat") == "cat"
    with pytest.raises(ConfigError, match="category must be one of"):
        F.category_figures("house-turned")
    core = TangramCore()
    judge = SilhouetteJudge(core)
    assert judge.categories == shipped and len(judge.figures) == len(shipped) + 2
    states = np.stack([F.figure_state(n, core) for n in ("house-turned", "cat", "house")])
    per_figure, per_category = judge.figure_scores(states), judge.scores(states)
    houses = [judge.figures.index(n) for n in F.category_figures("house")]
    assert np.array_equal(per_category[:, shipped.index("house")], per_figure[:, houses].max(1))
    assert per_category[0, shipped.index("house")] > 0.95  # the turned house is a house (its own figure)
    verdicts = judge.judge(states)
    assert verdicts.category == ["house", "cat", "house"]
    _, labels = core.true_creations(np.random.default_rng(0), len(shipped) + 2)
    assert labels == [F.figure_category(n) for n in F.figure_names()]
    like = F.category_likeness(states, 0.08)
    assert like.shape == (3, len(shipped)) and like[0, shipped.index("house")] == pytest.approx(1.0)
    assert np.allclose(like[:, shipped.index("house")], F.figure_likeness(states, 0.08, F.category_figures("house")).max(1))
    dm = ClipRendersDataModule(labelled="figures", env="tangram", figure_augmentations=5, image_size=32, seed=0)
    assert dm.categories == shipped
    _, labels, _ = dm._figure_states()
    counts = np.bincount(labels, minlength=len(shipped))
    assert counts[shipped.index("house")] == 3 * (1 + 2) and counts[shipped.index("cat")] == 1 + 5  # ceil(5 / 3) = 2
    bad = json.loads(F.FIGURES_FILE.read_text())
    bad["figures"]["square"]["category"] = ""
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    monkeypatch.setenv(F.FIGURES_ENV, str(tmp_path / "bad.json"))
    with pytest.raises(ConfigError, match="category that is not a non-empty string"):
        F.figure_names()


def _svg(polygons, transform_first=False) -> str:
    """An SVG like KiloGram's: y down, one polygon per piece (the first one given through a matrix)."""
    out = ['<?xml version="1.0" encoding="utf-8"?>', '<svg viewBox="0 0 300 300" xmlns="http://www.w3.org/2000/svg">']
    for i, poly in enumerate(polygons):
        pts = np.asarray(poly, dtype=np.float64)
        extra = ""
        if i == 0 and transform_first:  # written shifted by (-7, 5); the matrix moves it back
            pts = pts + [-7.0, 5.0]
            extra = ' transform="matrix(1, 0, 0, 1, 7, -5)"'
        text = " ".join(f"{x:.6f},{y:.6f}" for x, y in pts)
        out.append(f'<polygon fill="lightgray" id="{i + 1}" points="{text}"{extra}/>')
    return "\n".join(out + ["</svg>"])


def test_kilogram_figures_script_converts_svgs_and_keeps_what_people_agree_on(tmp_path):
    """A KiloGram-like folder (SVGs in y-down pixels, names in full.json): the house drawn at 600 px per
    canvas unit comes back as the shipped house (moved to the canvas centre), its mirror image too
    (mirrored back whole: the env cannot flip the parallelogram), both in category "house"; a tangram
    people do not agree on, and a drawing that is no tangram, are left out; bad input is one line."""
    from flatplay import figures as F
    from flatplay.judges.tangram import SilhouetteJudge

    house = F.figure_state("house")
    verts = geo.piece_vertices(house[:28].reshape(7, 4))
    polys = [verts[p][geo.REAL_VERTEX[p]] * [600.0, -600.0] + [0.0, 600.0] for p in (5, 2, 0, 6, 3, 1, 4)]  # any order
    root = tmp_path / "kilogram" / "dataset"
    (root / "tangrams-svg").mkdir(parents=True)
    (root / "tangrams-svg" / "p-1.svg").write_text(_svg(polys, transform_first=True))
    (root / "tangrams-svg" / "p-2.svg").write_text(_svg([p * [-1.0, 1.0] + [600.0, 0.0] for p in polys]))
    (root / "tangrams-svg" / "p-3.svg").write_text(_svg(polys))
    (root / "tangrams-svg" / "p-4.svg").write_text(_svg(polys[:6]))
    names = {"p-1": ["a house", "home", "houses", "a barn", "man", "kite", "hat", "a dog", "boat", "tent"],
             "p-2": ["house"] * 5 + ["boat"] * 5,  # a tie is no agreement
             "p-3": ["a little house"] * 4 + ["person"] * 6,
             "p-4": ["house"] * 10}
    (root / "full.json").write_text(json.dumps({k: [{"whole": n} for n in v] for k, v in names.items()}))
    out = tmp_path / "lib.json"
    cwd = F.FIGURES_FILE.parents[3]
    run = subprocess.run([sys.executable, "scripts/kilogram_figures.py", "--kilogram", str(tmp_path / "kilogram"),
                          "--out", str(out)], capture_output=True, text=True, cwd=cwd)
    assert run.returncode == 0, run.stderr
    assert "2 from KiloGram (house 2)" in run.stdout and "no agreed category 1" in run.stdout \
        and "not a tangram of the seven pieces 1" in run.stdout, run.stdout
    lib = F.read_library(out)
    assert [n for n in lib if n.startswith("house-")] == ["house-p-1", "house-p-3"]
    assert lib["house-p-1"]["category"] == "house" and "4 of 10 people" in lib["house-p-1"]["description"]
    got = np.zeros(30)
    got[:28] = np.reshape(lib["house-p-1"]["poses"], -1)
    low, high = F.figure_bounds(house)
    want = house.copy()
    want[:28].reshape(7, 4)[:, :2] += 0.5 - (low + high) / 2

    def pivots(state):  # the twins (two large, two small triangles) in a fixed order
        p = state[:28].reshape(7, 4)[:, :2].copy()
        for twins in ([0, 1], [3, 4]):
            p[twins] = p[twins][np.lexsort(p[twins].T[::-1])]
        return p

    assert np.allclose(pivots(got), pivots(want), atol=1e-9)
    assert F.legal(got[None])[0]
    judge = SilhouetteJudge(TangramCore())
    assert judge.scores(got[None])[0].argmax() == judge.categories.index("house")
    (root / "tangrams-svg" / "p-3.svg").write_text(_svg([p * [-1.0, 1.0] + [600.0, 0.0] for p in polys]))
    run = subprocess.run([sys.executable, "scripts/kilogram_figures.py", "--kilogram", str(tmp_path / "kilogram"),
                          "--out", str(out)], capture_output=True, text=True, cwd=cwd)
    mirrored = F.read_library.__wrapped__(out)["house-p-3"]
    assert run.returncode == 0 and "mirrored" in mirrored["description"]
    state = np.zeros(30)
    state[:28] = np.reshape(mirrored["poses"], -1)
    assert np.all(state[:28].reshape(7, 4)[:, 3] == 0) and judge.scores(state[None])[0].max() > 0.95
    for args, word in [(["--kilogram", str(tmp_path / "none")], "is not a folder"),
                       (["--kilogram", str(tmp_path / "kilogram"), "--only", "cat"], "no KiloGram tangram was named"),
                       (["--kilogram", str(tmp_path / "kilogram"), "--only", "dog"], "--only names categories"),
                       (["--kilogram", str(tmp_path / "kilogram"), "--agreement", "2"], "--agreement must be")]:
        bad = subprocess.run([sys.executable, "scripts/kilogram_figures.py", "--out", str(tmp_path / "x.json"), *args],
                             capture_output=True, text=True, cwd=cwd)
        assert bad.returncode == 2 and word in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert not (tmp_path / "x.json").exists()


def test_a_library_without_the_square_still_starts_from_the_assembled_square(tmp_path, monkeypatch):
    """The env's initial layout is the shipped assembled square whatever library is in use."""
    from flatplay import figures as F

    square = F.figure_state("square")
    data = json.loads(F.FIGURES_FILE.read_text())
    del data["figures"]["square"]
    (tmp_path / "nosquare.json").write_text(json.dumps(data))
    monkeypatch.setenv(F.FIGURES_ENV, str(tmp_path / "nosquare.json"))
    assert "square" not in F.figure_names()
    core = TangramCore()
    assert np.array_equal(core._initial_layout()[:28], square[:28])
    assert_legal(core, core.reset(np.random.default_rng(0), 4))
