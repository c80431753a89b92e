"""Every documented command works on a fresh clone (issue 16).

What counts as a documented command (the rule; README.md first, then docs/*.md by name, each in
document order):

* **Shell blocks**: fenced code blocks whose info string is ``bash``, ``sh``, ``shell`` or
  ``console``, and untagged fenced blocks in which every line (after comments are stripped) starts
  with a command word (:data:`COMMAND_WORDS`, e.g. ``flatplay``, ``python``, ``bash``; an untagged
  layout listing such as ``flatplay/  the core: ...`` is not one). In a block, lines ending in ``\\``
  are joined with the next, ``# comments`` outside quotes are stripped, a leading ``$ `` prompt is
  dropped (in ``console`` blocks only ``$ `` lines are commands, the rest is output), and every
  remaining non-empty line is one command.
* **Python blocks**: fenced ``python`` blocks run as scripts.
* **Inline code** (```flatplay plan ...``` in a sentence) is not run: it is often a usage pattern with
  placeholders (``flatplay register IMAGE``). Instead every inline ``flatplay SUB ...`` must name a
  real subcommand whose ``--help`` lists each ``--option`` it shows, every ``bash scripts/...`` and
  repository path in inline code must exist, and so must every relative link and picture.

How they run (``-m docs``; several minutes, so the normal suite skips it): the tracked and untracked
non-ignored files are copied into a temporary folder (what a clone holds once the work tree is
committed; no ``runs/``), ``.venv`` there is a link to the virtual environment running this test
(nothing is installed; the copy's scripts/setup.sh is a stub, so no script can pip-install the copy
into it) and ``PYTHONPATH`` points at the copy, so the copy's code runs. Every command
runs there with ``bash -c`` in document order (a later command may use what an earlier one wrote,
e.g. a checkpoint) under ``FLATPLAY_SHORT=1``, the short mode of :mod:`flatplay.short` that caps
steps, planner budgets, epochs, batches and sample counts in the config loaders of plan, demo,
compare, sweep and train (and so in the study scripts that call them), with ``WANDB_MODE=offline``
and ``FLATPLAY_BENCH_TINY=1`` (the tests/bench scripts' tiny sizes).
Each must exit 0.

Adaptations, all listed here with their reason: :data:`SKIPPED` (not run: installs, the test suite
itself, things this machine cannot have) and :data:`REPLACED` (run in the nearest runnable form:
GPUs -> one CPU device, a Ray cluster -> a local Ray, wandb online -> offline, ``demo.sh`` ->
the ``flatplay demo`` it runs). Real CLIP weights (any ``openclip:MODEL:PRETRAINED`` spec, in a
command or in the copy's configs/) become a tiny random open_clip model saved locally
(``openclip:local-dir:DIR``, :func:`make_stand_in_clip`). Placeholders get fixtures: a missing input image
(``my_digit.png``, ``a.png``) is a digit drawn black on white; a path with ``...``
(``runs/train/.../last.ckpt``) is the newest file the earlier commands wrote that matches it.

``python tests/test_documented_commands.py`` lists the commands found and what would be run.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHELL_TAGS = ("bash", "sh", "shell", "console")
COMMAND_WORDS = ("flatplay", ".venv/bin/flatplay", "python", "python3", ".venv/bin/python", "bash", "sh",
                 "pip", "git", "cd", "export", "ray", "wandb", "pytest", ".venv/bin/pytest")
TIMEOUT_S = 1200  # one command (a study script trains 12 short models)

# (regex on the command, reason): documented commands that are not run
SKIPPED: list[tuple[str, str]] = [
    (r"^((ba)?sh )?(\./)?scripts/test\.sh\b", "runs the test suite, which holds this test (recursion); CI runs it"),
    (r"^((ba)?sh )?(\./)?scripts/setup\.sh\b", "the install itself (pip into .venv); this test reuses the installed .venv"),
    (r"^(\S+/)?pip3? install\b|^python3? -m (pip|venv)\b", "an install command"),
    (r"^git clone\b|^cd flatplay\b", "the fresh clone itself is what this test makes"),
    (r"\bmake_builtin\.sh\b.*--check\b", "byte-identity needs the full training; CI's -m rebuild step runs it"),
    (r"^ray (start|stop|up|down)\b", "needs a Ray cluster"),
    (r"^wandb (login|sync)\b", "needs the network (wandb online)"),
]

# (regex, replacement, reason): run in the nearest runnable form
REPLACED: list[tuple[str, str, str]] = [
    (r"^((ba)?sh )?(\./)?scripts/demo\.sh\b", "flatplay demo",
     "demo.sh = setup.sh (the install; not run on the shared .venv) + the flatplay demo it runs"),
    (r"(\bmake_builtin\.sh\b.*?)\s--install\b", r"\1", "--install would replace the copy's shipped model by a short-mode one"),
    (r"--trainer\.devices[ =](?!1\b)\d+", "--trainer.devices 1 --trainer.accelerator cpu", "needs GPUs: one CPU device"),
    (r"--trainer\.num_nodes[ =]\d+", "", "needs several nodes"),
    (r"--trainer\.accelerator[ =](gpu|cuda|tpu)\b", "--trainer.accelerator cpu", "needs a GPU"),
    (r"--device[ =]cuda(:\d+)?\b", "--device cpu", "needs a GPU"),
    (r"\s--address[ =]\S+", "", "needs a Ray cluster: a local Ray instead"),
    (r"\bADDRESS=\S+\s", "", "needs a Ray cluster: a local Ray instead"),
    (r"(--wandb|--run\.wandb\.mode)[ =]online\b", r"\1 offline", "wandb online needs the network: offline"),
]

CLIP_SPEC = re.compile(r"openclip:(?!local-dir:)[^\s'\"`,\]}]+")  # a real CLIP: model + weights or hub tag
IMAGE = re.compile(r"\.(png|jpe?g|gif)$", re.IGNORECASE)
OUTPUT_OPTIONS = ("--out", "-o", "--json", "--table_md", "--save", "--output")


# --- finding the commands ---------------------------------------------------------------------------
@dataclass
class Block:
    doc: str
    line: int  # 1-based line of the opening fence
    tag: str
    lines: list[tuple[int, str]]  # (line number, text)


@dataclass
class Command:
    doc: str
    line: int
    text: str  # as documented (continuations joined, comment stripped)
    kind: str = "shell"  # shell | python
    run: str | None = None  # what runs (after REPLACED), None when skipped
    reasons: list[str] = field(default_factory=list)

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"


def documents(root: Path = ROOT) -> list[Path]:
    """README.md, then docs/*.md by name."""
    docs = [root / "README.md"] if (root / "README.md").exists() else []
    return docs + sorted((root / "docs").glob("*.md"))


def fenced_blocks(text: str, doc: str = "") -> list[Block]:
    """The fenced code blocks of a markdown text (``` or ~~~ fences, up to 3 spaces of indent)."""
    blocks, current, fence = [], None, None
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.lstrip(" ")
        indent = len(line) - len(stripped)
        if current is None:
            m = re.match(r"(`{3,}|~{3,})\s*([^`\s]*)", stripped)
            if m and indent <= 3:
                fence = m.group(1)
                current = Block(doc, number, m.group(2).lower(), [])
        elif stripped.startswith(fence) and not stripped[len(fence):].strip():
            blocks.append(current)
            current = None
        else:
            current.lines.append((number, line))
    return blocks


def strip_comment(line: str) -> str:
    """``line`` without its ``# comment`` (a ``#`` outside quotes at the start or after a blank)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
            elif ch == "\\" and quote == '"':
                continue
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def _first_word(line: str) -> str:
    try:
        words = shlex.split(line)
    except ValueError:
        words = line.split()
    while words and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", words[0]):  # VAR=value cmd
        words = words[1:]
    return words[0] if words else ""


def block_commands(block: Block) -> list[Command]:
    """The commands of one fenced block (see the module docstring for the rule)."""
    if block.tag == "python":
        code = "\n".join(text for _, text in block.lines)
        return [Command(block.doc, block.line + 1, code, kind="python")] if code.strip() else []
    if block.tag not in SHELL_TAGS + ("",):
        return []
    lines: list[tuple[int, str]] = []
    pending: tuple[int, str] | None = None
    for number, raw in block.lines:
        text = raw.strip()
        if block.tag == "console":
            if pending is None and not text.startswith("$ "):
                continue
        if pending is None and text.startswith("$ "):
            text = text[2:]
        if pending is not None:
            number, text = pending[0], pending[1] + " " + text
            pending = None
        if text.endswith("\\"):
            pending = (number, text[:-1].rstrip())
            continue
        text = strip_comment(text).strip()
        if text:
            lines.append((number, text))
    if pending is not None and strip_comment(pending[1]).strip():
        lines.append((pending[0], strip_comment(pending[1]).strip()))
    if block.tag == "" and (not lines or not all(_first_word(t) in COMMAND_WORDS for _, t in lines)):
        return []  # an untagged block that is not a list of commands (a layout, output)
    return [Command(block.doc, number, " ".join(text.split())) for number, text in lines]


def adapt(command: Command) -> Command:
    """Apply :data:`SKIPPED` and :data:`REPLACED` (the CLIP spec is swapped at run time)."""
    if command.kind == "python":
        command.run = command.text
        return command
    for pattern, reason in SKIPPED:
        if re.search(pattern, command.text):
            command.run, command.reasons = None, [reason]
            return command
    text = command.text
    for pattern, replacement, reason in REPLACED:
        new = re.sub(pattern, replacement, text)
        if new != text:
            text = " ".join(new.split())
            command.reasons.append(reason)
    if CLIP_SPEC.search(text):
        command.reasons.append("real CLIP weights: a tiny random open_clip model in their place")
    command.run = text
    return command


def documented_commands(root: Path = ROOT) -> list[Command]:
    """Every documented command of :func:`documents`, adapted, in order."""
    out = []
    for path in documents(root):
        rel = path.relative_to(root).as_posix()
        for block in fenced_blocks(path.read_text(encoding="utf-8"), rel):
            out += [adapt(c) for c in block_commands(block)]
    return out


def inline_spans(text: str) -> list[tuple[int, str]]:
    """(line, text) of every inline code span outside fenced blocks (spans may wrap lines)."""
    fenced = set()
    for block in fenced_blocks(text):
        fenced.update(range(block.line, block.line + len(block.lines) + 2))
    kept = "\n".join("" if i in fenced else line for i, line in enumerate(text.splitlines(), 1))
    spans = []
    for m in re.finditer(r"(?<!`)`([^`]+)`(?!`)", kept):
        spans.append((kept.count("\n", 0, m.start()) + 1, " ".join(m.group(1).split())))
    return spans


# --- fast checks (the normal suite) -----------------------------------------------------------------
def test_fenced_blocks_give_one_command_per_line_with_continuations_joined_and_comments_stripped():
    text = "\n".join([
        "intro `flatplay demo` inline",
        "```bash",
        "bash scripts/demo.sh     # set up .venv",
        "flatplay score openclip:ViT-L-14:/w.pt a.png \\",
        "    --prefix \"A tangram # of a \" --tau 0.01   # comment",
        "",
        "```",
        "```",
        "flatplay/   the core: envs/",
        "plan/       iCEM",
        "```",
        "```",
        "python -m flatplay.judges.calibrate            # writes calibration.json",
        "FOO=1 flatplay judge runs/demo",
        "```",
        "```console",
        "$ flatplay judge runs/x",
        "runs/x: '3' (0.91)",
        "```",
        "```python",
        "import flatplay",
        "```",
        "```yaml",
        "run: {max_steps: 3}",
        "```",
    ])
    blocks = fenced_blocks(text, "X.md")
    assert [b.tag for b in blocks] == ["bash", "", "", "console", "python", "yaml"]
    cmds = [c for b in blocks for c in block_commands(b)]
    assert [(c.line, c.text, c.kind) for c in cmds] == [
        (3, "bash scripts/demo.sh", "shell"),
        (4, 'flatplay score openclip:ViT-L-14:/w.pt a.png --prefix "A tangram # of a " --tau 0.01', "shell"),
        (13, "python -m flatplay.judges.calibrate", "shell"),
        (14, "FOO=1 flatplay judge runs/demo", "shell"),
        (17, "flatplay judge runs/x", "shell"),
        (21, "import flatplay", "python"),
    ]
    assert inline_spans(text) == [(1, "flatplay demo")]


def test_adaptations_skip_installs_and_replace_what_needs_gpus_clusters_or_the_network():
    def run(text):
        return adapt(Command("X.md", 1, text)).run

    assert run("bash scripts/test.sh") is None and run("./scripts/setup.sh") is None
    assert run("bash scripts/demo.sh --seed 3") == "flatplay demo --seed 3"
    assert run("flatplay train --config c.yaml --trainer.devices 4 --trainer.strategy ddp") == \
        "flatplay train --config c.yaml --trainer.devices 1 --trainer.accelerator cpu --trainer.strategy ddp"
    assert run("flatplay sweep --config s.yaml --executor ray --address auto --out d") == \
        "flatplay sweep --config s.yaml --executor ray --out d"
    assert run("EXECUTOR=ray ADDRESS=auto bash scripts/section33_study.sh") == "EXECUTOR=ray bash scripts/section33_study.sh"
    assert run("flatplay demo --wandb online") == "flatplay demo --wandb offline"
    assert run("bash scripts/make_builtin.sh --check") is None
    assert run("bash scripts/make_builtin.sh --install") == "bash scripts/make_builtin.sh"
    assert run("flatplay plan --config x.yaml --out runs/x") == "flatplay plan --config x.yaml --out runs/x"


def test_links_pictures_and_repository_paths_in_the_docs_exist():
    """Relative links/pictures and repository paths in inline code (``configs/...``, ``docs/...``,
    ``scripts/...``) name files that exist (globs must match; placeholders such as ``...``, ``NAME`` or
    ``<name>`` are skipped)."""
    missing = []
    tops = ("configs/", "docs/", "scripts/", "tests/", "flatplay/", "plan/", "train/", ".ci/")
    for path in documents():
        rel = path.relative_to(ROOT).as_posix()
        text = path.read_text(encoding="utf-8")
        for m in re.finditer(r"!?\[[^\]]*\]\(([^)\s]+)\)", text):
            target = m.group(1).split("#")[0]
            if target and not re.match(r"^[a-z]+:", target) and not (path.parent / target).exists():
                missing.append(f"{rel}:{text.count(chr(10), 0, m.start()) + 1}: link {target}")
        for line, span in inline_spans(text):
            for word in span.split():
                word = word.strip("(),;:")
                if not word.startswith(tops) or "..." in word or re.search(r"[A-Z]{3,}|<\w+>", word):
                    continue
                if not (list(ROOT.glob(word)) if any(c in word for c in "*?[") else (ROOT / word).exists()):
                    missing.append(f"{rel}:{line}: `{span}` names {word}")
    assert not missing, "documented paths that do not exist:\n" + "\n".join(missing)


def test_short_mode_rules_cap_numbers_lists_and_seed_texts():
    from flatplay import short

    assert [short.at_most(3)(v) for v in (120, 2, 2.5, None, True, "x")] == [3, 2, 2.5, None, True, "x"]
    assert [short.first(2)(v) for v in ("0-9", "3-9,11", "7", "1,4,7", [4, 8, 16], None, "abc")] == \
        ["0,1", "3,4", "7", "1,4", [4, 8], None, "abc"]
    assert [short.batches(2)(v) for v in (None, 1.0, 0.5, 10, 1)] == [2, 2, 2, 2, 1]
    config = {"samples": {"n_random": 500, "n_true": 4}, "resolution": {"sizes": [7, 14, 21, 28]}, "seed": 0}
    assert short.apply("compare", config, environ={}) == []  # off: nothing changes
    assert short.apply("compare", config, environ={"FLATPLAY_SHORT": "1"}, quiet=True) == \
        ["samples.n_random 500 -> 16", "resolution.sizes [7, 14, 21, 28] -> [7, 14]"]
    assert config == {"samples": {"n_random": 16, "n_true": 4}, "resolution": {"sizes": [7, 14]}, "seed": 0}
    assert not short.enabled({"FLATPLAY_SHORT": "0"}) and short.enabled({"FLATPLAY_SHORT": "yes"})


def test_short_mode_caps_each_config_loader(monkeypatch):
    """FLATPLAY_SHORT=1 reaches the plan parser (and so demo and sweep runs) and the sweep parser, and
    leaves smaller values as they are."""
    from plan.cli import parse
    from plan.sweep.cli import parse as parse_sweep

    argv = ["--config", str(ROOT / "configs/plan/demo.yaml"), "--seeds", "0-9", "--planner.horizon", "2"]
    cfg, ns = parse(argv)
    assert (cfg.run.max_steps, cfg.planner.horizon, ns.seeds) == (120, 2, "0-9")
    monkeypatch.setenv("FLATPLAY_SHORT", "1")
    cfg, ns = parse(argv)
    assert (cfg.run.max_steps, cfg.planner.horizon, cfg.planner.n_trajectories) == (3, 2, 16)
    assert (cfg.planner.n_inner_iterations, cfg.planner.elites_size, ns.seeds) == (1, 4, "0,1")
    sweep, _ = parse_sweep(["--config", str(ROOT / "configs/sweep/section33.yaml")])
    assert sweep.seed_list() == [0] and [len(a.values) for a in sweep.axes] == [2, 2, 2]


# --- the documented commands, run -------------------------------------------------------------------
def repository_files(root: Path = ROOT) -> list[str]:
    """Tracked and untracked non-ignored files that exist in the work tree (a clone of it committed)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=root,
                         capture_output=True, check=True).stdout.decode()
    return sorted({f for f in out.split("\0") if f and (root / f).is_file()})


def fresh_copy(dest: Path, root: Path = ROOT) -> Path:
    for rel in repository_files(root):
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, dest / rel)
    (dest / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    shared = root.parent / "shared"  # ../shared/data/mnist: builtin:digits' training data (CI has it too)
    if shared.is_dir() and not (dest.parent / "shared").exists():
        (dest.parent / "shared").symlink_to(shared, target_is_directory=True)
    setup = dest / "scripts" / "setup.sh"
    if setup.exists():  # a script that calls it must not pip-install the copy into the shared .venv
        setup.write_text("#!/usr/bin/env bash\necho 'setup.sh: skipped (the documented-commands test reuses .venv)'\n")
    return dest


def swap_clip_specs(copy: Path, tiny_spec: str) -> list[str]:
    """Every real CLIP spec in the copy's configs/ -> the tiny local model; the files changed."""
    changed = []
    for path in sorted((copy / "configs").rglob("*.yaml")):
        text = path.read_text(encoding="utf-8")
        new = CLIP_SPEC.sub(tiny_spec, text)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(path.relative_to(copy).as_posix())
    return changed


def write_digit_image(path: Path, digit: int = 3) -> None:
    """A scanned-looking digit: scikit-learn's 8 x 8 digit ``digit``, black on white, 128 x 128 px."""
    import numpy as np
    from PIL import Image
    from sklearn.datasets import load_digits

    data = load_digits()
    img = data.images[int(np.flatnonzero(data.target == digit)[0])] / 16.0
    grey = (255 * (1.0 - img)).astype(np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(grey).resize((128, 128), Image.BILINEAR).save(path)


def make_stand_in_clip(path: Path) -> str:
    """The tiny random open_clip model that stands in for real CLIP weights: tests/helpers_clip.py's
    tiny config (embed 32, width 64) with the input size (224 px) of ViT-B/32 and ViT-L/14 and 12 vision
    blocks, so the documented ``image_size`` and ``train_last_k`` fit it; returns
    ``openclip:local-dir:PATH``."""
    import json

    import open_clip
    import torch
    from safetensors.torch import save_file

    from helpers_clip import tiny_clip_cfg

    cfg = tiny_clip_cfg(image_size=224)
    cfg["vision_cfg"]["layers"] = 12
    path.mkdir(parents=True, exist_ok=True)
    (path / "open_clip_config.json").write_text(json.dumps({"model_cfg": cfg, "preprocess_cfg": {}}))
    torch.manual_seed(0)
    model = open_clip.create_model(f"local-dir:{path}")  # no weights yet: random initialisation
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, str(path / "open_clip_model.safetensors"))
    return f"openclip:local-dir:{path}"


def add_fixtures(text: str, copy: Path) -> tuple[str, list[str]]:
    """Make the placeholders of one command real in ``copy``: missing input images are drawn,
    ``...`` paths resolved to the newest matching file; returns (command, notes)."""
    notes = []
    try:
        words = shlex.split(text)
    except ValueError:
        return text, notes
    for i, word in enumerate(words):
        if "..." in word and "/" in word:
            pattern = re.sub(r"/\.\.\./", "/**/", word)
            found = sorted(copy.glob(pattern), key=lambda p: p.stat().st_mtime)
            if found:
                rel = found[-1].relative_to(copy).as_posix()
                text = text.replace(word, rel)
                notes.append(f"{word} -> {rel}")
            else:
                notes.append(f"{word}: no file matches (an earlier command should write it)")
        elif IMAGE.search(word) and not word.startswith("-") and "*" not in word \
                and (i == 0 or words[i - 1] not in OUTPUT_OPTIONS) and not (copy / word).exists():
            write_digit_image(copy / word)
            notes.append(f"{word}: a digit image drawn for it")
    return text, notes


def run_environment(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONSTARTUP", None)
    env.update({"FLATPLAY_SHORT": "1", "FLATPLAY_BENCH_TINY": "1", "WANDB_MODE": "offline", "WANDB_SILENT": "true", "MPLBACKEND": "Agg",
                "PYTHONPATH": str(copy), "PATH": f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}",
                "OMP_NUM_THREADS": env.get("OMP_NUM_THREADS", "1"), "PYTHONHASHSEED": "0"})
    return env


def run_one(command: Command, copy: Path, env: dict[str, str], tiny_spec: str) -> tuple[int, str, float, str]:
    """Run one adapted command in ``copy``: (exit status, output tail, seconds, what ran)."""
    t0 = time.perf_counter()
    if command.kind == "python":
        argv, shown = [sys.executable, "-"], "python - <<block>>"
        stdin = command.run
    else:
        text = CLIP_SPEC.sub(tiny_spec, command.run)
        text, notes = add_fixtures(text, copy)
        command.reasons += notes
        argv, shown, stdin = ["bash", "-o", "pipefail", "-c", text], text, None
    try:
        proc = subprocess.run(argv, cwd=copy, env=env, input=stdin, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
        rc, output = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as e:
        rc, output = 124, f"timed out after {TIMEOUT_S} s\n{e.stdout or ''}{e.stderr or ''}"
    tail = "\n".join(output.strip().splitlines()[-25:])
    return rc, tail, time.perf_counter() - t0, shown


@pytest.fixture
def docs_selected(request):
    if "docs" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("runs every documented command (minutes): select it with -m docs")


@pytest.mark.docs
def test_every_documented_command_works_on_a_fresh_copy(docs_selected, tmp_path):
    commands = documented_commands()
    assert commands, "no documented commands found in README.md and docs/*.md"
    copy = fresh_copy(tmp_path / "clone")
    tiny_spec = make_stand_in_clip(tmp_path / "tiny_clip")
    swapped = swap_clip_specs(copy, tiny_spec)
    env = run_environment(copy)
    report, failures = [], []
    total = time.perf_counter()
    for command in commands:
        if command.run is None:
            report.append(f"SKIP {command.where}: {command.text}  ({'; '.join(command.reasons)})")
            continue
        rc, tail, seconds, shown = run_one(command, copy, env, tiny_spec)
        status = "ok  " if rc == 0 else f"FAIL({rc})"
        label = command.text if command.kind == "shell" else "python block"
        report.append(f"{status} {command.where} {seconds:6.1f} s: {label}"
                      + (f"\n       ran: {shown}" if command.kind == "shell" and shown != command.text else "")
                      + (f"\n       ({'; '.join(command.reasons)})" if command.reasons else ""))
        if rc != 0:
            failures.append(f"{command.where}: {shown}\n  exit {rc}; last lines:\n    "
                            + tail.replace("\n", "\n    "))
    report.append(f"{len(commands)} commands, {sum(c.run is None for c in commands)} skipped, "
                  f"{len(failures)} failed, {time.perf_counter() - total:.0f} s; CLIP specs swapped in {swapped}")
    print("\n".join(report))
    assert not failures, "documented commands that fail on a fresh copy:\n\n" + "\n\n".join(failures) \
        + "\n\nall commands:\n" + "\n".join(report)


@pytest.mark.docs
def test_inline_flatplay_commands_name_real_subcommands_and_options(docs_selected):
    """Every inline ``flatplay SUB --opt ...`` (not a printed line ``flatplay SUB: ...`` nor a
    placeholder ``flatplay CMD``) names a subcommand of ``flatplay`` whose ``--help``
    lists each option (or, for a dotted ``--a.b.c``, one of its parents ``--a.b`` / ``--a``); for
    ``train`` the full Lightning help (``train fit --help``)."""
    from flatplay.cli import COMMANDS

    helps: dict[str, str] = {}
    bad = []
    for path in documents():
        rel = path.relative_to(ROOT).as_posix()
        for line, span in inline_spans(path.read_text(encoding="utf-8")):
            words = span.split()
            if not words or words[0] not in ("flatplay", ".venv/bin/flatplay") or len(words) < 2:
                continue
            sub = words[1]
            if sub.startswith("-") or sub.endswith(":") or re.fullmatch(r"[A-Z]+", sub):
                continue  # flatplay --help; a printed line ("flatplay plan: ..."); a placeholder (flatplay CMD)
            if sub not in COMMANDS:
                bad.append(f"{rel}:{line}: `{span}`: no subcommand {sub!r}")
                continue
            if sub not in helps:
                argv = [sys.executable, "-m", "flatplay.cli", sub] + (["fit"] if sub == "train" else []) + ["--help"]
                helps[sub] = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=300,
                                            env={**os.environ, "COLUMNS": "300"}).stdout
            for word in words[2:]:
                option = word.split("=", 1)[0]
                if not option.startswith("--"):
                    continue
                parts = option.split(".")
                if not any(re.search(re.escape(".".join(parts[:k])) + r"(?![\w-])", helps[sub])
                           for k in range(len(parts), 0, -1)):
                    bad.append(f"{rel}:{line}: `{span}`: flatplay {sub} has no option {option}")
    assert not bad, "\n".join(bad)


if __name__ == "__main__":
    for c in documented_commands():
        if c.run is None:
            print(f"SKIP {c.where}: {c.text}\n     ({'; '.join(c.reasons)})")
        else:
            shown = c.run if c.kind == "shell" else "<python block>"
            print(f"RUN  {c.where}: {shown}" + (f"\n     ({'; '.join(c.reasons)})" if c.reasons else ""))
