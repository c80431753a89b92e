"""Issue 23, part 4: the newcomer's first command. ``scripts/demo.sh`` installs what the demo needs
(pyproject's dependencies, no test extras), ``scripts/test.sh`` the rest (``setup.sh dev``), and the
demo's last line says what the judge saw: its best guess and that score against its threshold."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEST_ONLY = ("pytest", "selenium", "ray", "hypothesis")


def test_the_demo_install_leaves_the_test_extras_out():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    base = " ".join(project["dependencies"])
    assert not any(name in base for name in TEST_ONLY)
    dev = " ".join(project["optional-dependencies"]["dev"])
    assert all(name in dev for name in TEST_ONLY)
    assert "bash scripts/setup.sh\n" in (ROOT / "scripts/demo.sh").read_text()
    assert "bash scripts/setup.sh dev\n" in (ROOT / "scripts/test.sh").read_text()


@pytest.fixture
def fake_checkout(tmp_path):
    """pyproject.toml and scripts/setup.sh in a folder whose .venv has a pip that only logs its
    arguments (nothing is installed)."""
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    shutil.copy(ROOT / "scripts/setup.sh", tmp_path / "scripts")
    bin_dir = tmp_path / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    (bin_dir / "python").write_text("#!/usr/bin/env bash\nexit 0\n")
    (bin_dir / "pip").write_text(f"#!/usr/bin/env bash\necho \"$*\" >> {tmp_path / 'pip.log'}\n")
    for tool in bin_dir.iterdir():
        tool.chmod(0o755)
    return tmp_path


def _setup(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "FLATPLAY_REINSTALL"}
    return subprocess.run(["bash", "scripts/setup.sh", *args], cwd=folder, capture_output=True, text=True, env=env)


def _pip_calls(folder: Path) -> list[str]:
    log = folder / "pip.log"
    return log.read_text().splitlines() if log.exists() else []


def test_setup_installs_the_extras_asked_for_once(fake_checkout):
    first = _setup(fake_checkout)  # the demo's setup: the package alone, and nothing on stderr
    assert first.returncode == 0 and first.stderr == "", first.stderr
    assert _pip_calls(fake_checkout)[-1].endswith("-e .")
    assert _setup(fake_checkout).returncode == 0 and len(_pip_calls(fake_checkout)) == 1  # up to date
    assert _setup(fake_checkout, "dev").returncode == 0  # the tests' setup adds the extras
    assert _pip_calls(fake_checkout)[-1].endswith("-e .[dev]")
    assert _setup(fake_checkout).returncode == 0 and _setup(fake_checkout, "dev").returncode == 0
    assert len(_pip_calls(fake_checkout)) == 2  # a dev install serves the demo too
    (fake_checkout / "pyproject.toml").write_text((fake_checkout / "pyproject.toml").read_text() + "\n# changed\n")
    assert _setup(fake_checkout).returncode == 0 and len(_pip_calls(fake_checkout)) == 3  # pyproject changed
    bad = _setup(fake_checkout, "everything")
    assert bad.returncode == 2 and "unknown extras 'everything'" in bad.stderr


@pytest.mark.parametrize("verdict, top, line", [
    ({"category": "3", "score": 0.43, "threshold": 0.58, "recognized": False, "agreed": False}, "9",
     "the judge recognizes nothing: its best guess is '3' at score 0.43, below its threshold 0.58, "
     "so it does not confirm '9'"),
    ({"category": "9", "score": 0.58, "threshold": 0.58, "recognized": True, "agreed": True}, "9",
     "the judge recognizes '9' (score 0.58, at or above its threshold 0.58): it agrees with the reward model"),
    ({"category": "3", "score": 0.7, "threshold": 0.58, "recognized": True, "agreed": False}, "9",
     "the judge recognizes '3' (score 0.70, at or above its threshold 0.58): it disagrees with the reward "
     "model's '9'"),
    ({"category": "3", "score": 0.4, "threshold": None, "recognized": False, "agreed": None}, None,
     "the judge has no threshold here (not calibrated); its best guess is '3' at score 0.40"),
    (None, "9", "no judge for this env"),
])
def test_the_demo_line_says_what_the_judge_saw(verdict, top, line):
    from plan.demo import verdict_line

    assert verdict_line(verdict, top) == line
