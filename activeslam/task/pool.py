"""A map per episode: the task on a pool of maps, each episode on one drawn at its reset.

:class:`MapPoolEnv` wraps :class:`~activeslam.task.env.ActiveSLAMEnv` for training on a
distribution of maps (the procedural maps of :func:`activeslam.world.suites.training_map`):
its params hold K maps stacked (:func:`~activeslam.world.maps.stack_maps`, padded to one
shape), every reset draws one uniformly (``map_index`` in the state), and every step runs
the task on that episode's map. Under ``vmap`` every environment draws its own map, a new
one per episode; the auto-reset (the generic :class:`~activeslam.autoreset.AutoResetWrapper`)
draws the next episode's map with its reset.

Cost: a step reads its map out of the pool, a gather of the map's arrays (about 1 MB for a
10 x 10 m map at 0.05 m) per environment per step; the filter's grid is the padded shape's.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from activeslam.autoreset import AutoResetWrapper
from activeslam.task.env import ActiveSLAMEnv, TaskParams, TaskState
from activeslam.world.maps import GridMap, stack_maps

# The params leaves that belong to a map (leading axis K in a pool); the rest are shared.
MAP_FIELDS = ("map", "start_ranges", "start_swept", "start_logits")


@struct.dataclass
class PoolState:
    """The task's state and which map of the pool the episode runs on (i32[])."""

    task: TaskState
    map_index: jnp.ndarray


class MapPoolEnv:
    """The task on a pool of maps (see the module docstring)."""

    def __init__(self, env: ActiveSLAMEnv):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def make_params(self, grids: Sequence[GridMap], **overrides: Any) -> TaskParams:
        """Params holding ``grids`` stacked (leaves of :data:`MAP_FIELDS` with a leading [K])
        and the task's constants (``overrides`` as :meth:`ActiveSLAMEnv.make_params`)."""
        grids = list(grids)
        if not grids:
            raise ValueError("a map pool needs at least one map")
        for g in grids:
            g.validate_start()
        params = self.env.make_params(stack_maps(grids), **overrides)  # every leaf batched [K]
        shared = {f.name: jax.tree.map(lambda x: x[0], getattr(params, f.name))
                  for f in dataclasses.fields(params) if f.name not in MAP_FIELDS}
        return params.replace(**shared)

    @staticmethod
    def pool_size(params: TaskParams) -> int:
        return int(params.map.occupancy.shape[0])

    @staticmethod
    def select(params: TaskParams, index: jnp.ndarray) -> TaskParams:
        """The params of map ``index`` of the pool (one map's leaves)."""
        return params.replace(**{f: jax.tree.map(lambda x: x[index], getattr(params, f)) for f in MAP_FIELDS})

    def reset(self, key: jax.Array, params: TaskParams) -> tuple[jnp.ndarray, PoolState]:
        k_map, k_reset = jax.random.split(key)
        index = jax.random.randint(k_map, (), 0, params.map.occupancy.shape[0], jnp.int32)
        obs, state = self.env.reset(k_reset, self.select(params, index))
        return obs, PoolState(task=state, map_index=index)

    def step(self, key: jax.Array, state: PoolState, action, params: TaskParams, active=True):
        obs, task, reward, terminated, truncated, info = self.env.step(
            key, state.task, action, self.select(params, state.map_index), active)
        return obs, PoolState(task=task, map_index=state.map_index), reward, terminated, truncated, info

    def auto_reset(self) -> AutoResetWrapper:
        """The auto-resetting version: a new map with every new episode."""
        return AutoResetWrapper(self)
