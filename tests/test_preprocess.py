import cv2
import numpy as np
import open_clip
import pytest
import torch
from PIL import Image

from flatplay.errors import ConfigError
from flatplay.scorers.preprocess import center_crop_offsets, resized_shape, to_clip_tensor, to_flatnet_tensor

MEAN, STD = open_clip.OPENAI_DATASET_MEAN, open_clip.OPENAI_DATASET_STD
# One uint8 grey level after normalisation: the tolerance against open_clip's PIL pipeline.
ONE_LEVEL = 1.0 / (255.0 * min(STD)) + 1e-5


def _test_images(shape, seed=0):
    """Noise, a smooth random walk and a hard-edged rectangle: the cases where resizers differ."""
    rng = np.random.default_rng(seed)
    h, w = shape
    noise = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    smooth = np.clip(np.cumsum(rng.integers(-8, 9, (h, w, 3)), axis=0) + 128, 0, 255).astype(np.uint8)
    edge = np.zeros((h, w, 3), np.uint8)
    edge[h // 4:h // 2, w // 3:] = 255
    return np.stack([noise, smooth, edge])


def test_no_resize_is_the_plain_normalisation():
    img = np.zeros((1, 4, 4, 3), np.uint8)
    img[0, 0, 0] = (255, 0, 128)
    x = to_clip_tensor(img, 4, MEAN, STD)
    assert x.shape == (1, 3, 4, 4) and x.dtype == torch.float32
    # hand-computed: (1 - 0.48145466) / 0.26862954, (0 - 0.4578275) / 0.26130258, (128/255 - 0.40821073) / 0.27577711
    assert x[0, :, 0, 0].tolist() == pytest.approx([1.930336, -1.752099, 0.339939], abs=1e-5)
    assert x[0, 0, 1, 1].item() == pytest.approx(-0.48145466 / 0.26862954, abs=1e-6)


@pytest.mark.parametrize("shape", [(64, 64), (100, 80), (50, 70), (30, 30), (225, 300)])
def test_agrees_with_open_clip_preprocess_within_one_grey_level(shape):
    imgs = _test_images(shape)
    stock = open_clip.image_transform(64, is_train=False, mean=MEAN, std=STD)
    ref = torch.stack([stock(Image.fromarray(im)) for im in imgs])
    ours = to_clip_tensor(imgs, 64, MEAN, STD)
    assert ours.shape == ref.shape == (3, 3, 64, 64)
    diff = (ours - ref).abs()
    assert diff.max().item() <= ONE_LEVEL
    assert (diff > 1e-4).float().mean().item() < 0.01  # off-by-one roundings are rare


def test_resize_rules_match_torchvision():
    assert resized_shape(100, 80, 64) == (80, 64)  # shorter side (w=80) -> 64, h = int(64 * 100 / 80)
    assert resized_shape(225, 300, 64) == (64, 85)  # int(64 * 300 / 225) = 85
    assert center_crop_offsets(85, 64, 64, 64) == (10, 0)  # round(21 / 2) = 10 (banker's rounding)
    assert center_crop_offsets(64, 85, 64, 64) == (0, 10)


def test_flatnet_input_is_the_mean_of_each_grid_cell():
    rng = np.random.default_rng(1)
    cells = rng.integers(0, 256, (2, 28, 28)).astype(np.uint8)
    render = np.repeat(np.repeat(cells, 8, axis=1), 8, axis=2)[..., None].repeat(3, axis=-1)  # 224 px
    x = to_flatnet_tensor(render, 28, [0.5], [0.5])
    assert x.shape == (2, 1, 28, 28)
    np.testing.assert_allclose(x[:, 0].numpy(), (cells / 255.0 - 0.5) / 0.5, atol=1e-6)


@pytest.mark.parametrize("size", [(224, 224), (50, 50), (61, 45)])
def test_flatnet_resize_is_opencv_inter_area(size):
    img = _test_images(size, seed=2)
    grey = img.astype(np.float32).mean(-1)
    expected = np.stack([cv2.resize(g, (28, 28), interpolation=cv2.INTER_AREA) for g in grey]) / 255.0
    got = to_flatnet_tensor(img, 28, [0.0], [1.0])[:, 0].numpy()
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_bad_inputs_name_the_problem():
    with pytest.raises(ConfigError, match="uint8"):
        to_clip_tensor(np.zeros((1, 8, 8, 3), np.float32), 8, MEAN, STD)
    with pytest.raises(ConfigError, match=r"\[N, h, w, 3\]"):
        to_clip_tensor(np.zeros((1, 8, 8, 4), np.uint8), 8, MEAN, STD)
    with pytest.raises(ConfigError, match="mean/std"):
        to_flatnet_tensor(np.zeros((1, 8, 8, 3), np.uint8), 8, [0.1, 0.2], [1.0, 1.0])


@pytest.mark.parametrize("shape", [(100, 80), (30, 30), (225, 300)])
def test_float_resize_path_for_gpus_agrees_with_pil_too(shape):
    from flatplay.scorers.preprocess import _resize_like_pil

    imgs = _test_images(shape, seed=3)
    new_h, new_w = resized_shape(*shape, 64)
    ours = _resize_like_pil(torch.from_numpy(imgs).permute(0, 3, 1, 2).float(), new_h, new_w, "bicubic")
    pil = np.stack([np.asarray(Image.fromarray(im).resize((new_w, new_h), Image.BICUBIC)) for im in imgs])
    assert np.abs(ours.permute(0, 2, 3, 1).numpy() - pil).max() <= 1.0


@pytest.mark.parametrize("shape,size", [((224, 224), 28), ((224, 224), 224), ((56, 84), 28), ((8, 8), 4)])
@pytest.mark.parametrize("mean,std", [([0.5], [0.5]), ([0.0], [1.0]), ([0.1307], [0.3081])])
def test_flatnet_integer_fast_path_equals_the_float_path(shape, size, mean, std):
    from flatplay.scorers.preprocess import _to_flatnet_tensor_float

    imgs = _test_images(shape, seed=3)  # three different channels per pixel: not only grey renders
    out_h, out_w = size, (size * shape[1]) // shape[0]
    fast = to_flatnet_tensor(imgs, (out_h, out_w), mean, std)
    slow = _to_flatnet_tensor_float(torch.from_numpy(imgs), out_h, out_w, mean, std, torch.device("cpu"))
    assert fast.shape == slow.shape == (3, 1, out_h, out_w) and fast.dtype == torch.float32
    np.testing.assert_allclose(fast.numpy(), slow.numpy(), rtol=0, atol=2e-6)


def test_flatnet_fast_path_on_shapegrid_renders_is_the_cell_coverage():
    from flatplay.envs import make_core

    core = make_core("shapegrid")
    states = core.reset(np.random.default_rng(0), 64)
    imgs = core.render(states)
    fast = to_flatnet_tensor(imgs, 28, [0.5], [0.5])
    sprite = core._make_sprite()
    cover = np.zeros((64, 28, 28))
    cells = core.cells(states).astype(int)
    for i in range(64):
        cover[i, cells[i, :, 1], cells[i, :, 0]] = sprite.mean()
    expected = ((1.0 - cover) - 0.5) / 0.5  # inverted: black objects on white
    np.testing.assert_allclose(fast[:, 0].numpy(), expected, atol=1e-6)
    grey = imgs[..., 0]  # [N, h, w] grey input takes the same path
    np.testing.assert_allclose(to_flatnet_tensor(grey, 28, [0.5], [0.5]).numpy(), fast.numpy(), atol=0)


# --- the content crop (issue 20): the model's window follows the pieces ------------------------------
def test_content_boxes_by_hand():
    from flatplay.scorers.preprocess import content_boxes

    images = np.full((3, 100, 100, 3), 255, np.uint8)
    images[0, 40:50, 20:40] = 0          # a 20 x 10 block: box centred on it, side max(50, 1.2 * 20)
    images[1, 0:100, 45:55, 1] = 10      # a full-height bar: side 1.2 * 100 = 120, reaching outside
    boxes = content_boxes(images, min_side=0.5, margin=0.1)
    assert boxes[0].tolist() == [5, 20, 55, 70]       # centre (29.5, 44.5) -> [5, 55) x [20, 70)
    assert boxes[1].tolist() == [-10, -10, 110, 110]
    assert boxes[2].tolist() == [0, 0, 100, 100]      # nothing drawn: the whole image


def test_content_crop_is_translation_invariant_and_pads_with_the_background():
    from flatplay.scorers.preprocess import content_crop

    img = np.full((2, 224, 224, 3), 255, np.uint8)
    cv2.fillConvexPoly(img[0], np.array([[30, 30], [70, 30], [30, 90]]), (200, 10, 10))
    img[1] = np.roll(img[0], (100, 90), axis=(0, 1))  # the same drawing elsewhere
    a, b = content_crop(img, 64, min_side=0.5, margin=0.1)
    assert a.shape == (64, 64, 3) and np.array_equal(a, b)
    edge = np.full((1, 224, 224, 3), 255, np.uint8)
    edge[0, 0:20, 0:20] = 0  # in the corner: the window reaches outside, which is white
    out = content_crop(edge, 64, min_side=0.5, margin=0.1)[0]
    assert (out[0, 0] == 255).all() and (out[32, 32] == 0).all()


def test_bad_crop_specs_are_one_line():
    from flatplay.scorers.preprocess import check_crop

    assert check_crop(None) is None
    assert check_crop({"min_side": 1, "margin": 0}) == {"min_side": 1.0, "margin": 0.0}
    for bad in ({"min_side": 0, "margin": 0.1}, {"min_side": 0.5}, {"min_side": 0.5, "margin": -1}, [0.5, 0.1], "x"):
        with pytest.raises(ConfigError, match="min_side"):
            check_crop(bad)


def test_a_cropping_clip_checkpoint_scores_what_it_trained_on(tmp_path):
    """Metadata ``crop`` travels with the weights: the scorer crops exactly as the DataModule did."""
    from flatplay.scorers import load_scorer
    from flatplay.scorers.preprocess import content_crop
    from helpers_clip import make_tiny_clip_dir
    from train.datamodules import ClipRendersDataModule
    from train.clip_module import ClipFinetuneModule
    from flatplay.scorers.checkpoint import save_export

    spec = make_tiny_clip_dir(tmp_path / "clip", image_size=32)
    dm = ClipRendersDataModule(labelled="figures", env="tangram", random_size=4, val_random=2, image_size=32,
                               figure_augmentations=1, crop={"min_side": 0.5, "margin": 0.1})
    module = ClipFinetuneModule(model=spec, prefix="a tangram of a ")
    module.categories, module.render, module.crop = dm.categories, dm.metadata()["render"], dm.metadata()["crop"]
    path = save_export(tmp_path / "m.safetensors", module.net.state_dict(), module.scorer_metadata())
    scorer = load_scorer(str(path))
    assert scorer.meta["crop"] == {"min_side": 0.5, "margin": 0.1}
    renders = dm.core.render(dm.core.reset(np.random.default_rng(0), 3))
    cropped = content_crop(renders, 32, 0.5, 0.1)
    assert np.array_equal(dm._resize(renders), cropped)  # training's input ...
    plain = load_scorer(str(path))
    plain.crop = None  # ... fed to the same weights without a crop of their own
    assert np.array_equal(scorer.embed_images(renders, dedupe=False), plain.embed_images(cropped, dedupe=False))
