import numpy as np
import open_clip
import pytest
import torch
from PIL import Image

from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers import EmbeddingScorer, Scorer, load_scorer
from flatplay.scorers import openclip as openclip_mod
from flatplay.scorers.checkpoint import save_export, scorer_metadata
from flatplay.scorers.flatnet import build_flatnet
from flatplay.scorers.openclip import unique_rows
from helpers_clip import register_tiny_clip_model, tiny_clip_cfg


def _images(n, size=64, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (n, size, size, 3), dtype=np.uint8)


# --- flatnet ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("arch, size, expected", [
    ("flatnet", 58, 95_835_914),     # the published 95.8 M: conv 320 + 18,496; FC 46656*2048+2048; ...
    ("flatnetlite", 58, 23_974_154),  # the published 23.9 M
    ("flatnet", 28, 19_158_794),
    ("compact", 28, 105_866),
    ("compact-half", 28, 26_698),    # conv 80 + 1,168; FC 784*32+32 = 25,120; 32*10+10 = 330
    ("compact-framed", 28, 105_866),  # compact behind MnistFrame, which has no parameters
])
def test_flatnet_parameter_counts(arch, size, expected):
    with torch.device("meta"):
        net = build_flatnet(arch, 10, size)
    assert sum(p.numel() for p in net.parameters()) == expected


def test_mnist_frame_scales_the_box_to_20_and_centres_the_ink_by_hand():
    from flatplay.scorers.flatnet import MnistFrame

    x = torch.full((1, 1, 28, 28), 1.0)            # light ground, two dark dots 10 apart on row 5
    x[0, 0, 5, 3] = x[0, 0, 5, 13] = -0.5
    y = MnistFrame()(x)[0, 0]
    # box 11 px -> scale 20 / 11; centre of mass (8, 5) -> (13.5, 13.5); dots land at
    # x = 13.5 -+ 5 * 20 / 11 = 4.409 and 22.591, y = 13.5: split over rows 13 and 14 and two columns
    s = 20 / 11
    u = [13.5 - 5 * s, 13.5 + 5 * s]
    expected = torch.full((28, 28), 1.0)
    for ux in u:
        c, f = int(np.floor(ux)), ux - np.floor(ux)
        for col, wx in ((c, 1 - f), (c + 1, f)):
            for row in (13, 14):
                expected[row, col] = 1.0 - 1.5 * wx * 0.5
    torch.testing.assert_close(y, expected)
    assert torch.isclose((1.0 - y).sum(), torch.tensor(3.0))  # the ink (2 x 1.5) is all there


def test_mnist_frame_ignores_where_and_how_large_a_creation_is():
    from flatplay.scorers.flatnet import MnistFrame

    rng = np.random.default_rng(0)
    cells = rng.choice(100, size=12, replace=False)
    small = torch.zeros(1, 1, 28, 28)
    small[0, 0, 2 + cells // 10, 3 + cells % 10] = 1.0     # light ink on dark, inside a 10 x 10 box
    moved = torch.roll(small, shifts=(9, 11), dims=(2, 3))  # the same dots 9 down, 11 right
    frame = MnistFrame()
    torch.testing.assert_close(frame(moved), frame(small))
    out = frame(small)
    ink = out[0, 0]
    ys, xs = torch.nonzero(ink > 1e-6, as_tuple=True)
    assert torch.isclose(ink.sum(), small.sum())                           # no ink lost
    com = torch.stack([(ink.sum(0) * torch.arange(28.)).sum(), (ink.sum(1) * torch.arange(28.)).sum()]) / ink.sum()
    torch.testing.assert_close(com, torch.tensor([13.5, 13.5]))            # centre of mass at the centre
    assert 18 <= max(xs.max() - xs.min(), ys.max() - ys.min()) <= 21       # the box now spans 20 px
    blank = torch.full((2, 1, 28, 28), 0.3)
    torch.testing.assert_close(frame(blank), blank)                        # no ink: unchanged


def test_compact_is_well_under_5_mb_and_gives_logits():
    net = build_flatnet()
    assert sum(p.numel() * p.element_size() for p in net.parameters()) < 5e6 / 10
    assert net(torch.zeros(4, 1, 28, 28)).shape == (4, 10)
    with pytest.raises(ConfigError, match="arch"):
        build_flatnet("resnet")


def test_flatnet_scorer_matches_the_network_and_chunks(tiny_flatnet_export):
    scorer = load_scorer(str(tiny_flatnet_export), batch_size=3)
    assert isinstance(scorer, Scorer) and not isinstance(scorer, EmbeddingScorer)
    assert scorer.categories == list("0123456789") and scorer.input_size == (28, 28)
    assert scorer.meta["render"]["env"] == "shapegrid"
    imgs = np.zeros((7, 224, 224, 3), np.uint8)
    imgs[:, 8:16, 8:16] = 255  # grid cell (row 1, col 1) on
    imgs[3:, 96:104, 40:48] = 255  # cell (row 12, col 5)
    grid = np.zeros((7, 1, 28, 28), np.float32)
    grid[:, 0, 1, 1] = 1.0
    grid[3:, 0, 12, 5] = 1.0
    with torch.no_grad():
        expected = scorer.net(torch.from_numpy((grid - 0.5) / 0.5)).numpy()
    got = scorer.logits(imgs)
    np.testing.assert_allclose(got, expected, atol=1e-5)
    np.testing.assert_allclose(load_scorer(str(tiny_flatnet_export), batch_size=256).logits(imgs), got, atol=1e-6)


def test_flatnet_refuses_prompts_and_other_classes(tiny_flatnet_export):
    with pytest.raises(ConfigError, match="prefix/suffix"):
        load_scorer(str(tiny_flatnet_export), prefix="a picture of ")
    with pytest.raises(ConfigError, match="categories"):
        load_scorer(str(tiny_flatnet_export), categories=["cat", "dog"])
    assert load_scorer(str(tiny_flatnet_export), categories=list("0123456789")).categories[3] == "3"


# --- CLIP through open_clip's local-dir format -----------------------------------------------------
def test_tiny_clip_scores_like_open_clip_itself(tiny_clip_spec):
    cats = ["dog", "cat", "house"]
    scorer = load_scorer(tiny_clip_spec, categories=cats, prefix="a picture of a ")
    assert isinstance(scorer, EmbeddingScorer) and scorer.input_size == (64, 64)
    assert scorer.logit_scale == pytest.approx(1 / 0.07, rel=1e-5)  # open_clip's initial logit scale
    path = tiny_clip_spec.split("local-dir:", 1)[1]
    model, _, stock = open_clip.create_model_and_transforms(f"local-dir:{path}")
    tokenizer = open_clip.get_tokenizer(f"local-dir:{path}")
    imgs = _images(4)
    with torch.no_grad():
        img = model.encode_image(torch.stack([stock(Image.fromarray(i)) for i in imgs]), normalize=True)
        txt = model.encode_text(tokenizer([f"a picture of a {c}" for c in cats]), normalize=True)
    expected = (model.logit_scale.exp() * img @ txt.T).detach().numpy()
    np.testing.assert_allclose(scorer.logits(imgs), expected, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(scorer.embed_images(imgs), axis=1), 1.0, atol=1e-5)


def test_identical_images_are_embedded_once_and_texts_cached(tiny_clip_spec):
    scorer = load_scorer(tiny_clip_spec, categories=["a", "b"], batch_size=2)
    rows_seen, texts_seen = [], []
    enc_i, enc_t = scorer.model.encode_image, scorer.model.encode_text
    scorer.model.encode_image = lambda x, **kw: rows_seen.append(len(x)) or enc_i(x, **kw)
    scorer.model.encode_text = lambda t, **kw: texts_seen.append(len(t)) or enc_t(t, **kw)
    base = _images(3, seed=5)
    batch = base[[0, 1, 0, 2, 1, 0, 0]]
    emb = scorer.embed_images(batch)
    assert sum(rows_seen) == 3 and max(rows_seen) <= 2  # 3 unique images, chunks of batch_size 2
    np.testing.assert_array_equal(emb[0], emb[2])
    np.testing.assert_allclose(emb[[0, 1, 3]], scorer.embed_images(base), atol=1e-6)
    scorer.logits(batch)
    scorer.logits(batch[:2])
    assert texts_seen == [2]  # the two prompts, encoded once


def test_unique_rows_never_merges_different_images():
    imgs = np.zeros((5, 2, 2, 3), np.uint8)
    imgs[1, 0, 0, 0] = 1
    imgs[3] = imgs[1]
    first, inverse = unique_rows(imgs)
    assert first.tolist() == [0, 1] and inverse.tolist() == [0, 1, 0, 1, 0]
    np.testing.assert_array_equal(imgs[first][inverse], imgs)


def test_renders_of_another_size_are_resized(tiny_clip_spec):
    scorer = load_scorer(tiny_clip_spec, categories=["a", "b"])
    big = np.repeat(np.repeat(_images(2, 32, seed=3), 4, axis=1), 4, axis=2)  # 128 px, blocky
    assert scorer.logits(big).shape == (2, 2)


def test_bf16_is_close_to_fp32(tiny_clip_spec):
    imgs = _images(3, seed=4)
    e32 = load_scorer(tiny_clip_spec).embed_images(imgs)
    e16 = load_scorer(tiny_clip_spec, precision="bf16").embed_images(imgs)
    assert e16.dtype == np.float32
    assert (e32 * e16).sum(1).min() > 0.98  # cosine between fp32 and bf16 embeddings


def test_finetuned_clip_export_loads_through_the_same_code(tiny_clip_spec, tmp_path):
    local = load_scorer(tiny_clip_spec, categories=["tree", "house"], prefix="a ")
    meta = scorer_metadata("openclip", {"model_name": "tiny", "model_cfg": tiny_clip_cfg()}, ["tree", "house"],
                         normalization={"mean": list(local.mean), "std": list(local.std)}, prompts={"prefix": "a "})
    path = save_export(tmp_path / "clip.safetensors", local.model.state_dict(), meta)
    scorer = load_scorer(str(path))
    assert scorer.categories == ["tree", "house"] and scorer.prompts == ["a tree", "a house"]
    imgs = _images(3, seed=6)
    np.testing.assert_allclose(scorer.logits(imgs), local.logits(imgs), atol=1e-5)


def test_weights_file_spec_and_pickle_refusal(tiny_clip_spec, tmp_path):
    name = register_tiny_clip_model(tmp_path)
    weights = tiny_clip_spec.split("local-dir:", 1)[1] + "/open_clip_model.safetensors"
    a = load_scorer(f"openclip:{name}:{weights}", categories=["x", "y"])
    b = load_scorer(tiny_clip_spec, categories=["x", "y"])
    imgs = _images(2, seed=7)
    np.testing.assert_allclose(a.logits(imgs), b.logits(imgs), atol=1e-5)
    marker = tmp_path / "marker"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    torch.save({"state_dict": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(FlatplayError, match="refused"):
        load_scorer(f"openclip:{name}:{tmp_path / 'evil.pt'}")
    assert not marker.exists()


def test_offline_tag_fails_with_a_clear_message(monkeypatch):
    monkeypatch.setattr(openclip_mod, "cached_tag_file", lambda model, tag: None)
    monkeypatch.delenv("FLATPLAY_DOWNLOAD", raising=False)
    monkeypatch.setattr(open_clip, "create_model", lambda *a, **k: pytest.fail("must not try to download"))
    with pytest.raises(FlatplayError, match="no weights for ViT-L-14:openai are cached here and nothing can be "
                                            "downloaded; pass a local weights file"):
        load_scorer("openclip:ViT-L-14:openai")


@pytest.mark.parametrize("spec, message", [
    ("openclip:ViT-B-32", "openclip:MODEL:PRETRAINED"),
    ("openclip:NoSuchModel:random", "unknown open_clip model"),
    ("openclip:ViT-B-32:not_a_tag", "neither a file nor an open_clip tag"),
    ("openclip:ViT-B-32:/no/such/weights.pt", "does not exist"),
    ("openclip:local-dir:/no/such/dir", "not an open_clip local-dir"),
    ("builtin:no_such_model", "no builtin model"),
    ("missing.ckpt", "does not exist"),
    ("what-is-this", "cannot read spec"),
])
def test_bad_specs_fail_in_one_line(spec, message):
    with pytest.raises(FlatplayError, match=message) as err:
        load_scorer(spec)
    assert "\n" not in str(err.value)


def test_bad_options(tiny_clip_spec):
    with pytest.raises(ConfigError, match="precision"):
        load_scorer(tiny_clip_spec, precision="fp8")
    with pytest.raises(ConfigError, match="batch_size"):
        load_scorer(tiny_clip_spec, batch_size=0)
    with pytest.raises(ConfigError, match="device"):
        load_scorer(tiny_clip_spec, device="tpu:x")
    with pytest.raises(ConfigError, match="categories"):
        load_scorer(tiny_clip_spec).logits(_images(1))
