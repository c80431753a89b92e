"""Property-based refusals of ``flatplay plan`` (issue 11): generated bad configs, bad command-line
overrides and damaged run directories all get the contract

    exit status 2, one line ``flatplay plan: error: ...`` on stderr, no traceback,
    and the output folder absent (a new run) or byte for byte unchanged (a resume).

Every call is in-process (``flatplay.cli.main``), so a traceback would surface here as the
exception itself. Each strategy draws only values that must be refused; the profiles of
tests/conftest.py set how many examples run (``--hypothesis-profile deep`` for many).
"""

import contextlib
import copy
import io
import json
import shutil
import string
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from flatplay import atomic
from flatplay.cli import main as flatplay_main
from helpers_rundir import CONFIG, config_data, interrupted_run, snapshot
from flatplay import runs
from plan.config import PlannerConfig, RunConfig

IDENT = st.text(string.ascii_lowercase + "_", min_size=1, max_size=12)
WRONG_TYPE = st.one_of(st.lists(st.integers(), min_size=1, max_size=3), st.dictionaries(IDENT, st.integers(),
                                                                                        min_size=1, max_size=2))
NOT_FINITE = st.sampled_from([float("nan"), float("inf"), float("-inf")])

# (section, key) -> values that must be refused (the base config: horizon 4, 24 trajectories)
BAD_VALUES = {
    ("planner", "horizon"): st.one_of(st.integers(max_value=0), WRONG_TYPE, st.floats(0.1, 9.9).filter(
        lambda v: v != int(v))),
    ("planner", "n_trajectories"): st.one_of(st.integers(max_value=0), st.integers(-10 ** 6, 4), WRONG_TYPE),
    ("planner", "elites_size"): st.one_of(st.integers(max_value=0), st.integers(25, 10 ** 6), WRONG_TYPE),
    ("planner", "n_inner_iterations"): st.one_of(st.integers(max_value=0), WRONG_TYPE),
    ("planner", "init_std"): st.one_of(st.floats(max_value=0.0, allow_nan=False), NOT_FINITE.filter(
        lambda v: v != float("inf"))),
    ("planner", "alpha"): st.one_of(st.floats(min_value=1.0, exclude_min=True), st.floats(max_value=0.0,
                                                                                           exclude_max=True)),
    ("planner", "fraction_elites_reused"): st.floats(min_value=1.0, exclude_min=True, allow_nan=False),
    ("planner", "noise_beta"): st.floats(max_value=0.0, exclude_max=True, allow_nan=False),
    ("planner", "factor_decrease_num"): st.floats(max_value=1.0, exclude_max=True, allow_nan=False),
    ("planner", "discount_factor"): st.floats(max_value=0.0, allow_nan=False),
    ("planner", "cost_along_trajectory"): IDENT.filter(lambda v: v not in ("sum", "best", "last")),
    ("planner", "keep_previous_elites"): WRONG_TYPE,
    ("run", "max_steps"): st.one_of(st.integers(max_value=0), WRONG_TYPE),
    ("run", "seed"): st.one_of(st.integers(max_value=-1), WRONG_TYPE),
    ("run", "animation_fps"): st.one_of(st.integers(max_value=0), WRONG_TYPE),
    ("run", "animation_frames"): st.integers(max_value=0),
    ("run", "reward_threshold"): st.just(float("nan")),
    ("env", "name"): IDENT.filter(lambda v: v not in ("shapegrid", "tangram")),
    ("env", "params"): st.dictionaries(IDENT.map(lambda k: "x" + k), st.integers(), min_size=1, max_size=2),
}
UNKNOWN_KEYS = [("planner", PlannerConfig), ("run", RunConfig)]


@st.composite
def bad_configs(draw):
    """The small valid config with one refusal-worthy change (and maybe a harmless one)."""
    data = copy.deepcopy(CONFIG)
    if draw(st.booleans()):  # a harmless change too: the refusal must not depend on the rest
        data["run"]["max_steps"] = draw(st.integers(1, 3))
    kind = draw(st.sampled_from(["value", "unknown key", "not a mapping", "term", "garbage"]))
    if kind == "value":
        section, key = draw(st.sampled_from(sorted(BAD_VALUES)))
        data[section][key] = draw(BAD_VALUES[section, key])
    elif kind == "unknown key":
        section, cls = draw(st.sampled_from(UNKNOWN_KEYS))
        key = draw(IDENT.filter(lambda k: k not in cls.__dataclass_fields__))
        data[section][key] = draw(st.integers())
    elif kind == "not a mapping":
        data[draw(st.sampled_from(["env", "planner", "run"]))] = draw(st.one_of(st.integers(), st.lists(
            st.integers(), min_size=1)))
    elif kind == "term":
        change = draw(st.sampled_from(["all off", "typo in params", "semantics without scorer",
                                       "closeness without target", "weight not finite"]))
        regularity = data["reward"]["regularity"]
        if change == "all off":
            regularity["weight"] = 0.0
        elif change == "typo in params":
            regularity["params"][draw(IDENT.filter(lambda k: k not in ("precision", "granularity", "normalize",
                                                                          "distance", "core")))] = 1
        elif change == "semantics without scorer":
            data["reward"]["semantics"] = {"weight": draw(st.floats(0.1, 5.0))}
        elif change == "closeness without target":
            data["reward"]["closeness"] = {"weight": draw(st.floats(0.1, 5.0))}
        else:
            regularity["weight"] = draw(NOT_FINITE)
    else:
        return draw(st.sampled_from(["{[ unclosed", "- a\n- list\n", "just words", "", "env: {name: [\n"]))
    return yaml.safe_dump(data)


def call(*args):
    """``flatplay plan ARGS`` in this process: (status, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = flatplay_main(["plan", *[str(a) for a in args]])
    return code, err.getvalue()


def assert_contract(code, err):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flatplay plan: error: ") and len(lines[0]) > 25, err


@given(text=bad_configs())
def test_bad_configs_are_refused_by_the_contract(text):
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "cfg.yaml"
        cfg.write_text(text)
        out = Path(tmp) / "run"
        assert_contract(*call("--config", cfg, "--out", out))
        assert not out.exists()


def _cli(value):
    return json.dumps(value) if not isinstance(value, str) else value


@st.composite
def bad_overrides(draw):
    kind = draw(st.sampled_from(["value", "unknown option", "unknown key", "seeds", "out"]))
    if kind == "value":
        section, key = draw(st.sampled_from(sorted(k for k in BAD_VALUES if k[0] != "env")))
        return [f"--{section}.{key}", _cli(draw(BAD_VALUES[section, key]))]
    if kind == "unknown option":
        return [f"--{draw(IDENT.filter(lambda k: k not in ('config', 'out', 'resume', 'seeds', 'help', 'wandb')))}"]
    if kind == "unknown key":
        section, cls = draw(st.sampled_from(UNKNOWN_KEYS))
        return [f"--{section}.{draw(IDENT.filter(lambda k: k not in cls.__dataclass_fields__))}", "1"]
    if kind == "seeds":
        lo = draw(st.integers(0, 50))
        return ["--seeds", draw(st.one_of(
            st.builds(lambda hi: f"{lo}-{hi}", st.integers(lo + 10_000, 10 ** 15)),  # too many
            st.builds(lambda hi: f"{lo + hi + 1}-{lo}", st.integers(0, 5)),  # decreasing
            st.builds(lambda k: f"{k},{k}", st.integers(0, 99)),  # twice the same
            st.text(string.ascii_letters + ",-", min_size=1, max_size=8).filter(
                lambda t: not any(c.isdigit() for c in t)),
        ))]
    return ["--out", draw(st.sampled_from(["", "/dev/null", "/proc/self/flatplay", "/sys/x"]))]


@given(extra=bad_overrides())
def test_bad_overrides_are_refused_by_the_contract(extra):
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "cfg.yaml"
        cfg.write_text(yaml.safe_dump(config_data()))
        out = Path(tmp) / "run"
        args = ["--config", cfg, "--out", out, *extra]
        assert_contract(*call(*args))
        assert not out.exists()


# --- damaged run directories -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cut(tmp_path_factory):
    """A run interrupted after step 3 of 5, and its config file."""
    base = tmp_path_factory.mktemp("fuzz")
    (base / "cfg.yaml").write_text(yaml.safe_dump(config_data(max_steps=5)))
    return interrupted_run(base / "cut", at=3, max_steps=5), base / "cfg.yaml"


def _rewrite_npz(path, change):
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    change(arrays)
    atomic.write_npz(path, **arrays)


NPZ_KEYS = list(runs.STATE_KEYS)
FILES = [runs.RESUME, runs.STEPS, "resume_cache/000001.npz", "resume_cache/000003.npz", runs.CONFIG]


@st.composite
def damages(draw):
    """A function that damages a copy of the interrupted run, one way among many."""
    kind = draw(st.sampled_from(["truncate", "random bytes", "resume entry", "step line", "stray file", "config"]))
    if kind == "truncate":
        name = draw(st.sampled_from(FILES[:4]))
        frac = draw(st.floats(0.0, 0.97))
        return lambda d: (d / name).write_bytes((d / name).read_bytes()[:int(frac * ((d / name).stat().st_size - 2))])
    if kind == "random bytes":
        name = draw(st.sampled_from(FILES))
        data = draw(st.binary(min_size=1, max_size=3000))
        return lambda d: (d / name).write_bytes(data)
    if kind == "resume entry":
        key = draw(st.sampled_from(NPZ_KEYS))
        how = draw(st.sampled_from(["delete", "wrong shape", "wrong dtype", "nan", "noise", "text"]))
        noise = draw(st.floats(0.01, 100.0))

        def change(arrays):
            a = arrays[key]
            if how == "delete" or (how in ("nan", "noise") and a.dtype.kind != "f") or (how == "noise" and key in (
                    "icem_mean", "icem_elites")):
                arrays.pop(key)  # (a different planner mean would be a valid resume state)
            elif how == "wrong shape":
                arrays[key] = np.zeros(a.shape + (2,), dtype=a.dtype)
            elif how == "wrong dtype":
                arrays[key] = (a.astype(np.complex128) if a.dtype.kind != "c" and a.dtype.kind != "U"
                               else np.zeros(3))
            elif how == "nan" and a.size:
                arrays[key] = np.where(np.arange(a.size).reshape(a.shape) == a.size // 2, np.nan, a)
            elif how == "noise" and a.size:  # one entry: a middle state, or an action its record disagrees with
                arrays[key] = np.where(np.arange(a.size).reshape(a.shape) == a.size // 2, a + noise, a)
            else:
                arrays[key] = np.array("{" + str(noise))
        return lambda d: _rewrite_npz(d / runs.RESUME, change)
    if kind == "step line":
        index = draw(st.integers(0, 2))
        how = draw(st.sampled_from(["garble", "delete", "duplicate", "step", "action", "valid", "terms"]))
        junk = draw(st.text(min_size=1, max_size=30).filter(lambda t: not set(t) & {"\n", "\r"} and t != "regularity"))

        def edit(lines):
            rec = json.loads(lines[index])
            if how == "garble":
                lines[index] = "}" + junk
            elif how == "delete":
                del lines[index]
            elif how == "duplicate":
                lines += [lines[index]] * 2
            elif how == "step":
                rec["step"] = rec["step"] + 1 + len(junk)
            elif how == "action":
                rec["action"] = [v + 1.0 for v in rec["action"]]
            elif how == "valid":
                rec["valid"] = junk
            else:
                rec["terms"] = {junk: 1.0}
            if how in ("step", "action", "valid", "terms"):
                lines[index] = json.dumps(rec)
            return lines

        def damage(d):
            lines = (d / runs.STEPS).read_text().splitlines()
            (d / runs.STEPS).write_text("\n".join(edit(lines)) + "\n")
        return damage
    if kind == "stray file":
        name = draw(st.text(string.ascii_letters + string.digits + "_-.", min_size=1, max_size=14).filter(
            lambda n: not n.startswith(".") and runs.CHUNK.fullmatch(n) is None))
        return lambda d: (d / runs.CACHE_DIR / name).write_bytes(b"stray")
    key = draw(st.sampled_from([("planner", "horizon"), ("run", "seed"), ("env", "params")]))

    def change_config(d):
        saved = yaml.safe_load((d / runs.CONFIG).read_text())
        saved[key[0]][key[1]] = {"x": 1} if key == ("env", "params") else saved[key[0]][key[1]] + 1
        (d / runs.CONFIG).write_text(yaml.safe_dump(saved, sort_keys=False))
    return change_config


@given(damage=damages())
def test_damaged_run_directories_are_refused_and_left_unchanged(cut, damage):
    run_dir, cfg = cut
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cut"
        shutil.copytree(run_dir, out)
        damage(out)
        before = snapshot(out)
        assert_contract(*call("--config", cfg, "--out", out, "--resume"))
        assert snapshot(out) == before
