"""``flatplay score`` on ordinary digit pictures (issue 16): a model trained on grid renders sees
each image registered to its own grid first (flatplay.registration.register_to_grid).

The pictures are made here: large antialiased digits drawn with two fonts matplotlib ships
(DejaVu Sans and Serif), 300 x 400 px, black on white and white on black, and scikit-learn digits
upscaled to 256 px on a 300 x 400 canvas (a "scan" of the training source).

Measured with builtin:digits trained on MNIST, the framed network of 21 December (issue 21; the
numbers the thresholds below leave room around): fonts x polarities, top class right for 26 of 40
once registered with MNIST's framing (Sans 12/20, Serif 14/20; raw images 15/40); the 359 held-out
scikit-learn digits registered directly 0.616, as scans 0.563. The plain compact MNIST network
before it: 24 of 40 (raw 14/40, framed to the full height 8/40). Before issue 21 (the model trained
on scikit-learn's digits, full-height framing): 26 of 40, raw 8/40; scans 0.861, directly 0.900.
"""

import json

import cv2
import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from flatplay.cli import main as cli
from flatplay.commands.score import grid_of, score_images
from flatplay.data.digits import load_bundled_digits
from flatplay.data.glyphs import font_paths
from flatplay.data.splits import split_indices
from flatplay.registration import (dark_on_light, fit_strokes, is_render, register, register_to_grid,
                                   to_image)
from flatplay.scorers import load_scorer

FACES = ("DejaVuSans.ttf", "DejaVuSerif.ttf")


def font(face: str):
    (path,) = [p for p in font_paths() if p.name == face]
    return path


def draw_digit(char: str, face: str, *, dark_on_light: bool, width: int = 300, height: int = 400,
               px: int = 300) -> np.ndarray:
    """uint8 [height, width, 3]: one antialiased digit, centred, about 55% of the picture's height."""
    canvas = Image.new("L", (width, height), 0)
    draw = ImageDraw.Draw(canvas)
    f = ImageFont.truetype(str(font(face)), px)
    left, top, right, bottom = draw.textbbox((0, 0), char, font=f)
    draw.text(((width - (right - left)) / 2 - left, (height - (bottom - top)) / 2 - top), char, fill=255, font=f)
    a = np.asarray(canvas)
    a = 255 - a if dark_on_light else a
    return np.repeat(a[..., None], 3, axis=-1)


def scan(digit8: np.ndarray, dark: bool) -> np.ndarray:
    """A scikit-learn digit (uint8 8 x 8, white on black) upscaled to 256 px on a 300 x 400 canvas."""
    big = cv2.resize(digit8, (256, 256), interpolation=cv2.INTER_CUBIC)
    canvas = np.zeros((400, 300), np.uint8)
    canvas[72:328, 22:278] = big
    canvas = 255 - canvas if dark else canvas
    return np.repeat(canvas[..., None], 3, axis=-1)


@pytest.fixture(scope="module")
def digits_model():
    return load_scorer("builtin:digits")


@pytest.fixture(scope="module")
def font_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fonts")
    files = []
    for face in FACES:
        for dark in (True, False):
            for d in range(10):
                path = folder / f"{face[:-4]}_{'dark' if dark else 'light'}_{d}.png"
                Image.fromarray(draw_digit(str(d), face, dark_on_light=dark)).save(path)
                files.append((str(path), d, face, dark))
    return files


def test_font_digits_read_right_once_registered(font_files):
    paths = [f for f, *_ in font_files]
    truth = np.array([d for _, d, *_ in font_files])
    result = score_images("builtin:digits", paths)
    raw = score_images("builtin:digits", paths, register=False)
    top = np.array([int(r["top_class"]) for r in result["images"]])
    top_raw = np.array([int(r["top_class"]) for r in raw["images"]])
    assert (top == truth).sum() > len(truth) // 2          # most of them (measured 26 of 40)
    assert (top == truth).sum() >= (top_raw == truth).sum() + 8  # raw images: 15 of 40
    assert raw["register"] is None and all(r["registration"] is None for r in raw["images"])
    assert result["register"] == {"env": "shapegrid", "width": 28, "height": 28, "max_objects": 20}
    for r, (_, _, _, dark) in zip(result["images"], font_files):
        assert r["registration"] == {"as_is": False, "objects": 20,
                                     "polarity": "dark-on-light" if dark else "light-on-dark"}
    # polarity does not matter: black on white and white on black give the same distribution
    by_key = {(face, d, dark): r["probs"] for r, (_, d, face, dark) in zip(result["images"], font_files)}
    for face in FACES:
        for d in range(10):
            assert by_key[(face, d, True)] == pytest.approx(by_key[(face, d, False)], abs=1e-6)


def test_a_scan_of_a_training_digit_registers_like_the_training_digit(digits_model):
    """The framing is the training source's own: a scikit-learn digit scanned large, in either
    polarity, is read about as well as the same digit registered from its 8 x 8 pixels."""
    images, labels = load_bundled_digits()
    _, held = split_indices(len(images), 0.2, 0)
    held = held[:120]
    grid = grid_of(digits_model.meta)
    direct = np.stack([to_image(register(images[i], max_objects=20), grid) for i in held])
    acc_direct = np.mean(digits_model.logits(direct).argmax(1) == labels[held])
    for dark in (True, False):
        scans = np.stack([register_to_grid(scan(images[i], dark), grid).image for i in held])
        acc = np.mean(digits_model.logits(scans).argmax(1) == labels[held])
        assert acc >= acc_direct - 0.08, (dark, acc, acc_direct)  # measured 0.563 vs 0.616 on all 359


def test_framing_follows_the_models_training_digits(digits_model):
    """A "3" filling 70% of a square picture. builtin:digits trained on MNIST, whose digits sit in a
    20 x 20 box of their 28 x 28 frame, so `flatplay score` frames a picture that way for it (rows
    4-23: commands.score.framing). Its network frames the grid itself (arch compact-framed:
    flatnet.MnistFrame scales the ink's bounding box to 20 of 28 pixels), so the "3" reads as a "3"
    however it was registered: at its own size, MNIST's box, or stretched to the full height as
    scikit-learn's digits are (which the plain compact network before it read as an "8", p(3) 0.10)."""
    from flatplay.commands.score import framing
    from flatplay.registration import MNIST_FILL

    image = Image.new("L", (224, 224), 0)
    draw = ImageDraw.Draw(image)
    f = ImageFont.truetype(str(font("DejaVuSans.ttf")), int(224 * 0.7))
    left, top, right, bottom = draw.textbbox((0, 0), "3", font=f)
    draw.text(((224 - (right - left)) / 2 - left, (224 - (bottom - top)) / 2 - top), "3", fill=255, font=f)
    three = np.asarray(image)
    grid = grid_of(digits_model.meta)
    whole = register(three, max_objects=20)
    full = register(three, max_objects=20, fit=True)
    mnist = register(three, max_objects=20, fit=MNIST_FILL)
    assert framing(digits_model.meta) == MNIST_FILL
    assert digits_model.meta["architecture"]["arch"] == "compact-framed"
    assert whole.cells[:, 1].max() - whole.cells[:, 1].min() + 1 <= 17
    assert full.cells[:, 1].min() == 0 and full.cells[:, 1].max() == 27  # the full height
    assert mnist.cells[:, 1].min() >= 3 and mnist.cells[:, 1].max() <= 24  # MNIST's 20-row box
    for r in (whole, full, mnist):  # measured p(3) 0.946, 0.958, 0.837
        p = softmax(digits_model.logits(to_image(r, grid)[None]))[0]
        assert np.argmax(p) == 3 and p[3] > 0.6


def softmax(z):
    z = np.asarray(z, dtype=np.float64)
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def test_polarity_and_contrast_on_photo_like_pictures():
    """Ink on grey paper, chalk on a dark board, faint pencil: polarity read from the image and
    levels stretched, all register like the clean white-on-black digit."""
    clean = draw_digit("5", "DejaVuSans.ttf", dark_on_light=False)[..., 0] / 255.0
    rng = np.random.default_rng(0)
    reference = register(clean, fit=True, max_objects=20)
    for background, ink in ((0.62, 0.2), (0.3, 0.85), (0.92, 0.62)):
        photo = background + (ink - background) * clean + rng.normal(0, 0.01, clean.shape)
        photo = np.clip(photo, 0, 1)
        assert dark_on_light(photo) == (ink < background)
        reg = register(photo, invert="auto", fit=True, max_objects=20)
        assert reg.inverted == (ink < background)
        same = len(set(map(tuple, reg.cells.tolist())) & set(map(tuple, reference.cells.tolist())))
        assert same >= 17, (background, ink, same)  # measured 20 of 20 each
    assert not dark_on_light(np.zeros((10, 10)))             # uniform: nothing to invert
    assert fit_strokes(np.full((10, 10), 0.5), 28, 28).max() == 0  # and nothing to frame
    assert len(register(np.full((12, 9), 0.7), fit=True, invert="auto")) == 0


def test_fit_strokes_fills_the_height_and_centres():
    image = np.zeros((400, 300))
    image[50:150, 200:250] = 1.0  # a 100 x 50 bar off-centre
    out = fit_strokes(image, 224, 224)
    rows, cols = np.flatnonzero(out.max(1) > 0.5), np.flatnonzero(out.max(0) > 0.5)
    assert (rows[0], rows[-1]) == (0, 223)                   # the bar's height fills the frame
    assert cols[-1] - cols[0] + 1 == 112 and cols[0] == 56   # aspect 1:2 kept, centred
    wide = np.zeros((100, 400))
    wide[40:60, 10:390] = 1.0
    out = fit_strokes(wide, 224, 224)
    cols = np.flatnonzero(out.max(0) > 0.5)
    assert (cols[0], cols[-1]) == (0, 223)                   # a wide shape fills the width instead


def test_renders_of_the_grid_are_scored_as_they_are(digits_model, tmp_path, capsys):
    grid = grid_of(digits_model.meta)
    from flatplay.envs import make_core

    core = make_core("shapegrid", **grid)
    render = core.render(core.reset(np.random.default_rng(3), 1))[0]
    assert is_render(render, grid) and not is_render(render[:, ::-1][:, 3:-5], grid)
    drawn = register_to_grid(render, grid)
    assert drawn.registration is None and np.array_equal(drawn.image, render)
    Image.fromarray(render).save(tmp_path / "final.png")
    Image.fromarray(draw_digit("2", "DejaVuSerif.ttf", dark_on_light=True)).save(tmp_path / "two.png")
    assert cli(["score", "builtin:digits", str(tmp_path / "final.png"), str(tmp_path / "two.png"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    first, second = out["images"]
    np.testing.assert_allclose(list(first["probs"].values()), softmax(digits_model.logits(render[None]))[0], atol=1e-5)
    assert first["registration"]["as_is"] and second["registration"]["objects"] == 20
    assert cli(["score", "builtin:digits", str(tmp_path / "final.png"), str(tmp_path / "two.png")]) == 0
    table = capsys.readouterr().out
    assert "registered to the model's 28x28 grid" in table and "--no-register" in table
    assert "a grid render, as is" in table and "20 objects, inverted" in table


def test_register_then_score_gives_what_score_gives(digits_model, tmp_path, capsys, monkeypatch):
    """flatplay register's output (its default grid is the builtin model's) scores exactly as
    flatplay score's own registration of the picture."""
    monkeypatch.chdir(tmp_path)
    Image.fromarray(draw_digit("7", "DejaVuSans.ttf", dark_on_light=True)).save("seven.png")
    assert cli(["register", "seven.png"]) == 0
    assert "-> seven_registered.png" in capsys.readouterr().out
    assert cli(["score", "builtin:digits", "seven.png", "seven_registered.png", "--json"]) == 0
    a, b = json.loads(capsys.readouterr().out)["images"]
    assert a["probs"] == b["probs"] and b["registration"]["as_is"]


def test_models_without_a_grid_score_the_raw_image(tiny_clip_spec, tmp_path):
    Image.fromarray(draw_digit("1", "DejaVuSans.ttf", dark_on_light=True, width=64, height=64, px=50)).save(
        tmp_path / "one.png")
    result = score_images(tiny_clip_spec, [str(tmp_path / "one.png")], categories=["one", "two"])
    assert result["register"] is None and result["images"][0]["registration"] is None
    assert grid_of({"render": {"env": "tangram", "params": {}}}) is None and grid_of({}) is None
