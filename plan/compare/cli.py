"""``flatplay compare``: measure reward noise, false/true-positive entropy and class preference of
several reward models on the same samples (Sections 3.2, 3.4.8, Appendix E, Fig. 3.1, H.1).

    flatplay compare SPEC... --config configs/compare/table_e1.yaml [--dotted.overrides] --out DIR

A model is a ``load_scorer`` spec with optional semantics-reward settings (tau, alpha_l, beta_i,
prompts; see :class:`flatplay.rewards.semantics.SemanticsReward`). Positional SPECs are added to the
config's ``models`` with their default settings; one spec may appear several times with different
settings (a temperature sweep). The command writes ``metrics.json``, ``metrics.csv``, ``report.md``
and the plots (:mod:`plan.compare.report`) into ``--out``.

Config (YAML, jsonargparse; every key also works as ``--dotted.key``; YAML anchors work as usual)::

    env: {name: shapegrid, params: {...}}   # null name: the render spec of the first model
    models:
      - spec: runs/train/flatnet_0/export.safetensors
        label: flatnet 0                    # default: derived from the spec
        categories: null                    # default: the scorer's
        reward: {tau: 1.0}                  # SemanticsReward settings; prompts: {prefix, suffix, ...}
    samples: {n_random: 200, n_true: 100, n_rollouts: 10, rollout_steps: 100, ...}
    image_sets: [{path: my_fp_images/, kind: adversarial}]
    resolution: {sizes: [7, 14, 28]}        # envs drawn on a cell grid (ShapeGridWorld); [] to skip
    posthoc: [runs/play_0]                  # run directories to re-score
    bootstrap: {n: 1000, level: 0.95}
    seed: 0
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Literal, Optional, Union

from jsonargparse import ActionConfigFile, ArgumentError, ArgumentParser

from flatplay import short
from flatplay.envs import make_core
from flatplay.atomic import check_output_file, check_output_folder
from flatplay.errors import ConfigError, argument_error_line, check, check_config_files
from flatplay.scorers.fits import check_scorer_fits
from plan.compare.config import EnvSection, ImageSetEntry, ModelEntry, ResolutionSection
from plan.compare.models import load_models
from plan.compare.posthoc import check_posthoc_fits
from plan.compare.report import write_report
from plan.compare.run import run_compare
from plan.compare.samples import SampleSettings
from plan.compare.statistics import Bootstrap
from plan.tracking import WandbConfig, start_compare

DEFAULT_ENV = "shapegrid"  # when neither the config nor any model names an environment


def build_parser():
    """The jsonargparse parser of ``flatplay compare``."""
    parser = ArgumentParser(prog="flatplay compare", description=__doc__.split("\n\n")[0],
                            exit_on_error=False)
    parser.add_argument("--config", action=ActionConfigFile, help="YAML config file (configs/compare/)")
    parser.add_argument("specs", nargs="*", type=str, default=[],
                        help="load_scorer specs added to models with default settings")
    parser.add_argument("--models", type=list[ModelEntry], default=[], help="models with settings")
    parser.add_argument("--env", type=EnvSection, default=EnvSection())
    parser.add_argument("--samples", type=SampleSettings, default=SampleSettings())
    parser.add_argument("--image_sets", type=list[ImageSetEntry], default=[])
    parser.add_argument("--resolution", type=ResolutionSection, default=ResolutionSection())
    parser.add_argument("--posthoc", type=list[str], default=[], help="run directories to re-score")
    parser.add_argument("--bootstrap", type=Bootstrap, default=Bootstrap())
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", type=str, default="cpu")
    parser.add_argument("--batch_size", type=int, default=256)
    parser.add_argument("--progress", type=bool, default=True, help="show a progress bar")
    parser.add_argument("--title", type=str, default="Model comparison")
    parser.add_argument("--table_md", type=Optional[str], default=None,
                        help="also write the results table (markdown) to this file")
    parser.add_argument("--out", type=str, required=True, help="output directory")
    parser.add_argument("--wandb", type=Union[Literal["online", "offline", "disabled"], WandbConfig],
                        default="disabled",
                        help="log to wandb: a mode, or a plan.tracking section {mode, project, entity, group, tags}")
    return parser


def env_from(cfg_env: EnvSection, scorers: dict) -> tuple[str, dict]:
    """The environment to measure in: the config's, else the render spec of the first model that
    has one (checkpoint metadata ``render``), else :data:`DEFAULT_ENV`."""
    if cfg_env.name:
        return cfg_env.name, dict(cfg_env.params or {})
    for scorer in scorers.values():
        render = (scorer.meta or {}).get("render") or {}
        if render.get("env"):
            return render["env"], {**(render.get("params") or {}), **(cfg_env.params or {})}
    return DEFAULT_ENV, dict(cfg_env.params or {})


def main(argv: list[str] | None = None) -> int:
    """``flatplay compare``: parse, load the models, compare, write the report; 0 on success."""
    check_config_files(list(argv or []), holds="models, env, samples, bootstrap, ...")
    parser = build_parser()
    try:
        ns = parser.parse_args(argv)
        short.apply("compare", ns)  # FLATPLAY_SHORT=1: the documented-commands test (flatplay.short)
        init = parser.instantiate(ns)
    except ArgumentError as e:
        raise ConfigError(f"compare: {argument_error_line(str(e))}") from None
    entries = [e if isinstance(e, ModelEntry) else ModelEntry(**e) for e in init.models]
    entries += [ModelEntry(spec=s) for s in init.specs]
    check(len(entries) > 0, "compare: give at least one model (SPEC arguments or models: in --config)")
    check(init.seed >= 0, f"seed must be an integer >= 0, got {init.seed}")
    check_output_folder(init.out, "--out")  # output places are checked before any model loads
    if init.table_md is not None:
        check_output_file(init.table_md, "--table_md")
    tracker = start_compare(init.wandb, init.out, {"models": [dataclasses.asdict(e) for e in entries],
                                                   "seed": init.seed, "title": init.title})  # wandb refusals first
    models, scorers = load_models(entries, init.device, init.batch_size)
    env_name, env_params = env_from(init.env, scorers)
    core = make_core(env_name, **env_params)
    for spec, scorer in scorers.items():  # the fit check of `flatplay plan`, for every model and run
        check_scorer_fits(scorer, core, env_name, what=f"model {spec}")
    for run_dir in init.posthoc:
        check_posthoc_fits(run_dir, scorers)
    doc = run_compare(models, core, samples=init.samples, image_sets=init.image_sets,
                      resolution=init.resolution.sizes, posthoc=init.posthoc, boot=init.bootstrap,
                      seed=init.seed, progress=init.progress, env_name=env_name)
    doc["config"] = {"models": [dataclasses.asdict(e) for e in entries], "title": init.title}
    out = Path(init.out)
    write_report(doc, out, title=init.title, table_md=init.table_md)
    if tracker is not None:
        tracker.log_outputs(out)
        tracker.close()
    print(f"flatplay compare: wrote {out / 'metrics.json'}, metrics.csv, report.md and plots")
    return 0


if __name__ == "__main__":
    sys.exit(main())
