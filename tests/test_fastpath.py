"""The fast paths of issue 15 give what the slow paths give: exactly where promised (the grid
flatnet reading states, the integer RaIR, the reordered flatnet layers, the overlapped reward), to
float tolerance where the arithmetic differs (a CLIP batch that is not deduplicated)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flatplay.envs import make_core
from flatplay.envs.shapegrid import ShapeGridCore
from flatplay.errors import ConfigError, FlatplayError
from flatplay.rewards import Regularity, SemanticsReward, TotalReward, Weighted
from flatplay.rewards import regularity as R
from flatplay.scorers import load_scorer
from flatplay.scorers.checkpoint import save_export, scorer_metadata
from flatplay.scorers.device import (CPU_BATCH, Runner, auto_batch_size, check_batch_size, resolve_batch_size)
from flatplay.scorers.flatnet import build_flatnet, inference_order
from flatplay.scorers.openclip import fingerprints, unique_rows
from flatplay.scorers.preprocess import FlatnetLevels, block_sums, flatnet_input_from_sums
from helpers_clip import make_tiny_flatnet_export


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _divisors(n):
    return [d for d in range(1, n + 1) if n % d == 0]


# --- the env core gives the block sums of its render --------------------------------------------
@pytest.mark.parametrize("params", [
    {},                                                                 # the default 28 x 28 grid of 8 px circles
    {"size": 7, "color": True, "invert": False, "width": 10, "height": 6, "n_pixels": 5},
    {"size": 6, "shape": "square", "color": True, "width": 5, "height": 9, "n_pixels": 4},
    {"size": 5, "invert": False, "width": 4, "height": 4, "n_pixels": 3},
])
def test_block_sums_from_states_equal_the_sums_of_the_render(params):
    core = ShapeGridCore(**params)
    states = core.reset(np.random.default_rng(0), 9)
    images = core.render(states)
    h, w = images.shape[1:3]
    blocks = [(kh, kw) for kh in _divisors(h) for kw in _divisors(w)]
    if not params:  # 224 x 224: every divisor pair would be 81 cases; these cover cells, sub-cells, super-cells
        blocks = [(8, 8), (4, 4), (16, 16), (1, 1), (224, 224), (7, 32), (56, 8)]
    for kh, kw in blocks:
        np.testing.assert_array_equal(core.block_sums(states, kh, kw), block_sums(images, kh, kw), err_msg=f"{kh}x{kw}")


def test_block_sums_by_hand_and_refusals():
    core = ShapeGridCore(width=2, height=1, n_pixels=1, size=2, shape="square")  # black square on white
    state = core.state_from_cells(np.array([[1, 0]]))
    # cell (0, 0) is white: 4 pixels * 3 channels * 255; cell (1, 0) is black: 0
    np.testing.assert_array_equal(core.block_sums(state, 2, 2), [[3060, 0]])
    np.testing.assert_array_equal(core.block_sums(state, 2, 4), [[3060]])
    with pytest.raises(ConfigError, match="kh must be a positive divisor"):
        core.block_sums(state, 3, 2)


# --- the flatnet reads states on the grid --------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_flatnet(tmp_path_factory):
    return str(make_tiny_flatnet_export(tmp_path_factory.mktemp("fast") / "tiny.safetensors"))


@pytest.mark.parametrize("batch_size", [3, 256])
def test_grid_flatnet_scores_states_exactly_as_their_renders(tiny_flatnet, batch_size):
    for spec in (tiny_flatnet, "builtin:digits"):
        scorer = load_scorer(spec, batch_size=batch_size)
        core = make_core("shapegrid")
        states = core.reset(np.random.default_rng(1), 37)
        fast = scorer.state_logits(core)
        assert fast is not None
        assert _same_bits(fast(states), scorer.logits(core.render(states)))
        assert fast(states[:0]).shape == (0, 10)


def test_states_logits_reads_states_where_it_can_and_renders_in_chunks_where_not():
    """flatplay.scorers.base.states_logits: the flatnet's state path (bit for bit its renders'
    logits); a scorer without one (a wrapper hiding it) is given the renders, chunk by chunk."""
    from flatplay.scorers.base import state_reader, states_logits

    scorer, core = load_scorer("builtin:digits"), make_core("shapegrid")
    states = core.reset(np.random.default_rng(2), 11)
    want = scorer.logits(core.render(states))
    assert state_reader(scorer, core) is not None
    assert _same_bits(states_logits(scorer, core, states), want)

    class RendersOnly:
        categories, calls = scorer.categories, []

        def logits(self, images):
            self.calls.append(len(images))
            return scorer.logits(images)

    plain = RendersOnly()
    assert state_reader(plain, core) is None
    # batches of 4 instead of 11: the same numbers to float tolerance (a conv's sums depend on the batch)
    np.testing.assert_allclose(states_logits(plain, core, states, chunk=4), want, rtol=1e-5, atol=1e-6)
    assert plain.calls == [4, 4, 3]


def _flatnet_export(path, input_size, core, arch="compact"):
    torch.manual_seed(0)
    meta = scorer_metadata("flatnet", {"arch": arch, "input_size": input_size, "num_classes": 3},
                           ["a", "b", "c"], normalization={"mean": [0.3], "std": [0.7]},
                           render={"env": "shapegrid", "params": core.params_dict()})
    return str(save_export(path, build_flatnet(arch, 3, input_size).state_dict(), meta))


def test_framed_flatnet_state_path_equals_its_render_path_and_ignores_a_shift(tmp_path):
    core = make_core("shapegrid")
    scorer = load_scorer(_flatnet_export(tmp_path / "f.safetensors", 28, core, arch="compact-framed"))
    states = core.reset(np.random.default_rng(3), 9)
    assert _same_bits(scorer.state_logits(core)(states), scorer.logits(core.render(states)))
    xy = states[:, :40].reshape(9, 20, 2)
    moved = states.copy()  # every creation moved so that its top-left lit cell is at (0, 0)
    moved[:, :40] = (xy - xy.min(1, keepdims=True)).reshape(9, 40)
    np.testing.assert_allclose(scorer.state_logits(core)(moved), scorer.state_logits(core)(states), atol=1e-5)


@pytest.mark.parametrize("input_size", [56, 14, 8])  # half cells, two cells, 28-px blocks of a 224 px render
def test_state_path_for_inputs_that_are_not_the_grid(tmp_path, input_size):
    core = make_core("shapegrid", color=True)
    scorer = load_scorer(_flatnet_export(tmp_path / "f.safetensors", input_size, core))
    states = core.reset(np.random.default_rng(2), 11)
    assert _same_bits(scorer.state_logits(core)(states), scorer.logits(core.render(states)))


def test_no_state_path_where_the_render_would_be_resized_or_the_core_cannot_sum(tmp_path):
    core = make_core("shapegrid")
    assert load_scorer(_flatnet_export(tmp_path / "f.safetensors", 30, core)).state_logits(core) is None  # 224 % 30
    assert load_scorer(_flatnet_export(tmp_path / "g.safetensors", 28, core)).state_logits(make_core("tangram")) is None


def test_level_table_equals_the_normalisation_formula():
    sums = np.random.default_rng(3).integers(0, 3 * 255 * 64 + 1, size=(5, 28, 28))
    levels = FlatnetLevels(8, 8, [0.5], [0.5])
    assert _same_bits(levels(sums).numpy(), flatnet_input_from_sums(sums, 8, 8, [0.5], [0.5]).numpy())
    # (sum / (3 * 64 * 255) - 0.5) / 0.5 by hand: all white -> 1, all black -> -1
    assert levels(np.array([[[3 * 64 * 255, 0]]])).numpy().tolist() == [[[[1.0, -1.0]]]]


def test_relu_after_the_pool_is_the_same_network():
    for arch, size in (("compact", 28), ("flatnet", 28)):
        torch.manual_seed(0)
        net = build_flatnet(arch, 10, size).eval()
        moved = inference_order(net)
        kinds = [type(m).__name__ for m in moved]
        last_relu = max(i for i, k in enumerate(kinds[:6]) if k == "ReLU")
        assert "MaxPool2d" in kinds and kinds.index("MaxPool2d") < last_relu
        x = torch.randn(17, 1, size, size) * 3
        with torch.no_grad():
            assert torch.equal(moved(x), net(x))


# --- semantics and (2.29) with the state path ----------------------------------------------------
def test_semantics_needs_no_images_once_bound_and_gives_the_same_record(tiny_flatnet):
    core = make_core("shapegrid")
    states = core.reset(np.random.default_rng(4), 25)
    bound, unbound = (SemanticsReward(load_scorer(tiny_flatnet), tau=1.0) for _ in range(2))
    bound.bind(core)
    assert not bound.needs_images and unbound.needs_images
    fast, slow = bound.evaluate(states, None), unbound.evaluate(states, core.render(states))
    assert set(fast) == set(slow) and all(_same_bits(fast[k], slow[k]) for k in fast)
    with pytest.raises(FlatplayError, match="needs images"):
        unbound.evaluate(states, None)
    sheared = SemanticsReward(load_scorer(tiny_flatnet), image_operation="shear")
    sheared.bind(core)
    assert sheared.needs_images  # the image operation needs the pixels
    bound.bind(None)
    assert bound.needs_images


@pytest.mark.parametrize("cache", [False, True])
def test_total_reward_new_path_is_bit_identical_to_the_render_path(tiny_flatnet, cache):
    core = make_core("shapegrid")
    scorer = load_scorer(tiny_flatnet, batch_size=7)

    def reward(**kw):
        terms = {"semantics": Weighted(SemanticsReward(scorer, tau=1.0), 1.0),
                 "regularity": Weighted(Regularity(core), 0.5)}
        return TotalReward(core, terms, cache=cache, **kw)

    new, old = reward(), reward(overlap=False, state_paths=False)
    assert not new.needs_images and old.needs_images and new.overlap and not old.overlap
    rng = np.random.default_rng(5)
    for _ in range(3):  # repeated states across calls exercise the cache
        states = core.reset(rng, 40)
        states = np.concatenate([states, states[:10]])
        assert _same_bits(new.total(states, 3), old.total(states, 3))
        a, b = new.evaluate(states, 3), old.evaluate(states, 3)
        assert _same_bits(a["total"], b["total"]) and list(a["diagnostics"]) == list(b["diagnostics"])
        for key, value in a["diagnostics"].items():
            other = b["diagnostics"][key]
            assert value == other if isinstance(value, list) else _same_bits(value, other)
    assert new.timings["render"] == 0.0 and old.timings["render"] > 0.0
    if cache:
        for key in ("cache_keys", "cache_values"):
            assert _same_bits(new.cache_arrays(5)[key], old.cache_arrays(5)[key])
    new.close()


class _Sums:
    """An image term that remembers the chunks it saw: reward = sum of the image's pixels."""

    needs_images = True
    scorer = "stand-in model"

    def __init__(self):
        self.chunks = []

    def reset(self, state, image):
        pass

    def evaluate(self, states, images):
        self.chunks.append(len(images))
        total = images.reshape(len(images), -1).sum(axis=1).astype(np.float64)
        return {"reward": total, "names": [f"s{int(v)}" for v in total], "pairs": np.stack([total, -total], 1)}

    def __call__(self, states, images):
        return self.evaluate(states, images)["reward"]


def test_overlapped_chunks_give_the_same_outputs_in_order():
    core = make_core("shapegrid", width=6, height=6, n_pixels=3, size=2)
    states = core.reset(np.random.default_rng(6), 50)
    term, plain = _Sums(), _Sums()
    overlapped = TotalReward(core, {"s": Weighted(term), "r": Weighted(Regularity(core), 2.0)}, chunk=8, overlap=True)
    serial = TotalReward(core, {"s": Weighted(plain), "r": Weighted(Regularity(core), 2.0)}, overlap=False)
    a, b = overlapped._outputs(states)[1], serial._outputs(states)[1]
    assert term.chunks == [8] * 6 + [2] and plain.chunks == [50]
    assert a["s"]["names"] == b["s"]["names"] and _same_bits(a["s"]["pairs"], b["s"]["pairs"])
    assert _same_bits(a["r"]["reward"], b["r"]["reward"])
    assert _same_bits(overlapped.score(states), serial.score(states))
    overlapped.close()


def test_renders_are_drawn_ahead_by_default_only_for_a_model_on_an_accelerator():
    """overlap="auto": a CPU-hosted image term (or one that names no device) gets its renders in
    line (in the same chunks, so progress still moves within a call); a term whose scorer says
    cuda:1 gets them drawn ahead by a worker thread; the light term (RaIR) runs beside the model
    in both; overlap=False runs nothing in the background and renders everything at once."""
    class Scorer:
        def __init__(self, device):
            self.device = device

    core = make_core("shapegrid", width=6, height=6, n_pixels=3, size=2)
    states = core.reset(np.random.default_rng(6), 50)
    seen = {}
    for label, device in (("none", None), ("cpu", torch.device("cpu")), ("cuda", "cuda:1")):
        term = _Sums()
        if device is not None:
            term.scorer = Scorer(device)
        reward = TotalReward(core, {"s": Weighted(term), "r": Weighted(Regularity(core), 2.0)}, chunk=8)
        reward.score(states)
        seen[label] = (reward.overlap, reward.render_ahead, term.chunks, reward.hidden["render"] > 0)
        reward.close()
    assert seen["none"] == seen["cpu"] == (True, False, [8] * 6 + [2], False)
    assert seen["cuda"][:3] == (True, True, [8] * 6 + [2])
    off = TotalReward(core, {"s": Weighted(_Sums()), "r": Weighted(Regularity(core))}, overlap=False)
    assert (off.overlap, off.render_ahead, off._pool) == (False, False, None)
    with pytest.raises(ConfigError, match="overlap must be"):
        TotalReward(core, {"s": Weighted(_Sums())}, overlap="yes")


def test_chunking_refuses_outputs_that_are_not_per_state():
    class Odd(_Sums):
        def evaluate(self, states, images):
            return {"reward": np.zeros(len(images)), "count": len(images)}

    core = make_core("shapegrid", width=6, height=6, n_pixels=3, size=2)
    reward = TotalReward(core, {"odd": Weighted(Odd())}, chunk=4, overlap=True)
    with pytest.raises(FlatplayError, match="overlap=False"):
        reward.score(core.reset(np.random.default_rng(0), 40))
    reward.close()


# --- RaIR on integer entities ---------------------------------------------------------------------
def _general_rair(x, precision, granularity, bidirectional, normalize, radius):
    n = x.shape[-2]
    i, j = np.nonzero(~np.eye(n, dtype=bool)) if bidirectional else np.triu_indices(n, k=1)
    d = x[..., i, :] - x[..., j, :]
    d = d if bidirectional else np.abs(d)
    mask = None if radius is None else np.sum(d * d, axis=-1) < radius * radius
    h, _ = R.multiset_entropy(R.discretize(d, precision, granularity), mask)
    if normalize:
        h = h / np.log(d.shape[-2])
    return 0.0 - h


def test_integer_rair_path_is_bit_identical_to_the_general_one():
    rng = np.random.default_rng(7)
    cases = [make_core("shapegrid").entities(make_core("shapegrid").reset(rng, 60)),
             rng.integers(-5, 5, (30, 7, 3)).astype(float), rng.integers(0, 3, (2, 5, 30, 2)).astype(float),
             np.zeros((3, 4, 2)), rng.integers(0, 1000, (10, 9, 1)).astype(float), rng.normal(size=(8, 6, 2))]
    for x in cases:
        for precision, granularity in ((1, 1), (2, 2), (0.5, 1), (28, 1)):
            for bidirectional in (False, True):
                for normalize in (False, True):
                    for radius in (None, 3.0):
                        got = R.rair(x, precision, granularity, bidirectional, normalize, radius)
                        want = _general_rair(x, precision, granularity, bidirectional, normalize, radius)
                        assert _same_bits(got, want), (x.shape, precision, granularity, bidirectional, radius)
    # the module docstring's example: collinear 0, 1, 2, 3 -> relations {1, 2, 3, 1, 2, 1}
    h = -(0.5 * np.log(0.5) + np.log(1 / 3) / 3 + np.log(1 / 6) / 6)
    assert R.rair(np.array([[0.0], [1], [2], [3]])) == pytest.approx(-h)


# --- the device runner ----------------------------------------------------------------------------
def test_deferred_sync_loop_gives_the_same_outputs():
    torch.manual_seed(0)
    net = build_flatnet("compact", 10, 28).eval()
    x = torch.randn(23, 1, 28, 28)
    direct = Runner(net, torch.device("cpu"), torch.float32, 5)
    deferred = Runner(net, torch.device("cpu"), torch.float32, 5)
    deferred.defer_sync = True  # what CUDA does: outputs stay on the device until one copy at the end
    assert _same_bits(direct.run(lambda c: c, x, 23), deferred.run(lambda c: c, x, 23))
    assert direct.run(lambda c: c, x, 0, (10,)).shape == (0, 10)


class _Memory:
    """A device with ``free_bytes`` free whose probe run allocates ``per_item`` bytes per item."""

    def __init__(self, free_bytes, per_item):
        self.free_bytes, self.per_item, self.now, self.top = free_bytes, per_item, 1000, 1000

    def free(self):
        return self.free_bytes

    def allocated(self):
        return self.now

    def peak(self):
        return self.top

    def reset_peak(self):
        self.top = self.now

    def run(self, n):
        self.top = self.now + n * self.per_item


def test_auto_batch_size_from_the_probe_by_hand():
    mem = _Memory(free_bytes=10**9, per_item=10**6)
    assert auto_batch_size(mem.run, mem, limit=1024) == 600  # 0.6 * 1e9 / 1e6
    mem = _Memory(free_bytes=10**9, per_item=3 * 10**6)
    assert auto_batch_size(mem.run, mem) == 200  # 0.6 * 1e9 / 3e6 = 200 (a multiple of 8)
    mem = _Memory(free_bytes=10**12, per_item=10**6)
    assert auto_batch_size(mem.run, mem) == 512  # the limit
    mem = _Memory(free_bytes=10**6, per_item=10**6)
    assert auto_batch_size(mem.run, mem) == 8  # at least one multiple
    assert resolve_batch_size("auto", torch.device("cpu"), lambda n: None) == CPU_BATCH
    assert resolve_batch_size(12, torch.device("cpu"), lambda n: None) == 12
    for bad in (0, -3, 2.5, "big", True):
        with pytest.raises(ConfigError, match="batch_size"):
            check_batch_size(bad)


def test_load_scorer_options(tiny_flatnet):
    assert load_scorer(tiny_flatnet, batch_size="auto").batch_size == CPU_BATCH
    with pytest.raises(ConfigError, match="compile"):
        load_scorer(tiny_flatnet, compile="yes")
    if not torch.cuda.is_available():
        for device in ("cuda", "cuda:1"):
            with pytest.raises(ConfigError, match="CUDA is not available"):
                load_scorer(tiny_flatnet, device=device)


# --- CLIP: the fingerprint dedupe and the bound path ---------------------------------------------
def test_fingerprint_dedupe_merges_only_equal_images():
    rng = np.random.default_rng(8)
    base = np.full((224, 224, 3), 255, np.uint8)
    base[40:90, 30:80] = rng.integers(0, 255, (50, 50, 3))
    shifted = np.roll(base, 8, axis=1)  # the same bytes, moved by 24 bytes = 3 words
    other = base.copy()
    other[100, 100, 1] ^= 1
    images = np.stack([base, shifted, base, other, shifted])
    first, inverse = unique_rows(images)
    assert first.tolist() == [0, 1, 3] and inverse.tolist() == [0, 1, 0, 2, 1]
    fp = fingerprints(images.reshape(5, -1))
    assert fp[0] == fp[2] and len({fp[0], fp[1], fp[3]}) == 3
    odd = rng.integers(0, 256, (4, 7, 5, 3), dtype=np.uint8)  # 105 bytes: a tail after the words
    odd[2] = odd[0]
    assert unique_rows(odd)[1].tolist() == [0, 1, 0, 2]


def test_bound_clip_skips_the_dedupe_with_the_same_embeddings(tiny_clip_spec):
    core = make_core("shapegrid", size=64 // 28 + 1, width=21, height=21)  # 63 px renders, resized to 64
    scorer = load_scorer(tiny_clip_spec, categories=["a", "b", "c"])
    bound, unbound = SemanticsReward(scorer), SemanticsReward(scorer)
    bound.bind(core)
    assert bound.needs_images  # CLIP always scores renders
    images = core.render(core.reset(np.random.default_rng(9), 6))
    calls = []
    embed = scorer.embed_images
    scorer.embed_images = lambda imgs, dedupe=True: calls.append(dedupe) or embed(imgs, dedupe=dedupe)
    a, b = bound.evaluate(None, images), unbound.evaluate(None, images)
    assert calls == [False, True]
    np.testing.assert_allclose(a["probs"], b["probs"], atol=1e-6)
