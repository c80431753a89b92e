import json
import pickle

import pytest
import torch
from safetensors.torch import save_file

from flatplay.errors import FlatplayError
from flatplay.scorers import load_scorer
from flatplay.scorers.checkpoint import read_checkpoint, save_export, scorer_metadata, validate_meta


def _meta(**kw):
    return scorer_metadata("flatnet", {"arch": "compact", "input_size": 28, "num_classes": 3}, ["a", "b", "c"],
                         normalization={"mean": [0.5], "std": [0.5]},
                         render={"env": "shapegrid", "params": {"width": 28}}, train_config={"kappa": 0.2}, **kw)


class _MarkerWriter:
    """Unpickling this object would create a file (the code a crafted checkpoint would run)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_export_round_trip_keeps_weights_and_meta(tmp_path):
    sd = {"w": torch.arange(6.0).reshape(2, 3).t(), "b": torch.tensor([1, 2], dtype=torch.int64)}  # non-contiguous
    path = save_export(tmp_path / "m.safetensors", sd, _meta())
    got, meta = read_checkpoint(path)
    assert meta == _meta()
    assert set(got) == {"w", "b"} and torch.equal(got["w"], sd["w"]) and torch.equal(got["b"], sd["b"])
    assert not list(tmp_path.glob(".m.safetensors*"))  # written atomically, no temp file left


def test_lightning_checkpoint_is_read_with_the_net_prefix_stripped(tmp_path):
    ckpt = {"epoch": 3, "global_step": 120, "state_dict": {"net.0.weight": torch.ones(2), "loss.buf": torch.zeros(1)},
            "optimizer_states": [{"state": {}, "param_groups": [{"lr": 1e-3}]}], "flatplay": json.dumps(_meta())}
    torch.save(ckpt, tmp_path / "last.ckpt")
    sd, meta = read_checkpoint(tmp_path / "last.ckpt")
    assert list(sd) == ["0.weight"] and meta["categories"] == ["a", "b", "c"]


@pytest.mark.parametrize("writer", ["pickle", "torch.save"])
def test_crafted_pickle_is_refused_and_runs_nothing(tmp_path, writer):
    marker = tmp_path / "marker"
    payload = {"flatplay": _meta(), "state_dict": {"net.x": _MarkerWriter(marker)}}
    path = tmp_path / "evil.ckpt"
    if writer == "pickle":
        with open(path, "wb") as f:
            pickle.dump(payload, f)
    else:
        torch.save(payload, path)
    assert not marker.exists()
    with pytest.raises(FlatplayError, match="refused.*could run code"):
        read_checkpoint(path)
    with pytest.raises(FlatplayError, match="refused"):
        load_scorer(str(path))
    assert not marker.exists()


def test_files_of_other_formats_are_named_clearly(tmp_path):
    save_file({"x": torch.zeros(1)}, str(tmp_path / "plain.safetensors"))
    with pytest.raises(FlatplayError, match="without flatplay metadata"):
        read_checkpoint(tmp_path / "plain.safetensors")
    torch.save({"state_dict": {"x": torch.zeros(1)}}, tmp_path / "other.ckpt")
    with pytest.raises(FlatplayError, match="not a flatplay checkpoint"):
        read_checkpoint(tmp_path / "other.ckpt")
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(FlatplayError, match="not a readable torch checkpoint|refused"):
        read_checkpoint(tmp_path / "junk.ckpt")
    with pytest.raises(FlatplayError, match="no such file"):
        read_checkpoint(tmp_path / "missing.ckpt")


@pytest.mark.parametrize("change, message", [
    ({"format": "other"}, "not a flatplay scorer"),
    ({"version": 2}, "version 2"),
    ({"kind": "resnet"}, "kind"),
    ({"architecture": {"arch": "compact"}}, "lacks"),
    ({"categories": ["a", "b"]}, "num_classes"),
    ({"normalization": {"mean": [0.5]}}, "normalization"),
])
def test_metadata_schema_is_checked(change, message):
    with pytest.raises(FlatplayError, match=message):
        validate_meta({**_meta(), **change})


def test_weights_that_do_not_fit_the_architecture(tmp_path):
    path = save_export(tmp_path / "bad.safetensors", {"0.weight": torch.zeros(3)}, _meta())
    with pytest.raises(FlatplayError, match="do not fit the 'compact' flatnet"):
        load_scorer(str(path))


def test_a_version_1_file_written_before_the_kinds_table_still_loads(tmp_path):
    """The header exactly as earlier flatplay wrote it (FlatnetModule's hand-written dict) loads unchanged."""
    from flatplay.scorers.flatnet import build_flatnet

    torch.manual_seed(0)
    net = build_flatnet("compact", 3, 28)
    old = {"format": "flatplay-scorer", "version": 1, "kind": "flatnet",
           "architecture": {"arch": "compact", "input_size": 28, "num_classes": 3}, "categories": ["a", "b", "c"],
           "render": None, "normalization": {"mean": [0.5], "std": [0.5]}, "train_config": {"model": {"kappa": 0.1}}}
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp_path / "old.safetensors"),
              metadata={"flatplay": json.dumps(old)})
    scorer = load_scorer(str(tmp_path / "old.safetensors"))
    assert scorer.meta == old
    x = torch.zeros(1, 1, 28, 28)
    x[0, 0, 3:9, 4] = 1.0
    images = (x[0, 0].numpy()[:, :, None].repeat(3, axis=-1) * 255).astype("uint8")[None]
    with torch.no_grad():
        expected = net((x - 0.5) / 0.5).numpy()
    assert abs(scorer.logits(images) - expected).max() < 1e-5
