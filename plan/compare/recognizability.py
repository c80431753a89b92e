"""``flatplay agreement``: the recognizability study (issue 12, Section 3; docs/recognizability.md).

For each env of the study config (configs/compare/recognizability.yaml) and each of its reward
models: free play from one plan config, the same planner settings for every model, seeds 0..n-1
(``flatplay plan --seeds``, into ``OUT/<env>/<model id>/seed_K``); then the agreement table of
:mod:`plan.compare.agreement` (the judge against the reward model's top class) and a montage of the
final creations, each captioned with the reward model's class and probability and the judge's
verdict. Outputs per env: ``OUT/<env>/agreement.json``, ``agreement.md``, ``montage.png``; with
``--doc FILE`` the env's generated section of that markdown file (between its :func:`markers`) is
replaced and the montage is copied next to it (``<file stem>_<env>.png``).

Runs are played with ``--resume``, so a second call plays only what is missing and leaves finished
runs untouched (a run directory played with another config is refused: remove it to replay).

Config::

    out: runs/recognizability
    seeds: 0-9
    fooled_prob: 0.9                     # "fooled": top prob >= this and not recognized
    bootstrap: {n: 1000, level: 0.95, seed: 0}
    envs:
      - name: shapegrid                  # the folder under out, and the montage's name
        title: ShapeGridWorld
        plan: configs/plan/demo.yaml     # the plan config every model of this env plays
        overrides: {}                    # dotted plan keys -> values, the same for every model
        models:
          - {id: regularized, label: builtin:digits, scorer: builtin:digits}
          - {id: unregularized, label: ..., scorer: runs/recognizability/digits_unregularized.safetensors,
             overrides: {}}              # only reward.semantics.* (prompts), never the planner
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure

from flatplay import atomic
from flatplay.errors import ConfigError, FlatplayError, check, check_input
from flatplay.scorers import BUILTIN_DIR
from flatplay import runs
from plan import rundir
from plan.cli import main as plan_main, parse_seeds
from plan.compare.agreement import FOOLED_PROB, agreement_table, runs_markdown, table_markdown
from plan.compare.statistics import Bootstrap

ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
DESCRIPTION = ("The recognizability study (docs/recognizability.md): free play with each reward model of each env "
               "on the same seeds and planner settings, judged by an observer independent of the models; "
               "agreement table and montage.")
MODEL_KEYS = "reward.semantics."  # what a model's own overrides may set (the planner stays equal)


# --- the config -------------------------------------------------------------------------------------
@dataclasses.dataclass
class ModelRun:
    """One reward model of an env: ``id`` (its folder), ``label`` (the table's name), ``scorer`` (a
    ``load_scorer`` spec) and ``overrides`` of ``reward.semantics.*`` only (e.g. prompts)."""

    id: str
    scorer: str
    label: str | None = None
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class EnvStudy:
    """One env: the plan config and overrides every model plays with, and the models."""

    name: str
    plan: str
    models: list[ModelRun]
    title: str | None = None
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Study:
    envs: list[EnvStudy]
    out: str = "runs/recognizability"
    seeds: str = "0-9"
    fooled_prob: float = FOOLED_PROB
    bootstrap: Bootstrap = dataclasses.field(default_factory=Bootstrap)


def _fields(cls: type, data: Any, where: str) -> dict[str, Any]:
    check(isinstance(data, dict), f"{where} must be a mapping, got {type(data).__name__}")
    known = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        check(key in known, f"{where}.{key} is not a known key (known: {', '.join(known)})")
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for key in required:
        check(key in data, f"{where}.{key} is required")
    return dict(data)


def study_from_dict(data: Any) -> Study:
    """The study config from plain data (a YAML file's content), strictly: unknown keys, missing
    keys, duplicate ids and model overrides outside ``reward.semantics`` are refused by name."""
    top = _fields(Study, data, "config")
    check(isinstance(top["envs"], list) and top["envs"], "config.envs must be a non-empty list")
    envs = []
    for i, raw in enumerate(top["envs"]):
        where = f"envs[{i}]"
        env = _fields(EnvStudy, raw, where)
        check(isinstance(env["models"], list) and env["models"], f"{where}.models must be a non-empty list")
        models = []
        for k, m in enumerate(env["models"]):
            model = ModelRun(**_fields(ModelRun, m, f"{where}.models[{k}]"))
            check(ID.match(str(model.id)) is not None,
                  f"{where}.models[{k}].id must be a folder name (letters, digits, _ . -), got {model.id!r}")
            check(isinstance(model.overrides, dict), f"{where}.models[{k}].overrides must be a mapping")
            for key in model.overrides:
                check(str(key).startswith(MODEL_KEYS),
                      f"{where}.models[{k}].overrides.{key}: a model may only override {MODEL_KEYS}* "
                      "(every model of an env plays with the same planner settings)")
            models.append(model)
        ids = [m.id for m in models]
        check(len(set(ids)) == len(ids), f"{where}.models: ids must be distinct, got {ids}")
        env["models"] = models
        study = EnvStudy(**env)
        check(ID.match(str(study.name)) is not None, f"{where}.name must be a folder name, got {study.name!r}")
        check(isinstance(study.overrides, dict), f"{where}.overrides must be a mapping")
        envs.append(study)
    names = [e.name for e in envs]
    check(len(set(names)) == len(names), f"config.envs: names must be distinct, got {names}")
    top["envs"] = envs
    boot = top.get("bootstrap", {})
    top["bootstrap"] = Bootstrap(**_fields(Bootstrap, boot, "bootstrap")) if isinstance(boot, dict) else boot
    study = Study(**top)
    study.seeds = str(study.seeds)
    parse_seeds(study.seeds)  # refuses a bad range with its own sentence
    check(isinstance(study.fooled_prob, (int, float)) and 0.0 < study.fooled_prob <= 1.0,
          f"fooled_prob must lie in (0, 1], got {study.fooled_prob!r}")
    return study


def read_study(path: str | Path) -> Study:
    """The study config file (YAML)."""
    file = Path(path)
    check_input(file, "--config", exc=ConfigError)
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        raise ConfigError(f"--config {str(path)!r} is not readable YAML") from None
    return study_from_dict(data)


# --- playing ----------------------------------------------------------------------------------------
def _value(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def plan_argv(env: EnvStudy, model: ModelRun, seeds: str, out: Path, resume: bool = True) -> list[str]:
    """The ``flatplay plan`` arguments of one model's seeds: the env's plan config and overrides,
    the model's scorer and ``reward.semantics`` overrides (and ``--resume``)."""
    argv = ["--config", env.plan]
    for key, value in {**env.overrides, "reward.semantics.scorer": model.scorer, **model.overrides}.items():
        argv += [f"--{key}", _value(value)]
    return argv + ["--seeds", seeds, "--out", str(out)] + (["--resume"] if resume else [])


def model_dir(out: Path, env: EnvStudy, model: ModelRun) -> Path:
    return out / env.name / model.id


SCORER_FILE = "scorer.json"  # in a model's folder: the scorer spec and the digest of its file


def scorer_digest(spec: str) -> str | None:
    """sha256 of the file a scorer spec names (``builtin:NAME`` or a checkpoint path), None for a
    spec that is not one file (e.g. ``openclip:...``)."""
    path = BUILTIN_DIR / f"{spec[len('builtin:'):]}.safetensors" if spec.startswith("builtin:") else Path(spec)
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_scorer_unchanged(folder: Path, model: ModelRun) -> dict[str, Any]:
    """``{"scorer", "sha256"}`` of ``model``; refuses a model folder whose runs were played with a
    different file behind the same spec (a retrained builtin: runs are resumed by their config, which
    names only the spec)."""
    now = {"scorer": model.scorer, "sha256": scorer_digest(model.scorer)}
    marker = folder / SCORER_FILE
    if marker.is_file():
        before = json.loads(marker.read_text(encoding="utf-8"))
        check(before.get("sha256") == now["sha256"] and before.get("scorer") == now["scorer"],
              f"{folder} was played with another scorer file behind {model.scorer!r} (sha256 "
              f"{str(before.get('sha256'))[:12]}..., now {str(now['sha256'])[:12]}...): delete the folder to replay",
              FlatplayError)
    return now


def play(study: Study, env: EnvStudy, out: Path) -> list[int]:
    """Free play of every model of ``env`` on the study's seeds; a model folder that exists is
    resumed (finished runs are left as they are, missing ones played). Returns the seeds played:
    those ``flatplay plan`` wrote into each folder's aggregate.json (fewer in short mode,
    :mod:`flatplay.short`)."""
    played = None
    for model in env.models:
        folder = model_dir(out, env, model)
        scorer = check_scorer_unchanged(folder, model)
        code = plan_main(plan_argv(env, model, study.seeds, folder, resume=folder.exists()))
        if code != 0:
            raise FlatplayError(f"free play of {env.name}/{model.id} exited with {code}")
        atomic.write_json(folder / SCORER_FILE, scorer)
        seeds = [int(s) for s in json.loads((folder / "aggregate.json").read_text(encoding="utf-8"))["seeds"]]
        check(played is None or seeds == played, f"{env.name}: the models played different seeds ({played} "
              f"and {seeds})", FlatplayError)
        played = seeds
    return played or []


def run_dirs(seeds: list[int], env: EnvStudy, model: ModelRun, out: Path) -> list[Path]:
    """The model's run directories, one per seed (each must have finished)."""
    dirs = [model_dir(out, env, model) / f"seed_{s}" for s in seeds]
    for d in dirs:
        check((d / runs.SUMMARY).is_file(), f"run {str(d)!r} has not finished (play it: drop --no-play)",
              FlatplayError)
    return dirs


def env_document(study: Study, env: EnvStudy, out: Path, seeds: list[int] | None = None) -> dict[str, Any]:
    """The agreement document of one env (:func:`plan.compare.agreement.agreement_table`) over
    ``seeds`` (default: the study's), with the plan settings and the runs' total playing time."""
    seeds = parse_seeds(study.seeds) if seeds is None else list(seeds)
    groups = [(m.label or m.id, run_dirs(seeds, env, m, out)) for m in env.models]
    doc = agreement_table(groups, study.bootstrap, study.fooled_prob)
    seconds = 0.0
    for _, dirs in groups:
        for d in dirs:
            seconds += float(json.loads((d / runs.SUMMARY).read_text(encoding="utf-8")).get("seconds") or 0.0)
    first = groups[0][1][0]
    cfg = rundir.read_config(first)
    return {"env": env.name, "title": env.title or env.name, "plan": env.plan, "overrides": env.overrides,
            "models": [{**dataclasses.asdict(m), "sha256": scorer_digest(m.scorer)} for m in env.models],
            "seeds": seeds,
            "steps": cfg.run.max_steps, "planner": dataclasses.asdict(cfg.planner),
            "play_seconds": seconds, **doc}


# --- the montage ------------------------------------------------------------------------------------
CAPTION_COLOURS = {"agreed": "#1a7f37", "fooled": "#cf222e", "other": "#57606a"}


def caption(row: dict[str, Any]) -> tuple[str, str]:
    """``(text, colour)`` of one final creation: the reward model's class and probability, the
    judge's verdict, and agreed / fooled."""
    model = f"model: {row['top_class']} ({row['top_prob']:.2f})"
    if row["recognized"]:
        seen = f"judge: {row['judge_category']} ({row['judge_score']:.2f})"
    else:
        seen = f"judge: none (~{row['judge_category']} {row['judge_score']:.2f})"
    kind = "agreed" if row["agreed"] else ("fooled" if row["fooled"] else "other")
    mark = {"agreed": "agreed", "fooled": "fooled", "other": "not agreed"}[kind]
    return f"seed {row['seed']}: {mark}\n{model}\n{seen}", CAPTION_COLOURS[kind]


def final_image(run_dir: str | Path) -> np.ndarray:
    """The render of a run's final state (from its trajectory, drawn by its env core)."""
    core = runs.run_core(run_dir)
    states = runs.read_trajectory(run_dir, core)["states"]
    return core.render(np.asarray(states[-1:], dtype=np.float64))[0]


def draw_montage(doc: dict[str, Any], path: str | Path) -> Path:
    """One row per reward model, one column per seed: the final creations with :func:`caption`."""
    groups = doc["groups"]
    cols = max(g["n"] for g in groups)
    fig = Figure(figsize=(max(1.55 * cols + 0.4, 5.0), 2.05 * len(groups) + 0.5), layout="constrained")
    axes = fig.subplots(len(groups), cols, squeeze=False)
    for r, group in enumerate(groups):
        for c in range(cols):
            ax = axes[r, c]
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= len(group["runs"]):
                ax.axis("off")
                continue
            row = group["runs"][c]
            ax.imshow(final_image(row["run"]), interpolation="nearest")
            text, colour = caption(row)
            ax.set_xlabel(text, fontsize=6.5, color=colour, linespacing=1.15)
            for spine in ax.spines.values():
                spine.set_edgecolor(colour)
                spine.set_linewidth(2.0 if colour != CAPTION_COLOURS["other"] else 0.6)
            if c == 0:
                ax.set_ylabel(group["label"], fontsize=8)
    fig.suptitle(f"{doc['title']}: final creations after {doc['steps']} steps\n"
                 f"green: agreed, red: fooled (top prob >= {doc['fooled_prob']:g}, not recognized), grey: neither",
                 fontsize=9)
    path = Path(path)
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    return path


# --- outputs ----------------------------------------------------------------------------------------
def seed_text(seeds: list[int]) -> str:
    """``[0, 1, ..., 9]`` -> ``"0-9"``; seeds that are not a run of consecutive numbers -> ``"1, 4, 7"``."""
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def section_markdown(doc: dict[str, Any], image: str | None = None) -> str:
    """The generated markdown of one env: its settings, table, montage and per-run verdicts."""
    over = ", ".join(f"`{k}={_value(v)}`" for k, v in doc["overrides"].items())
    models = "; ".join(f"{m['label'] or m['id']}: `{m['scorer']}`" for m in doc["models"])
    p = doc["planner"]
    parts = [f"### {doc['title']}\n",
             f"Free play from `{doc['plan']}`{' with ' + over if over else ''}: {doc['steps']} steps, "
             f"iCEM horizon {p['horizon']}, {p['n_trajectories']} trajectories, {p['n_inner_iterations']} "
             f"inner iterations, seeds {seed_text(doc['seeds'])}, the same for every model ({models}). "
             f"The runs played {doc['play_seconds']:.0f} s in all (the sum of their summary.json `seconds`).\n",
             table_markdown(doc)]
    if image:
        parts.append(f"![{doc['title']}: final creations]({image})\n")
    parts += ["<details><summary>Per run</summary>\n", runs_markdown(doc), "</details>\n"]
    return "\n".join(parts)


def markers(env: str) -> tuple[str, str]:
    """The lines around the generated section of ``env`` in a markdown file."""
    return (f"<!-- agreement-study {env}: begin (written by flatplay agreement --doc; edits here are replaced) -->",
            f"<!-- agreement-study {env}: end -->")


def replace_section(text: str, env: str, section: str) -> str:
    """``text`` with the generated section of ``env`` (between its :func:`markers`) replaced by
    ``section``; appended at the end when the text has no such section."""
    begin, end = markers(env)
    block = f"{begin}\n{section.rstrip()}\n{end}"
    if begin in text and end in text and text.index(begin) < text.index(end):
        head, rest = text.split(begin, 1)
        return head + block + rest.split(end, 1)[1]
    check(begin not in text and end not in text,
          f"the document holds only one of the markers of the {env} agreement section", FlatplayError)
    return text.rstrip() + "\n\n" + block + "\n"


def write_outputs(doc: dict[str, Any], out: Path, doc_file: Path | None = None) -> dict[str, Path]:
    """``out/<env>/`` agreement.json, agreement.md and montage.png of one env; with ``doc_file`` also
    its section of that file and a copy of the montage next to it (``<stem>_<env>.png``)."""
    folder = out / doc["env"]
    written = {"json": folder / "agreement.json", "md": folder / "agreement.md",
               "montage": draw_montage(doc, folder / "montage.png")}
    atomic.write_json(written["json"], {"format": "flatplay-agreement", "version": 1, **doc})
    atomic.write_text(written["md"], section_markdown(doc, "montage.png"))
    if doc_file is not None:
        name = f"{doc_file.stem}_{doc['env']}.png"
        atomic.write_bytes(doc_file.parent / name, written["montage"].read_bytes())
        old = doc_file.read_text(encoding="utf-8") if doc_file.is_file() else ""
        atomic.write_text(doc_file, replace_section(old, doc["env"], section_markdown(doc, name)))
        written["doc"] = doc_file
        written["doc_montage"] = doc_file.parent / name
    return written


def main(argv: list[str] | None = None) -> int:
    """``flatplay agreement``: play (or reuse) the study's runs, then tabulate and draw them."""
    parser = argparse.ArgumentParser(prog="flatplay agreement", description=DESCRIPTION)
    parser.add_argument("--config", required=True, help="study config (configs/compare/recognizability.yaml)")
    parser.add_argument("--only", action="append", metavar="ENV", help="only this env of the config (repeatable)")
    parser.add_argument("--seeds", help="override the config's seeds (0-9, 1,4,7)")
    parser.add_argument("--out", help="override the config's output folder")
    parser.add_argument("--doc", metavar="FILE", help="replace the generated section of this markdown file")
    parser.add_argument("--no-play", action="store_true", help="only tabulate runs that exist")
    args = parser.parse_args(argv)
    study = read_study(args.config)
    if args.seeds is not None:
        parse_seeds(args.seeds)
        study.seeds = args.seeds
    out = atomic.check_output_folder(args.out or study.out)
    envs = study.envs
    if args.only:
        known = [e.name for e in envs]
        for name in args.only:
            check(name in known, f"--only {name!r} is not an env of the config (known: {', '.join(known)})")
        envs = [e for e in envs if e.name in args.only]
    doc_file = Path(args.doc) if args.doc else None
    if doc_file is not None:
        atomic.check_output_file(doc_file, "--doc")
    for env in envs:
        seeds = None if args.no_play else play(study, env, out)
        doc = env_document(study, env, out, seeds)
        written = write_outputs(doc, out, doc_file)
        print(f"flatplay agreement: {doc['title']}")
        print(table_markdown(doc), end="")
        print("flatplay agreement: wrote " + ", ".join(str(p) for p in written.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
