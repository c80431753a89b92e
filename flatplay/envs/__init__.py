"""Environments: the env table, batched pure cores (:mod:`flatplay.envs.core`) and thin Gymnasium
wrappers (:mod:`flatplay.envs.gym`).

The env table is the one place that knows which environments exist. One line adds an environment::

    register_env("beads", BeadCore)                       # a core class (an EnvCore subclass)
    register_env("beads", BeadCore, gym_id="me/Beads-v0")  # ... and a Gymnasium id

``make_core(name, **params)`` builds a core by name and is the only place env names are validated;
``env_names()`` lists the table. The two built-in environments register below with an import path
``"module:Class"`` instead of the class, so that ``import flatplay`` imports neither core (cv2,
the figure library) until one is asked for.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from flatplay.errors import ConfigError, check


@dataclasses.dataclass(frozen=True)
class EnvEntry:
    """One row of the env table: the core (a class or ``"module:Class"``) and the Gymnasium id and
    entry point (``None``: not registered with Gymnasium; entry ``None``: a wrapper made from the core
    by :func:`flatplay.envs.gym.make_env_class`)."""

    name: str
    core: Any
    gym_id: str | None = None
    gym_entry: str | None = None


# The env table, filled by register_env (the built-ins at the end of this module).
_TABLE: dict[str, EnvEntry] = {}


def register_env(name: str, core_cls: Any, *, gym_id: str | None = None, gym_entry: str | None = None) -> None:
    """Add environment ``name`` to the env table (and, with ``gym_id``, to Gymnasium's registry).

    ``core_cls`` is an :class:`~flatplay.envs.core.EnvCore` subclass whose ``name`` is ``name``, or
    its import path ``"module:Class"`` (imported on first use). ``gym_entry`` is the Gymnasium entry
    point ``"module:EnvClass"``; without it the wrapper is made from the core. Registering the same
    entry again does nothing; another entry under a taken name is refused.
    """
    check(isinstance(name, str) and name.strip() == name != "", f"env name must be a non-empty word, got {name!r}")
    if isinstance(core_cls, str):
        check(":" in core_cls, f"env {name!r}: core_cls must be a class or 'module:Class', got {core_cls!r}")
    else:
        from flatplay.envs.core import EnvCore

        check(isinstance(core_cls, type) and issubclass(core_cls, EnvCore),
              f"env {name!r}: core_cls must be an EnvCore subclass, got {core_cls!r}")
        check(getattr(core_cls, "name", None) == name,
              f"env {name!r}: {core_cls.__name__}.name is {getattr(core_cls, 'name', None)!r}, it must be {name!r}")
    entry = EnvEntry(name, core_cls, gym_id, gym_entry)
    if name in _TABLE:
        check(_TABLE[name] == entry, f"env {name!r} is already registered with another core")
        return
    _TABLE[name] = entry
    if gym_id is not None:
        _register_gymnasium(entry)


def env_names() -> list[str]:
    """The names in the env table, in registration order."""
    return list(_TABLE)


def core_class(name: str) -> type:
    """The core class of environment ``name``; ConfigError for a name not in the table."""
    if name not in _TABLE:
        raise ConfigError(f"env.name must be one of {env_names()}, got {name!r}")
    core = _TABLE[name].core
    if isinstance(core, str):
        module, _, attr = core.partition(":")
        core = getattr(importlib.import_module(module), attr)
        check(getattr(core, "name", None) == name, f"env {name!r}: {core.__name__}.name must be {name!r}")
    return core


def make_core(name: str, **params: Any):
    """The batched core of environment ``name`` with the given parameters."""
    return core_class(name)(**params)


class _GymEntry:
    """Gymnasium entry point for an env registered without ``gym_entry``: the wrapper class is made
    from the core when Gymnasium first builds the env."""

    def __init__(self, name: str):
        self.name = name

    def __call__(self, **kwargs: Any):
        from flatplay.envs.gym import make_env_class

        cls = core_class(self.name)
        return make_env_class(cls, f"{cls.__name__}Env")(**kwargs)


def _register_gymnasium(entry: EnvEntry) -> None:
    try:
        import gymnasium
    except ImportError:  # gymnasium is a dependency; stay importable without it
        return
    if entry.gym_id not in gymnasium.registry:
        gymnasium.register(id=entry.gym_id, entry_point=entry.gym_entry or _GymEntry(entry.name))


def register_gymnasium() -> None:
    """Register every env of the table that has a Gymnasium id (idempotent, imports no core)."""
    for entry in _TABLE.values():
        if entry.gym_id is not None:
            _register_gymnasium(entry)


register_env("shapegrid", "flatplay.envs.shapegrid:ShapeGridCore", gym_id="flatplay/ShapeGridWorld-v0",
             gym_entry="flatplay.envs.shapegrid:ShapeGridWorldEnv")
register_env("tangram", "flatplay.envs.tangram:TangramCore", gym_id="flatplay/Tangram-v0",
             gym_entry="flatplay.envs.tangram:TangramEnv")
