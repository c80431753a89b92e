import json

import imageio.v3 as iio
import numpy as np
import pytest

from flatplay.cli import main as cli
from flatplay.scorers import load_scorer


@pytest.fixture(scope="module")
def image_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("imgs")
    rng = np.random.default_rng(0)
    paths = []
    for k, shape in enumerate([(64, 64, 3), (64, 64, 3), (100, 80, 3)]):
        p = d / f"im{k}.png"
        iio.imwrite(p, rng.integers(0, 256, shape, dtype=np.uint8))
        paths.append(str(p))
    return paths


def _softmax(z):
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def test_clip_scores_match_a_direct_computation(tiny_clip_spec, image_files, capsys):
    cats = ["dog", "cat", "house"]
    assert cli(["score", tiny_clip_spec, *image_files, "--categories", ",".join(cats), "--prefix", "a ",
                "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["categories"] == cats and out["prompts"] == ["a dog", "a cat", "a house"] and out["tau"] == 0.01
    scorer = load_scorer(tiny_clip_spec, categories=cats, prefix="a ")
    for r, path in zip(out["images"], image_files):
        cos = scorer.logits(iio.imread(path)[None]) / scorer.logit_scale
        p = _softmax(cos.astype(np.float64) / 0.01)[0]  # (2.23) with alpha_l = beta_i = 0
        got = np.array([r["probs"][c] for c in cats])
        np.testing.assert_allclose(got, p, atol=1e-4)
        h = -(p * np.log(np.clip(p, 1e-300, None))).sum() / np.log(3)
        assert r["entropy"] == pytest.approx(h, abs=1e-4) and r["reward"] == pytest.approx(-r["entropy"])
        assert r["top_class"] == cats[int(np.argmax(p))] and r["top_prob"] == pytest.approx(p.max(), abs=1e-4)


def test_table_and_json_file(tiny_clip_spec, image_files, tmp_path, capsys):
    cats_file = tmp_path / "cats.txt"
    cats_file.write_text("# shapes\nsquare\n\ntriangle\n")
    out_json = tmp_path / "out" / "scores.json"
    assert cli(["score", tiny_clip_spec, image_files[0], "--categories-file", str(cats_file), "--alpha-l", "0.2",
                "--beta-i", "0.3", "--json", str(out_json)]) == 0
    table = capsys.readouterr().out
    assert "alpha_l=0.2, beta_i=0.3" in table and image_files[0] in table and "H/log n_c" in table
    data = json.loads(out_json.read_text())
    assert data["categories"] == ["square", "triangle"]
    assert sum(data["images"][0]["probs"].values()) == pytest.approx(1.0)


def test_flatnet_uses_the_checkpoint_classes(tiny_flatnet_export, image_files, capsys):
    assert cli(["score", str(tiny_flatnet_export), image_files[2], "--no-register", "--json"]) == 0  # the raw image
    r = json.loads(capsys.readouterr().out)["images"][0]
    assert list(r["probs"]) == list("0123456789")
    logits = load_scorer(str(tiny_flatnet_export)).logits(iio.imread(image_files[2])[None])[0]
    assert r["top_class"] == str(int(np.argmax(logits)))
    np.testing.assert_allclose(list(r["probs"].values()), _softmax(logits[None].astype(np.float64))[0], atol=1e-5)


@pytest.mark.parametrize("args, message", [
    (["IMG", "--categories", "a,b", "--tau", "hot"], "--tau"),
    (["IMG"], "needs categories"),
    (["missing.png", "--categories", "a"], "does not exist"),
    (["IMG", "--categories", "a,b", "--beta-i", "0.9"], "beta_i"),
])
def test_user_mistakes_are_one_line_exit_2(tiny_clip_spec, image_files, capsys, args, message):
    args = [image_files[0] if a == "IMG" else a for a in args]
    assert cli(["score", tiny_clip_spec, *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_flatnet_refuses_clip_options(tiny_flatnet_export, image_files, capsys):
    assert cli(["score", str(tiny_flatnet_export), image_files[0], "--alpha-l", "0.1"]) == 2
    assert "alpha_l" in capsys.readouterr().err
