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
  ``n_eff``, ``resampled`` and every criterion (``d_opt``, ``entropy``, ...).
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

from activeslam import ENV_ID
from activeslam.slam.types import SLAMParams
from activeslam.task.env import ActiveSLAMEnv, StepInfo, TaskConfig, TaskParams, TaskState
from activeslam.task.rewards import RewardParams
from activeslam.world.env import EnvParams
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap

__all__ = ["ENV_ID", "ActiveSLAMGymEnv", "host_info"]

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
            gymnasium.logger.warn("step() called after the episode ended; call reset() first")
        out = self._step_fn(self._key, self._state, np.int32(action), self.params)
        self._key, obs, self._state, reward, terminated, truncated, info = out
        obs, reward, terminated, truncated, info = jax.device_get((obs, reward, terminated, truncated, info))
        info = host_info(info)
        self._obs = np.array(obs)
        self._trajectory.append(np.array(info["pose"]))
        terminated, truncated = bool(terminated), bool(truncated)
        self._done = terminated or truncated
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
