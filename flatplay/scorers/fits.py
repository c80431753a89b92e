"""Whether a scorer fits an environment: the one check ``flatplay plan`` and ``flatplay compare`` share.

A scorer's metadata may carry a render spec ``{"env", "params"}`` (docs/INTERFACES.md "Checkpoint
metadata"): the environment it was trained on and its render parameters. A classifier trained on
ShapeGridWorld digits scores Tangram renders (or ShapeGridWorld drawn at another size or look) as
noise, so both commands refuse the pair before any work, with one line naming the scorer.
"""

from __future__ import annotations

from typing import Any

from flatplay.envs import make_core
from flatplay.errors import ConfigError, check


def check_scorer_fits(scorer: Any, core: Any, env_name: str, what: str = "reward.semantics.scorer") -> None:
    """Refuse a scorer whose metadata does not fit the environment ``env_name`` (ARCHITECTURE "Interfaces").

    The metadata's render spec names the environment the model was trained on and its render
    parameters; the env must be the same and draw images of the same size with the same look
    (every render-relevant parameter of ``core.render_params`` equal). A scorer without a render
    spec (CLIP, an ImageFolder model) fits every env. ``what`` names the scorer in the message
    (plan: ``reward.semantics.scorer``; compare: the model).
    """
    meta = getattr(scorer, "meta", None) or {}
    spec = meta.get("render")
    if not spec:
        return
    trained_env = spec.get("env")
    check(trained_env in (None, env_name),
          f"{what} was trained on {trained_env!r} renders but env.name is {env_name!r}")
    if trained_env is None:
        return
    trained = make_core(trained_env, **(spec.get("params") or {}))
    check(tuple(trained.image_shape) == tuple(core.image_shape),
          f"{what} expects {trained.image_shape[0]}x{trained.image_shape[1]} renders but the env "
          f"draws {core.image_shape[0]}x{core.image_shape[1]} (env.params differ from the scorer's render spec)")
    mine, theirs = core.params_dict(), trained.params_dict()
    for key in core.render_params:
        if key in mine and key in theirs and mine[key] != theirs[key]:
            raise ConfigError(f"env.params.{key} is {mine[key]!r} but {what} was trained on renders with "
                              f"{key}={theirs[key]!r}")
