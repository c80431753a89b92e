import subprocess
import sys

import numpy as np

from flatplay.envs.actions import to_index, to_steps


def test_to_steps_maps_uniformly_and_caps_at_step():
    a = np.array([-1.0, -0.34, -0.33, 0.0, 0.33, 0.34, 1.0])
    assert to_steps(a, 1).tolist() == [-1, -1, 0, 0, 0, 1, 1]
    # a = 1.0 maps to +l, not beyond (REFERENCE: the reference code's off-by-one)
    for step in (1, 2, 5, 7):
        vals = to_steps(np.linspace(-1, 1, 10001), step)
        assert vals.min() == -step and vals.max() == step
        counts = np.bincount(vals + step)
        assert counts.max() - counts.min() <= 2  # uniform bins


def test_to_index_covers_all_objects():
    idx = to_index(np.linspace(-1, 1, 701), 7)
    assert sorted(set(idx.tolist())) == list(range(7))


def test_cli_help_and_unknown_command():
    out = subprocess.run([sys.executable, "-m", "flatplay.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "usage: flatplay" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "flatplay.cli", "nonsense"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown command" in bad.stderr and "Traceback" not in bad.stderr


def test_unknown_env_parameter_is_named_with_the_known_ones():
    import pytest

    from flatplay.envs import make_core
    from flatplay.errors import ConfigError

    for env, title in (("shapegrid", "ShapeGridWorld"), ("tangram", "Tangram")):
        with pytest.raises(ConfigError, match=rf"^{title}: unknown parameter 'bogus' \(known: "):
            make_core(env, bogus=1)


def test_env_parameter_errors_share_one_form():
    import pytest

    from flatplay.envs import make_core
    from flatplay.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^Tangram: x_step must be a number > 0, got 0$"):
        make_core("tangram", x_step=0)
    with pytest.raises(ConfigError, match=r"^ShapeGridWorld: size must be >= 1, got -1$"):
        make_core("shapegrid", size=-1)
    with pytest.raises(ConfigError, match=r"^Tangram: rotate must be true or false, got 'yes'$"):
        make_core("tangram", rotate="yes")


def test_atomic_write_replaces_whole_file_with_usual_mode(tmp_path):
    import os

    from flatplay import atomic

    path = tmp_path / "out.json"
    atomic.write_json(path, {"a": 1})
    atomic.write_json(path, {"b": [1, 2]})
    assert path.read_text() == '{\n  "b": [\n    1,\n    2\n  ]\n}\n'
    mask = os.umask(0)
    os.umask(mask)
    assert (path.stat().st_mode & 0o777) == (0o666 & ~mask)
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]  # no temporary file left behind


def test_help_of_every_command_needs_no_torch():
    """`flatplay X --help` answers within a second (issue 16): importing a command's module for its help
    must not import torch or Lightning, which take seconds to load."""
    code = ("import sys, importlib; from flatplay.cli import COMMANDS; "
            "[importlib.import_module(m) for m in ('train.cli', 'train.export', 'flatplay.cli')]; "
            "print(sorted(k for k in ('torch', 'lightning') if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
