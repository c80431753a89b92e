"""``flatplay register IMAGE`` (issue 16): writes its result by default and says where, caps at the
env's object count, documents every option, spells options like the other commands."""

import argparse

import cv2
import numpy as np
import pytest
from PIL import Image

from flatplay.cli import main as cli
from flatplay.envs.shapegrid import ShapeGridParams
from flatplay.commands.register import build_parser
from flatplay.registration import register


def black_on_white_eight(path):
    """A thick "8" of two rings, black on white, 300 x 400 px."""
    image = np.full((400, 300), 255, np.uint8)
    cv2.circle(image, (150, 130), 70, 0, 18)
    cv2.circle(image, (150, 270), 80, 0, 18)
    Image.fromarray(image).save(path)
    return image


def test_default_writes_the_render_here_and_says_where(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in").mkdir()
    black_on_white_eight(tmp_path / "in" / "eight.png")
    assert cli(["register", "in/eight.png", "--npz", "cells.npz"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == ("20 objects on a 28x28 grid (dark strokes on light (detected): inverted; strokes fitted "
                           "to the grid; at most 20 objects) -> eight_registered.png and cells.npz")
    drawn = cv2.imread("eight_registered.png")
    assert drawn.shape == (224, 224, 3)
    cells = np.load("cells.npz")["cells"]
    assert len(cells) == ShapeGridParams().n_pixels  # capped at the env's object count
    np.testing.assert_array_equal(register(drawn, invert=True).cells, cells)  # the PNG holds exactly those cells
    assert cells[:, 1].min() == 4 and cells[:, 1].max() == 23  # fitted into MNIST's 20-row box (builtin:digits' framing)


def test_caps_polarity_framing_and_the_old_spellings(tmp_path, capsys):
    src = tmp_path / "eight.png"
    black_on_white_eight(src)
    out = tmp_path / "r.png"
    npz = tmp_path / "r.npz"

    def cells(*options):
        assert cli(["register", str(src), "--out", str(out), "--npz", str(npz), *options]) == 0
        capsys.readouterr()
        return np.load(npz)["cells"]

    assert len(cells("--max-objects", "0")) > 100            # no cap: every cell the strokes touch
    assert len(cells("--max-objects", "7")) == 7
    np.testing.assert_array_equal(cells("--max_objects", "7"), cells("--max-objects", "7"))  # hidden alias
    np.testing.assert_array_equal(cells("--threshold_ratio", "0.5"), cells("--threshold-ratio", "0.5"))
    auto = cells()
    np.testing.assert_array_equal(cells("--invert"), auto)
    np.testing.assert_array_equal(cells("--polarity", "dark-on-light"), auto)
    assert len(cells("--polarity", "light-on-dark", "--no-fit", "--max-objects", "0")) > 500  # the paper is the stroke
    kept = cells("--no-fit")
    assert kept[:, 1].min() > 0 and kept[:, 1].max() < 27   # the picture's own margins stay
    np.testing.assert_array_equal(cells("--scorer", "builtin:digits"), auto)  # the builtin model's grid is the default
    small = cells("--width", "14", "--height", "14", "--size", "4", "--max-objects", "5")
    assert len(small) == 5 and small.max() < 14 and cv2.imread(str(out)).shape == (56, 56, 3)


def test_every_option_has_help_and_dashes():
    parser = build_parser()
    shown = [a for a in parser._actions if a.help != argparse.SUPPRESS and a.option_strings]
    assert all(a.help for a in shown)
    for action in shown:
        for option in action.option_strings:
            assert "_" not in option, option
    text = parser.format_help()
    assert "--max-objects" in text and "--threshold-ratio" in text
    assert "--max_objects" not in text and "--threshold_ratio" not in text


@pytest.mark.parametrize("args, message", [
    (["--max-objects", "-1"], "--max-objects must be >= 0"),
    (["--threshold-ratio", "1.5"], "threshold_ratio must lie in [0, 1)"),
    (["--out", "DIR"], "is a folder"),
    (["--width", "0"], "--width must be a positive integer"),
    (["--polarity", "sideways"], "invalid choice"),
])
def test_mistakes_are_one_line(tmp_path, capsys, args, message):
    src = tmp_path / "eight.png"
    black_on_white_eight(src)
    args = [str(tmp_path) if a == "DIR" else a for a in args]
    assert cli(["register", str(src), "--out", str(tmp_path / "x.png"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_scorer_without_a_grid_is_refused(tiny_clip_spec, tmp_path, capsys):
    src = tmp_path / "eight.png"
    black_on_white_eight(src)
    assert cli(["register", str(src), "--scorer", tiny_clip_spec]) == 2
    assert "was not trained on ShapeGridWorld renders" in capsys.readouterr().err
