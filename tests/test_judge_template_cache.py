"""The ShapeGridWorld judge's template cache (issue 21: the demo's 15 s): templates read back from the
user's cache folder are the fresh build bit for bit, and so are the judge's scores; a missing, damaged,
stale or half-written file is rebuilt, never an error; an unwritable or busy folder only skips the
write; and the build itself no longer depends on where the allocator puts OpenCV's output."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flatplay.judges.shapegrid as sg
from flatplay.atomic import folder_lock
from flatplay.envs import make_core

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def cache_home(tmp_path, monkeypatch):
    """A fresh cache folder (``$XDG_CACHE_HOME/flatplay``) and no templates in memory, before and after."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    sg.digit_templates.cache_clear()
    yield tmp_path / "cache" / "flatplay"
    sg.digit_templates.cache_clear()


@pytest.fixture
def small_source(monkeypatch):
    """A source of 60 templates (six of each digit of scikit-learn's training split): a fast build."""
    images, labels = sg.template_images("digits:train")
    pick = np.concatenate([np.flatnonzero(labels == c)[:6] for c in range(10)])
    real = sg.template_images
    monkeypatch.setattr(sg, "template_images", lambda source, *a: ([images[i] for i in pick], labels[pick])
                        if source == "small" else real(source, *a))
    return [images[i] for i in pick], labels[pick]


def cache_file(source: str, points: int = 32) -> Path:
    """The cache file of ``digit_templates(source, 0.2, 0, points)``."""
    images, labels = sg.template_images(source)
    return sg.templates_cache_path(source, sg.templates_key(images, labels, source, 0.2, 0, points))


def fresh(source: str, points: int = 32):
    """The build without any cache."""
    images, labels = sg.template_images(source)
    return (*sg.build_templates(images, points), np.asarray(labels))


def assert_same(got, want):
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and a.shape == b.shape and a.flags.c_contiguous and a.tobytes() == b.tobytes()


def refuse_builds(monkeypatch):
    def build(*args):
        raise AssertionError("templates built although the cache holds them")
    monkeypatch.setattr(sg, "build_templates", build)


def test_the_shipped_templates_read_back_are_the_fresh_build_and_score_alike(cache_home, monkeypatch):
    core = make_core("shapegrid")
    rng = np.random.default_rng(3)
    true, _ = core.true_creations(rng, 60, "heldout")
    states = np.concatenate([core.reset(rng, 60), true])
    path = cache_file("digits+mnist")
    assert path.parent == cache_home and not path.exists()
    built = sg.ChamferJudge(core)  # builds (build_templates) and writes the cache file
    assert path.is_file()
    sg.digit_templates.cache_clear()
    refuse_builds(monkeypatch)
    read = sg.ChamferJudge(core)
    assert_same((read.rasters, read.samples, read.labels), (built.rasters, built.samples, built.labels))
    assert read.scores(states).tobytes() == built.scores(states).tobytes()
    for a, b in zip(read.best(states), built.best(states)):
        assert a.tobytes() == b.tobytes()
    path.unlink()  # 230 MB


def test_other_options_have_their_own_file(cache_home, monkeypatch):
    first = sg.digit_templates("digits:train", 0.2, 0, 16)
    assert_same(first, fresh("digits:train", 16))
    sg.digit_templates.cache_clear()
    refuse_builds(monkeypatch)
    assert_same(sg.digit_templates("digits:train", 0.2, 0, 16), first)
    assert [p.name for p in cache_home.glob("*.npz")] == [cache_file("digits:train", 16).name]
    assert cache_file("digits:train", 16).name.startswith("chamfer-templates_digits-train_")


def test_the_files_used_last_are_kept(cache_home, small_source):
    files = []
    for when, points in enumerate((8, 12, 16, 20)):
        sg.digit_templates("small", 0.2, 0, points)
        files.append(cache_file("small", points))
        os.utime(files[-1], ns=((when + 1) * 10 ** 9,) * 2)
    sg.digit_templates.cache_clear()
    sg.digit_templates("small", 0.2, 0, 8)  # read: now the one used last
    assert files[0].stat().st_mtime_ns > 4 * 10 ** 9
    sg.digit_templates("small", 0.2, 0, 24)  # a fifth file: the one used longest ago (12 points) goes
    assert sorted(cache_home.glob("*.npz")) == sorted([files[0], *files[2:], cache_file("small", 24)])
    assert len(files) == sg.CACHE_FILES


def test_the_build_does_not_depend_on_the_allocator(small_source):
    images, _ = small_source
    first = sg.build_templates(images, 32)
    for size in (1, 7, 4099):  # other heap states: OpenCV's output lands elsewhere unless it is aligned
        _ = [np.empty(size, np.uint8) for _ in range(50)]
        assert_same(sg.build_templates(images, 32), first)


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "garbage":
        path.write_bytes(b"not an archive" * 100)
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "flipped byte":  # inside the rasters: only the archive's CRC-32 can tell
        at = len(data) // 2
        path.write_bytes(data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1:])
    elif how == "other key":
        with np.load(path) as f:
            np.savez(path, key=np.array("0" * 64), rasters=f["rasters"], samples=f["samples"])
    elif how == "other shapes":
        with np.load(path) as f:
            np.savez(path, key=f["key"], rasters=f["rasters"][:, :10], samples=f["samples"][:10])
    elif how == "fortran order":
        with np.load(path) as f:
            np.savez(path, key=f["key"], rasters=np.asfortranarray(f["rasters"]), samples=f["samples"])
    elif how == "one array":
        with open(path, "wb") as f:
            np.save(f, np.zeros(3))
    elif how == "object array":
        with np.load(path) as f:
            np.savez(path, key=f["key"], rasters=np.array([None, 1], dtype=object), samples=f["samples"])


@pytest.mark.parametrize("how", ["garbage", "empty", "truncated", "flipped byte", "other key", "other shapes",
                                 "fortran order", "one array", "object array"])
def test_a_damaged_or_stale_file_is_rebuilt_and_rewritten(cache_home, small_source, how):
    want = fresh("small")
    sg.digit_templates("small")
    path = cache_file("small")
    good = path.read_bytes()
    _damage(path, how)
    assert path.read_bytes() != good
    sg.digit_templates.cache_clear()
    assert_same(sg.digit_templates("small"), want)
    assert path.read_bytes() == good  # rewritten: the same archive as the first write


def test_the_key_follows_the_images_the_options_and_the_format(small_source, monkeypatch):
    images, labels = small_source
    key = sg.templates_key(images, labels, "small", 0.2, 0, 32)
    assert key == sg.templates_key([i.copy() for i in images], labels.copy(), "small", 0.2, 0, 32)
    other = [i.copy() for i in images]
    other[7][3, 3] ^= 1
    assert sg.templates_key(other, labels, "small", 0.2, 0, 32) != key
    assert sg.templates_key(images, labels, "small", 0.2, 0, 16) != key
    assert sg.templates_key(images, labels, "small", 0.3, 0, 32) != key
    monkeypatch.setattr(sg, "CACHE_FORMAT", sg.CACHE_FORMAT + 1)
    assert sg.templates_key(images, labels, "small", 0.2, 0, 32) != key


def test_a_write_killed_halfway_leaves_no_cache_file_and_the_next_use_rebuilds(cache_home, tmp_path):
    """FLATPLAY_KILL_AT (flatplay.atomic): the process dies with half the archive in a temp file."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache"), "FLATPLAY_KILL_AT": "chamfer-templates_*",
           "OMP_NUM_THREADS": "1"}
    code = "import flatplay.judges.shapegrid as sg; sg.digit_templates('digits:train', 0.2, 0, 16)"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, timeout=300)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    path = cache_file("digits:train", 16)
    assert not path.exists() and [p.name.startswith(f".{path.name}.tmp-") for p in cache_home.iterdir()
                                  if p.name != ".flatplay.lock"] == [True]
    assert_same(sg.digit_templates("digits:train", 0.2, 0, 16), fresh("digits:train", 16))
    assert sorted(p.name for p in cache_home.iterdir()) == [".flatplay.lock", path.name]  # the temp file removed


def test_an_unwritable_or_busy_cache_folder_only_skips_the_write(tmp_path, monkeypatch, small_source):
    want = fresh("small")
    (tmp_path / "a file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "a file"))  # the folder cannot be made
    assert_same(sg.digit_templates("small"), want)
    sg.digit_templates.cache_clear()
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "busy"))
    with folder_lock(tmp_path / "busy" / "flatplay"):  # another writer holds the folder
        assert_same(sg.digit_templates("small"), want)
    assert not cache_file("small").exists()


def test_the_cache_folder_follows_xdg_cache_home(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert sg.cache_folder() == tmp_path / "flatplay"
    for value in ("", "relative/cache"):  # unset or relative: ignored (XDG Base Directory spec)
        monkeypatch.setenv("XDG_CACHE_HOME", value)
        assert sg.cache_folder() == Path.home() / ".cache" / "flatplay"
