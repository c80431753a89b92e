"""flatplay.images.read_image: every kind of file to the expected pixels (values worked out by hand)."""

import cv2
import numpy as np
import pytest
from PIL import Image

from flatplay.errors import ConfigError, FlatplayError
from flatplay.images import read_image


def _both(path):
    return read_image(path, "rgb"), read_image(path, "grey")


def test_grey_and_rgb_8_bit(tmp_path):
    grey = np.array([[0, 1, 127], [128, 254, 255]], np.uint8)
    Image.fromarray(grey, "L").save(tmp_path / "g.png")
    rgb, g = _both(tmp_path / "g.png")
    assert rgb.dtype == np.uint8 and rgb.shape == (2, 3, 3) and g.shape == (2, 3)
    assert np.array_equal(g, grey) and np.array_equal(rgb, np.repeat(grey[..., None], 3, axis=-1))

    colour = np.array([[[10, 20, 31], [255, 0, 0]]], np.uint8)
    Image.fromarray(colour, "RGB").save(tmp_path / "c.png")
    rgb, g = _both(tmp_path / "c.png")
    assert np.array_equal(rgb, colour)
    assert g.tolist() == [[20, 85]]  # (10 + 20 + 31) / 3 = 20.33; 255 / 3 = 85

    Image.new("1", (3, 1), 1).save(tmp_path / "b.png")
    assert read_image(tmp_path / "b.png", "grey").tolist() == [[255, 255, 255]]


def test_alpha_is_composited_on_white(tmp_path):
    rgba = np.array([[[0, 0, 0, 128], [255, 0, 0, 128], [9, 99, 199, 255], [9, 99, 199, 0]]], np.uint8)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    rgb, g = _both(tmp_path / "a.png")
    # c' = c a / 255 + 255 (1 - a / 255): black at a = 128 -> 127; red -> (255, 127, 127); opaque
    # keeps its colour; fully transparent is white
    assert rgb.tolist() == [[[127, 127, 127], [255, 127, 127], [9, 99, 199], [255, 255, 255]]]
    assert g.tolist() == [[127, 170, 102, 255]]  # (255 + 127 + 127) / 3 = 169.67; (9 + 99 + 199) / 3 = 102.33

    la = np.array([[[200, 128], [10, 255]]], np.uint8)
    Image.fromarray(la, "LA").save(tmp_path / "la.png")
    assert read_image(tmp_path / "la.png", "grey").tolist() == [[227, 10]]  # 200 * 128/255 + 127 = 227.4


def test_16_bit_is_scaled_by_the_type_range_not_by_the_values(tmp_path):
    # the brightest value is 32768: scaling by the image's maximum would make it 255
    grey = np.array([[32768, 257, 128, 0]], np.uint16)
    assert cv2.imwrite(str(tmp_path / "g16.png"), grey)
    assert read_image(tmp_path / "g16.png", "grey").tolist() == [[128, 1, 0, 0]]  # 32768 * 255/65535 = 127.5002
    grey[0, 0] = 65535
    assert cv2.imwrite(str(tmp_path / "g16.png"), grey)
    assert read_image(tmp_path / "g16.png", "rgb")[0, :2].tolist() == [[255] * 3, [1] * 3]

    rgb = np.array([[[65535, 32768, 255], [0, 257, 65535]]], np.uint16)
    assert cv2.imwrite(str(tmp_path / "c16.png"), rgb[..., ::-1])  # OpenCV writes BGR
    # 255 -> 0.99 -> 1 (a reader keeping only the high byte, as Pillow does for colour, gives 0)
    assert read_image(tmp_path / "c16.png").tolist() == [[[255, 128, 1], [0, 1, 255]]]

    rgba = np.array([[[0, 0, 0, 32768], [65535, 0, 0, 0]]], np.uint16)
    assert cv2.imwrite(str(tmp_path / "a16.png"), rgba[..., [2, 1, 0, 3]])
    # black at alpha 32768/65535 over white: 255 * (1 - 0.500008) = 127.498 -> 127; alpha 0 -> white
    assert read_image(tmp_path / "a16.png").tolist() == [[[127] * 3, [255] * 3]]


def _palette_image(indices, palette):
    im = Image.new("P", (len(indices), 1))
    im.putpalette([v for rgb in palette for v in rgb] + [0] * (768 - 3 * len(palette)))
    im.putdata(indices)
    return im


def test_palette_png_and_gif(tmp_path):
    palette = [(255, 0, 0), (0, 0, 255), (0, 200, 0)]
    _palette_image([0, 1, 2], palette).save(tmp_path / "p.png")
    assert read_image(tmp_path / "p.png").tolist() == [[[255, 0, 0], [0, 0, 255], [0, 200, 0]]]
    _palette_image([0, 1, 2], palette).save(tmp_path / "t.png", transparency=1)  # index 1 transparent
    assert read_image(tmp_path / "t.png").tolist() == [[[255, 0, 0], [255, 255, 255], [0, 200, 0]]]

    _palette_image([2, 0, 1], palette).save(tmp_path / "p.gif")
    rgb, g = _both(tmp_path / "p.gif")
    assert rgb.tolist() == [[[0, 200, 0], [255, 0, 0], [0, 0, 255]]] and g.tolist() == [[67, 85, 85]]
    first, second = _palette_image([0, 0, 0], palette), _palette_image([1, 1, 1], palette)
    first.save(tmp_path / "anim.gif", save_all=True, append_images=[second])
    assert read_image(tmp_path / "anim.gif").tolist() == [[[255, 0, 0]] * 3]  # the first frame


def test_jpeg_is_read_as_shown(tmp_path):
    flat = np.full((16, 24, 3), (200, 100, 50), np.uint8)
    Image.fromarray(flat).save(tmp_path / "f.jpg", quality=95)
    got = read_image(tmp_path / "f.jpg")
    assert got.shape == (16, 24, 3) and np.abs(got.astype(int) - flat).max() <= 3  # lossy, but close
    exif = Image.Exif()
    exif[0x0112] = 6  # EXIF orientation: rotate 90 degrees clockwise to view
    Image.fromarray(flat).save(tmp_path / "r.jpg", exif=exif)
    assert read_image(tmp_path / "r.jpg").shape == (24, 16, 3)


def test_unreadable_files_are_one_line_errors(tmp_path):
    with pytest.raises(FlatplayError, match=r"^IMAGE: image file .*missing.png' does not exist$"):
        read_image(tmp_path / "missing.png", what="IMAGE")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(FlatplayError, match="^image: image file .*junk.png' could not be read as an image") as e:
        read_image(tmp_path / "junk.png")
    assert "\n" not in str(e.value)
    Image.fromarray(np.zeros((32, 32, 3), np.uint8)).save(tmp_path / "whole.png")
    (tmp_path / "cut.png").write_bytes((tmp_path / "whole.png").read_bytes()[:60])
    with pytest.raises(FlatplayError, match="could not be read as an image"):
        read_image(tmp_path / "cut.png")
    with pytest.raises(ConfigError, match="mode"):
        read_image(tmp_path / "whole.png", mode="bgr")


def test_register_score_and_the_image_baseline_read_files_the_same_way(tmp_path):
    from flatplay.registration import register
    from flatplay.rewards.semantics import load_image

    rgba = np.zeros((16, 16, 4), np.uint8)
    rgba[4:12, 6:10] = (255, 255, 255, 255)  # an opaque white bar on a transparent background ...
    Image.fromarray(rgba, "RGBA").save(tmp_path / "bar.png")
    composited = read_image(tmp_path / "bar.png")
    assert composited.min() == 255  # ... is white on white once composited
    assert np.array_equal(load_image(tmp_path / "bar.png"), composited)
    reg = register(tmp_path / "bar.png", width=4, height=4, size=4, invert=True)
    assert len(reg) == 0 and len(register(composited, width=4, height=4, size=4, invert=True)) == 0
