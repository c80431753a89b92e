"""Real MNIST for training (issue 21, part 1): our copy (../shared/data/mnist), torchvision's layout
and its download path, "the first N training images", and one-line errors.

Offline: the download is torchvision's own ``MNIST(root, download=True)`` against a mirror served
from a temporary folder on the loopback interface (its ``mirrors`` and md5 sums patched to the tiny
files). A few hundred images at most; the real-MNIST tests skip where ../shared/data/mnist is absent.
"""

import functools
import hashlib
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from flatplay.data.mnist import MNIST_FILES, ensure_mnist, load_mnist, mnist_folder, write_idx
from flatplay.errors import FlatplayError
from helpers_scripts import SHARED_MNIST as SHARED

ROOT = Path(__file__).resolve().parent.parent
needs_shared = pytest.mark.skipif(not (SHARED / "train-images-idx3-ubyte.gz").is_file(),
                                  reason="../shared/data/mnist is not here")


def _write(folder: Path, train: tuple, test: tuple) -> Path:
    """An MNIST folder in our layout (gzipped IDX files with torchvision's raw names)."""
    folder.mkdir(parents=True, exist_ok=True)
    for (images_name, labels_name), (images, labels) in zip((MNIST_FILES["train"], MNIST_FILES["test"]),
                                                            (train, test)):
        write_idx(folder / f"{images_name}.gz", images)
        write_idx(folder / f"{labels_name}.gz", labels.astype(np.uint8))
    return folder


@pytest.fixture(scope="module")
def real():
    """The first 260 training and 60 test images of ../shared/data/mnist."""
    if not (SHARED / "train-images-idx3-ubyte.gz").is_file():
        pytest.skip("../shared/data/mnist is not here")
    return load_mnist(SHARED, "train", first=260), load_mnist(SHARED, "test", first=60)


@pytest.fixture
def mirror(tmp_path, monkeypatch):
    """``serve(folder)``: torchvision's MNIST downloads from ``folder`` (loopback HTTP), md5s matched."""
    from torchvision.datasets import MNIST

    servers = []

    def serve(folder: Path):
        handler = functools.partial(type("Quiet", (SimpleHTTPRequestHandler,), {"log_message": lambda *a: None}),
                                    directory=str(folder))
        server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        monkeypatch.setattr(MNIST, "mirrors", [f"http://127.0.0.1:{server.server_port}/"])
        sums = [(name, hashlib.md5((folder / name).read_bytes()).hexdigest() if (folder / name).is_file() else "0")
                for name, _ in MNIST.resources]
        monkeypatch.setattr(MNIST, "resources", sums)

    yield serve
    for server in servers:
        server.shutdown()
        server.server_close()


def test_real_mnist_reads_and_registers_to_the_default_grid(real):
    """Our copy: 28 x 28 white-on-black digits, official labels; registered to the default
    ShapeGridWorld (A.1.1) each lights at most n_pixels = 20 cells, inside the grid."""
    from flatplay.data.grid import register_images
    from flatplay.envs import make_core

    (images, labels), (test_images, test_labels) = real
    assert images.shape == (260, 28, 28) and images.dtype == np.uint8 and test_images.shape == (60, 28, 28)
    assert labels[:10].tolist() == [5, 0, 4, 1, 9, 2, 1, 3, 1, 4]   # MNIST's first training labels
    assert test_labels[:10].tolist() == [7, 2, 1, 0, 4, 1, 4, 9, 5, 9]
    core = make_core("shapegrid")
    cells, _ = register_images(images[:50], core)
    lit = (cells[..., 0] >= 0).sum(1)
    assert cells.shape == (50, 20, 2) and lit.min() >= 15 and lit.max() == 20
    on = cells[cells[..., 0] >= 0]
    assert on.min() >= 0 and on.max() < 28


def test_both_layouts_and_a_relative_root_under_flatplay_data_root(tmp_path, monkeypatch, real):
    """The files in ROOT itself or in torchvision's ROOT/MNIST/raw (unpacked, as torchvision
    leaves them); a relative ROOT is taken under $FLATPLAY_DATA_ROOT when that is set."""
    import gzip

    (images, labels), test = real
    ours = _write(tmp_path / "ours", (images, labels), test)
    raw = tmp_path / "tv" / "MNIST" / "raw"
    raw.mkdir(parents=True)
    for f in ours.iterdir():
        (raw / f.name[:-3]).write_bytes(gzip.decompress(f.read_bytes()))
    assert mnist_folder(ours) == ours and mnist_folder(tmp_path / "tv") == raw
    a, b = load_mnist(ours, first=100), load_mnist(tmp_path / "tv", first=100)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[0], images[:100])
    monkeypatch.setenv("FLATPLAY_DATA_ROOT", str(tmp_path))
    monkeypatch.chdir(ROOT)
    assert mnist_folder("tv") == raw
    with pytest.raises(FlatplayError, match="first is 261 but"):
        load_mnist(ours, first=261)


def test_download_through_torchvision_writes_its_layout(tmp_path, mirror, real):
    (images, labels), test = real
    mirror(_write(tmp_path / "mirror", (images, labels), test))
    assert ensure_mnist(tmp_path / "root", download=True) == tmp_path / "root" / "MNIST" / "raw"
    got, got_labels = load_mnist(tmp_path / "root")
    assert np.array_equal(got, images) and np.array_equal(got_labels, labels)
    assert load_mnist(tmp_path / "root", "test")[0].shape == (60, 28, 28)


def _train(source: str, out: Path, *extra: str) -> dict:
    """A tiny deterministic `flatplay train` run; the exported tensors."""
    from safetensors.torch import load_file

    from flatplay.cli import main

    assert main(["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
                 f"--data.source=mnist:{source}", "--data.train_first=200", "--data.input_size=8", "--model.input_size=8",
                 "--data.random_size=20", "--data.val_random=10", "--data.batch_size=32",
                 "--trainer.max_epochs=1", "--trainer.deterministic=true", "--seed_everything=0",
                 f"--trainer.logger.init_args.save_dir={out}", "--trainer.enable_progress_bar=false",
                 "--trainer.enable_model_summary=false", *extra]) == 0
    ckpt = out / "lightning_logs" / "version_0" / "checkpoints" / "last.ckpt"
    assert main(["export", str(ckpt), str(out / "m.safetensors")]) == 0
    return load_file(str(out / "m.safetensors"))


def test_first_n_training_images_give_the_same_model_from_our_copy_and_a_download(tmp_path, mirror, real):
    """Our copy holds a prefix of the training file (like ../shared/data/mnist: the first 200 here);
    the mirror holds the longer file (260). Trained on the first 200 training images (and the same
    test files, the held-out set), both give bit-identical weights."""
    import torch

    (images, labels), test = real
    ours = _write(tmp_path / "ours", (images[:200], labels[:200]), test)
    mirror(_write(tmp_path / "mirror", (images, labels), test))
    a = _train(str(ours), tmp_path / "a")
    b = _train(str(tmp_path / "downloaded"), tmp_path / "b", "--data.download=true")
    assert (tmp_path / "downloaded" / "MNIST" / "raw" / "train-images-idx3-ubyte").is_file()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _refused(capsys, source: str, *extra: str) -> str:
    from flatplay.cli import main

    capsys.readouterr()
    rc = main(["train", "--model", "train.FlatnetModule", "--data", "train.DigitsGridDataModule",
               f"--data.source=mnist:{source}", "--data.val_random=4", "--trainer.max_epochs=1",
               "--trainer.logger=false", *extra])
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if "%|" not in ln]  # torchvision's download bars
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("flatplay train: error: ") and "Traceback" not in err, err
    return lines[0]


def test_missing_damaged_or_undownloadable_mnist_is_one_line(tmp_path, capsys, mirror):
    line = _refused(capsys, str(tmp_path / "nowhere"))
    assert "does not exist" in line and "download: true" in line and "../shared/data/mnist" in line
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "lacks train-images-idx3-ubyte" in _refused(capsys, str(empty))
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    for name in MNIST_FILES["train"]:
        (damaged / f"{name}.gz").write_bytes(b"\x1f\x8b\x08 not really gzip")
    assert "not a valid gzip file" in _refused(capsys, str(damaged))
    (tmp_path / "mirror").mkdir()
    mirror(tmp_path / "mirror")  # a mirror without the files: every download fails
    line = _refused(capsys, str(tmp_path / "root"), "--data.download=true")
    assert "download into" in line and "failed" in line and "without a network" in line
