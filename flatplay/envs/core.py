"""The contract every environment core fulfils (ARCHITECTURE "Interfaces").

A core is pure and batched: it holds only its frozen parameters, and every method maps arrays to
arrays. States are float64 arrays ``[..., D]`` (leading dimensions are batch dimensions); actions are
float arrays ``[..., A]`` in ``[-1, 1]``. The stateful Gymnasium wrapper (:mod:`flatplay.envs.gym`) and
the planner both drive the same core, so what the planner imagines is exactly what happens.

Everything the rest of the library needs to know about an environment is asked of its core, never
decided by its name: how many objects it has and how to put one in focus (the comparison's random
rollouts, Fig. 3.4), which points the closeness reward (3.1) compares and which relabellings of them
look the same, what a true creation is (held-out digits, library figures) and which parameters change
what a render looks like. Methods a new environment must write are abstract; the rest have defaults
(closeness and true creations: "this env has none", a ConfigError with one line).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar, Sequence

import numpy as np

from flatplay.errors import ConfigError


class EnvCore(abc.ABC):
    """Base class of the batched environment cores.

    Subclasses set ``name`` and ``params_cls`` and implement the abstract methods. ``rollout`` and
    ``key`` are shared.
    """

    name: ClassVar[str]   # "shapegrid", "tangram": the name make_core and configs use
    title: ClassVar[str]  # "ShapeGridWorld", "Tangram": how messages name the environment
    params_cls: ClassVar[type]
    render_params: ClassVar[tuple[str, ...]]  # the parameters that change what a render looks like

    def __init__(self, params: Any = None, **overrides: Any):
        known = [f.name for f in dataclasses.fields(self.params_cls)]
        unknown = sorted(set(overrides) - set(known))
        if unknown:
            raise ConfigError(f"{self.title}: unknown parameter {unknown[0]!r} (known: {', '.join(known)})")
        if params is None:
            params = self.params_cls(**overrides)
        elif overrides:
            params = dataclasses.replace(params, **overrides)
        self.params = params

    # --- sizes -----------------------------------------------------------------------------------
    @property
    @abc.abstractmethod
    def state_dim(self) -> int:
        """D, the length of a state vector."""

    @property
    @abc.abstractmethod
    def action_dim(self) -> int:
        """A, the length of an action vector; every entry lies in [-1, 1]."""

    @property
    @abc.abstractmethod
    def image_shape(self) -> tuple[int, int, int]:
        """(h, w, 3) of a rendered observation."""

    # --- dynamics --------------------------------------------------------------------------------
    @abc.abstractmethod
    def reset(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n initial states ``[n, D]`` drawn from the reset distribution with ``rng``."""

    @abc.abstractmethod
    def step(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply ``actions [..., A]`` to ``states [..., D]``.

        Returns ``(next_states [..., D], valid [...])``. A move that is not allowed (off the canvas,
        onto an occupied cell, overlapping another piece) is rejected whole: the object stays where
        it was, ``valid`` is False, and only the agent's bookkeeping (which object is in focus, for
        how long) advances.
        """

    def rollout(self, state: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Roll action sequences ``[P, H, A]`` out from one state ``[D]`` (or states ``[P, D]``).

        Returns ``states [P, H, D]`` (the state after each action) and ``valid [P, H]``.
        """
        actions = np.asarray(actions, dtype=np.float64)
        p, h = actions.shape[:2]
        cur = np.broadcast_to(np.asarray(state, dtype=np.float64), (p, self.state_dim)).copy()
        states = np.empty((p, h, self.state_dim))
        valid = np.empty((p, h), dtype=bool)
        for t in range(h):
            cur, valid[:, t] = self.step(cur, actions[:, t])
            states[:, t] = cur
        return states, valid

    # --- observation -----------------------------------------------------------------------------
    @abc.abstractmethod
    def render(self, states: np.ndarray) -> np.ndarray:
        """uint8 images ``[..., h, w, 3]`` of ``states [..., D]``."""

    @abc.abstractmethod
    def entities(self, states: np.ndarray) -> np.ndarray:
        """Entity coordinates ``[..., n, d]`` for RaIR (2.25)-(2.28)."""

    def rair_defaults(self) -> dict[str, Any]:
        """The RaIR settings (Table C.2) that suit this env's entities: keyword arguments of
        :class:`flatplay.rewards.regularity.Regularity` (default: its own, precision 1 for integer
        coordinates), used where a RaIR value is measured rather than configured (the agreement study)."""
        return {}

    def key(self, states: np.ndarray) -> np.ndarray:
        """Hashable keys ``[...]`` (numpy void scalars) that are equal exactly when two states render
        and score the same; used to score identical states once. The default keys the part of the
        state that is drawn (``observed``)."""
        obs = np.ascontiguousarray(self.observed(np.asarray(states, dtype=np.float64)))
        return obs.view(np.dtype((np.void, obs.dtype.itemsize * obs.shape[-1])))[..., 0]

    def observed(self, states: np.ndarray) -> np.ndarray:
        """The part of the state the image depends on (default: all of it)."""
        return states

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds ``[D]`` of the state vector (for the observation space)."""
        return np.full(self.state_dim, -np.inf), np.full(self.state_dim, np.inf)

    def info_for(self, state: np.ndarray, valid: bool) -> dict[str, Any]:
        """The Gymnasium ``info`` for one state; cores may add entries."""
        return {"valid": valid}

    def params_dict(self) -> dict[str, Any]:
        """Parameters as plain JSON-able data (for checkpoints and run configs)."""
        return _plain(dataclasses.asdict(self.params))

    def as_state(self, values: Any, what: str = "state") -> np.ndarray:
        """A state ``[D]`` from values a user gave (a config's target or initial state); ``what``
        names them in the error. The default accepts exactly D values."""
        state = np.asarray(values, dtype=np.float64).reshape(-1)
        if state.size != self.state_dim:
            raise ConfigError(f"{what} must have {self.state_dim} values, got {state.size}")
        return state

    # --- objects (the comparison's rollouts, Fig. 3.4) ---------------------------------------------
    @property
    @abc.abstractmethod
    def n_objects(self) -> int:
        """How many objects the agent moves (pixels, pieces, ...); ``focus`` takes 0 .. n_objects-1."""

    @abc.abstractmethod
    def focus(self, states: np.ndarray, i: Any) -> np.ndarray:
        """``states [..., D]`` with object ``i`` (an int or an int array broadcasting to ``[...]``)
        in focus and its persistency counter reset, so that the next step moves that object (what
        a rollout that "moves object i" needs). A copy; the input is not changed."""

    # --- closeness (3.1) -------------------------------------------------------------------------
    def closeness_points(self, states: np.ndarray) -> np.ndarray:
        """The points ``[..., K, d]`` the closeness reward (3.1) compares between a state and its
        target (Tangram: the 23 true piece corners). Default: this env has none (ConfigError)."""
        raise ConfigError(f"reward.closeness needs an env with target figures (closeness points); "
                          f"{self.title} has none")

    def closeness_groups(self) -> Sequence[np.ndarray]:
        """Index arrays into the K closeness points, one per rigid object whose corners may be
        relabelled by the object's symmetries (a square turned by 90 degrees looks the same); the
        points of a group are the corners of a polygon in order. Points in no group are compared as
        labelled. Default: none."""
        return ()

    def creation_state(self, name: str) -> np.ndarray:
        """The state ``[D]`` of the named creation (a closeness target; Tangram: a library figure).
        Default: this env has no named creations (ConfigError)."""
        raise ConfigError(f"{self.title} has no named creations (target figures), got {name!r}")

    # --- true creations (the comparison's true positives) ----------------------------------------
    def creation_categories(self, **options: Any) -> list[str]:
        """The labels true creations can have (ShapeGridWorld: the source's classes; Tangram: the
        figure names). ``options`` as for ``true_creations``. Default: none."""
        return []

    def true_creations(self, rng: np.random.Generator, n: int, split: str = "heldout",
                       **options: Any) -> tuple[np.ndarray, list[str]]:
        """``(states [m, D], labels)``: up to ``n`` true creations of this env, drawn with ``rng``.

        ``split``: ``"heldout"`` (never trained on: what the comparison scores) or ``"train"``.
        ``options`` are the env's own choices of what a creation is (ShapeGridWorld: ``source``,
        ``val_fraction``, ``split_seed``, ``threshold_ratio``, ``skeletonize``); an env ignores the
        options it has no use for, so the comparison can pass the same settings to every env.
        Default: this env has none (ConfigError).
        """
        raise ConfigError(f"{self.title} has no true creations (the comparison's true positives and "
                          f"rollouts need them)")


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def unique_states(core: EnvCore, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct states of a batch ``[N, D]`` by ``core.key`` (ARCHITECTURE data flow: identical
    states are scored once).

    Returns ``(first [U], inverse [N], keys [N])``: ``states[first]`` are the distinct states in key
    order, ``states[first][inverse]`` equals ``states`` state for state, and ``keys`` are the keys of
    every state (to look a state up in a cache). Free play and the model comparison both use this.
    """
    keys = core.key(np.asarray(states, dtype=np.float64))
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1), keys
