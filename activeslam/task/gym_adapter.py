"""A Gymnasium adapter for one :class:`ActiveSLAMEnv`, so that SB3 and friends can use it.

Importing this module registers ``activeslam/ActiveSLAM-v0``::

    import gymnasium
    import activeslam  # registers the id (gymnasium.make("activeslam:activeslam/ActiveSLAM-v0") imports it)

    env = gymnasium.make("activeslam/ActiveSLAM-v0", map="env1", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(0)  # 0 forward, 1 left, 2 right
    frame = env.render()  # uint8[H, W, 3]

(``gymnasium.make("activeslam:activeslam/ActiveSLAM-v0", ...)`` imports and registers in one go.)

Design choices:

* **One time limit.** The environment truncates by itself after ``max_steps`` decisions
  (500, a :class:`~activeslam.task.env.TaskParams` field). The id is registered with
  ``max_episode_steps=None`` so that ``gymnasium.make`` adds no ``TimeLimit`` on top;
  change the limit with ``max_steps=``. (Passing ``max_episode_steps=`` to
  ``gymnasium.make`` still adds Gymnasium's own ``TimeLimit``, and the earlier of the two
  limits truncates.)
* **Seeding.** ``reset(seed=...)`` seeds Gymnasium's ``np_random``; each reset draws one
  integer from it for the episode's JAX key, and every step splits that key inside
  the compiled step (a 32-bit integer: without ``jax_enable_x64`` JAX keeps only 32 bits
  of a seed). The same seed therefore gives the same episode, bit for bit.
* **Compile once.** The jitted reset and step are shared by every instance with the
  same :class:`~activeslam.task.env.TaskConfig` (they take the params as an argument, so a different map of the
  same shape reuses them); an action is always passed as an ``int32`` scalar so that the
  step never retraces. :attr:`ActiveSLAMGymEnv.trace_counts` counts the traces.
* **Host values.** ``step`` returns NumPy: ``obs: f32[n_beams]`` (fresh, writable),
  ``reward: float``, ``terminated: bool``, ``truncated: bool`` and ``info`` with
  ``pose: f32[3]`` (true x, y, theta), ``odom_pose: f32[3]``, ``odom_delta: f32[3]``,
  ``coverage: float``, ``collision: bool``, ``success: bool``,
  ``extrinsic_reward: float`` and ``time: int`` (the fields of
  :class:`~activeslam.task.env.StepInfo`); with ``slam=True`` also ``sigma``, ``slam_pose``,
  ``n_eff``, ``updated``, ``resampled`` and every criterion (``d_opt``, ``entropy``, ...).
"""

from __future__ import annotations

import dataclasses
import functools
from collections import Counter
from typing import Any, Sequence

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from activeslam import ENV_ID
from activeslam.slam.types import SLAMParams
from activeslam.task.env import ActiveSLAMEnv, StepInfo, TaskConfig, TaskParams, TaskState
from activeslam.task.rewards import RewardParams
from activeslam.world.env import EnvParams
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap

__all__ = ["ENV_ID", "ActiveSLAMGymEnv", "ActiveSLAMVectorEnv", "host_info"]

# EnvParams fields computed from the map, not settable by keyword.
_DERIVED_PARAMS = ("map", "start_ranges", "start_swept", "start_logits")
PARAM_NAMES = tuple(
    [f.name for f in dataclasses.fields(EnvParams) if f.name not in _DERIVED_PARAMS]
    + [f.name for f in dataclasses.fields(RewardParams)]
    + [f.name for f in dataclasses.fields(SLAMParams)]
)
CONFIG_NAMES = tuple(f.name for f in dataclasses.fields(TaskConfig)) + ("reward", "criterion")
ADAPTER_NAMES = ("map", "start_pose", "resolution", "map_options", "render_mode", "render_size_px")

# Traces of the compiled reset/step per TaskConfig (incremented only while JAX traces).
_TRACES: Counter = Counter()


@functools.lru_cache(maxsize=None)
def _compiled(config: TaskConfig, reward: str, criterion: str | None):
    """(env, jitted reset, jitted step) for one static configuration, built once per process."""
    env = ActiveSLAMEnv(config, reward=reward, criterion=criterion)

    def reset(key: jax.Array, params: TaskParams):
        _TRACES[(config, reward, criterion, "reset")] += 1
        key, k_reset = jax.random.split(key)
        obs, state = env.reset(k_reset, params)
        return key, obs, state

    def step(key: jax.Array, state: TaskState, action: jnp.ndarray, params: TaskParams):
        _TRACES[(config, reward, criterion, "step")] += 1
        key, k_step = jax.random.split(key)
        obs, state, r, terminated, truncated, info = env.step(k_step, state, action, params)
        return key, obs, state, r, terminated, truncated, info

    return env, jax.jit(reset), jax.jit(step)


def _split_kwargs(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(TaskConfig overrides, params overrides); TypeError naming every valid keyword."""
    unknown = sorted(set(kwargs) - set(CONFIG_NAMES) - set(PARAM_NAMES))
    if unknown:
        valid = ", ".join(sorted(ADAPTER_NAMES + CONFIG_NAMES + PARAM_NAMES))
        raise TypeError(f"ActiveSLAMGymEnv got unknown keyword argument(s) {unknown}; valid keywords: {valid}")
    config = {k: v for k, v in kwargs.items() if k in CONFIG_NAMES}
    params = {k: v for k, v in kwargs.items() if k in PARAM_NAMES}
    return config, params


def host_info(info: StepInfo) -> dict[str, Any]:
    """A step's info as a flat dict of Python scalars and NumPy arrays (criteria by key; the
    filter's fields only when it runs)."""
    out = {}
    for f in dataclasses.fields(info):
        value = getattr(info, f.name)
        if value is None:
            continue
        if isinstance(value, dict):
            out.update({k: _host(v) for k, v in value.items()})
        else:
            out[f.name] = _host(value)
    return out


def _host(x: Any) -> Any:
    """A device scalar as a Python scalar, an array as a fresh NumPy copy."""
    a = np.asarray(x)
    if a.ndim == 0:
        return a.item()
    return np.array(a)


class ActiveSLAMGymEnv(gymnasium.Env):
    """One lidar robot world behind Gymnasium's API (NumPy in and out, compiled JAX inside).

    Example::

        import gymnasium
        env = gymnasium.make("activeslam:activeslam/ActiveSLAM-v0", map="env3", lidar_noise_std=0.02)
        obs, info = env.reset(seed=1)
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            if terminated or truncated:
                break

    Args:
      map: a built-in name (``env1``, ``env2``, ``env3``, ``round``), a path to a ROS
        map_server YAML, a PNG/PGM image (give ``resolution``) or a JSON wall list (read by
        :func:`activeslam.world.io.load_map`, whose ``MapError`` a bad file raises), or a
        :class:`GridMap` (e.g. from :mod:`activeslam.world.generator`).
      start_pose: (x, y, theta) in metres and radians, replacing the map's own start
        (validated: free, inside, at least 0.2 m from a wall).
      resolution: metres per cell for an image map (and optionally a built-in or JSON map).
      map_options: further keywords of the image reader (``threshold``, ``origin``, ``negate``).
      render_mode: ``None`` or ``"rgb_array"`` (:func:`activeslam.world.viewer.render_rgb`).
      render_size_px: the longer side of a rendered frame (pixels).
      **kwargs: any :class:`~activeslam.task.env.TaskConfig` field (``n_beams``, ``coverage``,
        ``random_start``, ``slam``, ...), ``reward`` ("extrinsic" or "aug") and ``criterion``,
        or any world, reward or filter constant (``lidar_noise_std``, ``max_steps``, ``eta``, ...).

    Spaces: observations ``Box(lidar_min_range, lidar_max_range, (n_beams,), float32)``
    (the ranges in metres, 0.1 to 10 by default), actions ``Discrete(3)``: 0 forward
    (0.3 m/s), 1 turn left, 2 turn right (0.05 m/s, +-0.3 rad/s), 1 s each.
    """

    # The paper ran Gazebo at real-time factor 10: one 1-s decision is 0.1 s of wall time.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        map: str | GridMap = "env1",
        start_pose: Sequence[float] | None = None,
        resolution: float | None = None,
        map_options: dict[str, Any] | None = None,
        render_mode: str | None = None,
        render_size_px: int = 480,
        **kwargs: Any,
    ):
        config_kw, params_kw = _split_kwargs(kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if isinstance(map, GridMap):
            if resolution is not None or map_options:
                raise TypeError("resolution and map_options apply to map names and files, not to a GridMap")
            grid = map if start_pose is None else map.with_start(start_pose)  # make_params validates it
        else:
            grid = load_map(map, start_pose=start_pose, resolution=resolution, **(map_options or {}))
        self.grid = grid
        reward, criterion = config_kw.pop("reward", "extrinsic"), config_kw.pop("criterion", None)
        self.config = dataclasses.replace(TaskConfig(), **config_kw)
        self._reward = (reward, criterion)
        self.env, self._reset_fn, self._step_fn = _compiled(self.config, reward, criterion)
        self.params = self.env.make_params(grid, **params_kw)
        self.render_mode = render_mode
        self.render_size_px = int(render_size_px)

        low, high = float(self.params.lidar_min_range), float(self.params.lidar_max_range)
        self.observation_space = spaces.Box(low, high, shape=(self.config.n_beams,), dtype=np.float32)
        self.action_space = spaces.Discrete(int(self.params.actions.shape[0]))
        self._beam_angles = np.asarray(self.env.beam_angles)

        self._key: jax.Array | None = None
        self._state: TaskState | None = None
        self._obs: np.ndarray | None = None
        self._trajectory: list[np.ndarray] = []
        self._done = False

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: ``(obs f32[n_beams], info)``; deterministic given ``seed``.

        ``options`` is accepted for API compatibility and must be empty or None.
        """
        super().reset(seed=seed)
        if options:
            raise ValueError(f"ActiveSLAMGymEnv.reset takes no options, got {sorted(options)}")
        # 32 bits: without jax_enable_x64 a seed's upper 32 bits would be dropped anyway.
        key = jax.random.key(int(self.np_random.integers(0, 2**32)))
        key, obs, state = self._reset_fn(key, self.params)
        self._key, self._state = key, state
        self._obs = np.array(obs)
        self._done = False
        pose, coverage = jax.device_get((state.pose, state.coverage))
        self._trajectory = [np.array(pose)]
        info = {"pose": np.array(pose), "odom_pose": np.array(pose), "coverage": float(coverage), "time": 0}
        return np.array(self._obs), info

    def step(self, action):
        """Apply one action for 1 s: ``(obs, reward, terminated, truncated, info)`` as NumPy."""
        if self._state is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        if not self.action_space.contains(action):
            # JAX would clip an out-of-range index silently.
            raise ValueError(f"action must be an integer in [0, {self.action_space.n}), got {action!r}")
        if self._done:
            # The JAX env would go on moving the robot (into the wall, after a collision).
            raise gymnasium.error.ResetNeeded(f"the episode ended ({self._done}); call reset() before step()")
        out = self._step_fn(self._key, self._state, np.int32(action), self.params)
        self._key, obs, self._state, reward, terminated, truncated, info = out
        obs, reward, terminated, truncated, info = jax.device_get((obs, reward, terminated, truncated, info))
        info = host_info(info)
        self._obs = np.array(obs)
        self._trajectory.append(np.array(info["pose"]))
        terminated, truncated = bool(terminated), bool(truncated)
        self._done = "terminated: a collision" if terminated else "truncated: the step limit" if truncated else False
        return np.array(obs), float(reward), terminated, truncated, info

    def render(self):
        """``uint8[H, W, 3]`` frame of the map, robot, scan, path and swept cells (rgb_array)."""
        if self.render_mode is None:
            gymnasium.logger.warn('render() needs render_mode="rgb_array" at construction; returning None')
            return None
        if self._state is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        # Lazy: importing Matplotlib costs time that training without rendering never needs.
        from activeslam.world.viewer import render_rgb

        pose, swept = jax.device_get((self._state.pose, self._state.swept))
        return render_rgb(
            self.grid,
            pose,
            ranges=self._obs,
            beam_angles=self._beam_angles,
            trajectory=np.stack(self._trajectory),
            swept=swept if self.config.coverage else None,
            size_px=self.render_size_px,
            max_range=float(self.params.lidar_max_range),
        )

    # ------------------------------------------------------------------ extras
    @property
    def state(self) -> TaskState | None:
        """The current :class:`~activeslam.task.env.TaskState` (device arrays), None before the first reset."""
        return self._state

    @property
    def trace_counts(self) -> dict[str, int]:
        """How many times the shared reset and step of this configuration were traced."""
        return {name: _TRACES[(self.config, *self._reward, name)] for name in ("reset", "step")}


@functools.lru_cache(maxsize=None)
def _compiled_batch(config: TaskConfig, reward: str, criterion: str | None):
    """(jitted batched reset, jitted batched step-or-reset) over N key chains, built once per process."""
    _, reset_one, step_one = _compiled(config, reward, criterion)

    def reset(key_data: jnp.ndarray, params: TaskParams):
        keys, obs, states = jax.vmap(reset_one, in_axes=(0, None))(jax.random.wrap_key_data(key_data), params)
        return jax.random.key_data(keys), obs, states

    def step(key_data, states, actions, reset_mask, reset_key_data, params):
        # Every env steps, those due a reset (NEXT_STEP autoreset) are reset too; a select keeps one.
        keys, obs, stepped, reward, terminated, truncated, info = jax.vmap(step_one, in_axes=(0, 0, 0, None))(
            jax.random.wrap_key_data(key_data), states, actions, params
        )
        r_keys, r_obs, r_states = reset(reset_key_data, params)
        pick = lambda a, b: jnp.where(reset_mask.reshape(reset_mask.shape + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
        new_keys = pick(r_keys, jax.random.key_data(keys))
        states = jax.tree.map(pick, r_states, stepped)
        zero = jnp.zeros_like(reset_mask)
        return (new_keys, pick(r_obs, obs), states, jnp.where(reset_mask, 0.0, reward),
                jnp.where(reset_mask, zero, terminated), jnp.where(reset_mask, zero, truncated), info)

    return jax.jit(reset), jax.jit(step)


class ActiveSLAMVectorEnv(VectorEnv):
    """``num_envs`` lidar worlds behind Gymnasium's ``VectorEnv`` API, one jitted step for all.

    Registered as the vector entry point of ``activeslam/ActiveSLAM-v0``::

        import gymnasium
        envs = gymnasium.make_vec("activeslam:activeslam/ActiveSLAM-v0", num_envs=64,
                                  vectorization_mode="vector_entry_point", map="env2")
        obs, infos = envs.reset(seed=0)                  # obs f32[64, n_beams]
        obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

    It is the same numbers as ``gymnasium.vector.SyncVectorEnv`` over 64
    :class:`ActiveSLAMGymEnv` (env ``i`` seeded ``seed + i``, the same per-env key chains),
    with Gymnasium's default autoreset mode, ``NEXT_STEP``: the step after an episode ends
    resets that env (its action ignored; reward 0, not terminated, not truncated). ``infos``
    holds each :class:`~activeslam.task.env.StepInfo` field batched [num_envs, ...].
    The keyword arguments are :class:`ActiveSLAMGymEnv`'s (``render_mode`` aside).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if kwargs.get("render_mode") is not None:
            raise ValueError("ActiveSLAMVectorEnv does not render; render one ActiveSLAMGymEnv instead")
        kwargs.pop("render_mode", None)
        single = ActiveSLAMGymEnv(**kwargs)
        self.num_envs = int(num_envs)
        self.config, self.params, self.grid = single.config, single.params, single.grid
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, self.num_envs)
        self.action_space = batch_space(single.action_space, self.num_envs)
        self._reset_fn, self._step_fn = _compiled_batch(self.config, *single._reward)
        self._rngs: list[np.random.Generator] | None = None
        self._keys = self._states = None
        self._autoreset = np.zeros(self.num_envs, bool)

    def _draw_keys(self, which: np.ndarray) -> np.ndarray:
        """u32[N, 2] key data: a fresh episode key drawn from env i's generator where ``which``."""
        out = np.zeros((self.num_envs, 2), np.uint32)
        for i in np.flatnonzero(which):
            out[i] = np.asarray(jax.random.key_data(jax.random.key(int(self._rngs[i].integers(0, 2**32)))))
        return out

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        """Start every env: ``(obs f32[N, n_beams], infos)``; env ``i`` is seeded ``seed + i``."""
        if options:
            raise ValueError(f"ActiveSLAMVectorEnv.reset takes no options, got {sorted(options)}")
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        key_data = self._draw_keys(np.ones(self.num_envs, bool))
        self._keys, obs, self._states = self._reset_fn(jnp.asarray(key_data), self.params)
        self._autoreset[:] = False
        pose, coverage = jax.device_get((self._states.pose, self._states.coverage))
        return np.array(obs), {"pose": np.array(pose), "coverage": np.array(coverage)}

    def step(self, actions):
        """One decision of every env: ``(obs, rewards, terminations, truncations, infos)`` (NumPy)."""
        if self._states is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not self.action_space.contains(actions.astype(np.int64)):
            raise ValueError(f"actions must be {self.num_envs} integers in [0, {self.single_action_space.n}), got {actions!r}")
        reset_keys = self._draw_keys(self._autoreset)
        out = self._step_fn(self._keys, self._states, jnp.asarray(actions, jnp.int32), jnp.asarray(self._autoreset),
                            jnp.asarray(reset_keys), self.params)
        self._keys, obs, self._states, reward, terminated, truncated, info = out
        obs, reward, terminated, truncated, info = jax.device_get((obs, reward, terminated, truncated, info))
        infos = host_info(info)
        terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
        self._autoreset = terminated | truncated
        return np.array(obs), np.asarray(reward, np.float64), terminated, truncated, infos
