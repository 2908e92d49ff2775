"""The 2D lidar maze world as pure JAX functions: the simulator, with no task in it.

:class:`WorldEnv` moves the robot, checks collisions, reads the lidar and the odometry and
tracks ground-truth coverage. What the robot is rewarded for, and the particle filter that
estimates its pose, are the task's (:mod:`activeslam.task`, which builds the gymnax-style
environment the learners train on from this world).

Example::

    import jax
    from activeslam.world import WorldEnv

    world = WorldEnv()
    params = world.make_params("env1")
    obs, state = world.reset(jax.random.key(0), params)
    obs, state, info = world.step(jax.random.key(1), state, 0, params)
    info.collision, info.time_limit, info.coverage

    # Thousands of worlds in lockstep, each free to hold its own map:
    keys = jax.random.split(jax.random.key(0), 4096)
    obs, states = jax.vmap(world.reset, in_axes=(0, None))(keys, params)

Shapes and anything that changes them (beams, substeps, ray budget, coverage on/off,
random starts) live in the static :class:`EnvConfig`; every physical constant lives in
:class:`EnvParams` (a pytree), so it can be vmapped over and swept.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from activeslam.se2 import compose, relative_motion, wrap_angle
from activeslam.world.coverage import coverage_fraction, sweep_scan
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap, MapData, packed_width, to_map_data
from activeslam.world.raycast import DEFAULT_ITERS, LONG_ITERS, cast_scan, obstacle_distance
from activeslam.world.robot import PAPER_ACTIONS, integrate_action, path_collision
from activeslam.world.sensors import beam_angles, lidar_reading, noisy_odometry


def _no_cells(map_data: MapData) -> jnp.ndarray:
    """uint8[H, packed_width(W)]: no cell swept."""
    h, w = map_data.reachable.shape
    return jnp.zeros((h, packed_width(w)), jnp.uint8)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Static configuration: everything that fixes array shapes or program structure.

    Attributes:
      n_beams: lidar beams (paper: 100).
      fov: lidar field of view (rad), beams evenly over [-fov/2, fov/2] (paper: 180°).
      n_substeps: collision checks per decision along the arc (paper: t_a = 0.1 s, 10
        physics steps of Gazebo per 1 s decision).
      ray_iters: ray-casting iteration budget per beam.
      coverage: track ground-truth coverage (the fan test costs more than the lidar).
      random_start: start each episode at a random free pose instead of the map's start.
      start_clearance: minimum obstacle distance (m) of a random start.
    """

    n_beams: int = 100
    fov: float = math.pi
    n_substeps: int = 10
    ray_iters: int = DEFAULT_ITERS
    coverage: bool = True
    random_start: bool = False
    start_clearance: float = 0.3

    def __post_init__(self):
        if self.n_beams < 2:
            raise ValueError(f"n_beams must be >= 2, got {self.n_beams}")
        if not 0 < self.fov <= 2 * math.pi:
            raise ValueError(f"fov must be in (0, 2 pi] radians, got {self.fov}")
        if self.n_substeps < 1 or self.ray_iters < 1:
            raise ValueError("n_substeps and ray_iters must be >= 1")


@struct.dataclass
class EnvParams:
    """Physical constants and the map, as a pytree (vmap over any leaf to sweep it).

    Defaults are the paper's (Sec. 3.1, Table 2) unless noted.
    """

    map: MapData
    # f32[n_beams] noise-free ranges at the map's start pose (cached: a reset costs no cast).
    start_ranges: jnp.ndarray
    # uint8[H, packed_width(W)] cells swept by the start scan, packed (coverage.pack_cells;
    # uint8[1, 1] when coverage is off).
    start_swept: jnp.ndarray
    # f32[H, W] log-weights of random start cells (f32[1, 1] unless random_start).
    start_logits: jnp.ndarray
    actions: jnp.ndarray = struct.field(default_factory=lambda: jnp.asarray(PAPER_ACTIONS, jnp.float32))
    action_time: float = 1.0  # s of simulated time per decision
    collision_radius: float = 0.2  # m
    lidar_noise_std: float = 0.01  # m
    lidar_min_range: float = 0.1  # m
    lidar_max_range: float = 10.0  # m
    lidar_range_resolution: float = 0.01  # m (two-digit decimal precision)
    # (trans_per_m, trans_per_rad, rot_per_rad, rot_per_m, yaw_bias_per_m): see sensors.py.
    odom_noise: jnp.ndarray = struct.field(
        default_factory=lambda: jnp.asarray([0.05, 0.01, 0.05, 0.02, 0.0], jnp.float32)
    )
    actuation_noise_std: float = 0.0  # relative noise on (v, omega) per decision
    max_steps: int = 500  # decisions per episode
    success_coverage: float = 0.95


@struct.dataclass
class EnvState:
    """One environment's state.

    Fields:
      pose: f32[3] true pose (x, y, theta).
      odom_pose: f32[3] dead-reckoned pose from the noisy odometry.
      time: i32[] decisions taken this episode.
      swept: uint8[H, packed_width(W)] cells seen this episode, eight to a byte
        (:func:`~activeslam.world.coverage.unpack_cells` widens them; uint8[1, 1] when
        coverage is off).
      coverage: f32[] fraction of reachable free cells swept.
    """

    pose: jnp.ndarray
    odom_pose: jnp.ndarray
    time: jnp.ndarray
    swept: jnp.ndarray
    coverage: jnp.ndarray


@struct.dataclass
class WorldInfo:
    """What one decision of the world reports (leaves of one environment; vmap adds axes).

    Fields:
      pose: f32[3] true pose after the decision (x, y, theta).
      odom_pose: f32[3] dead-reckoned pose.
      odom_delta: f32[3] the odometry increment (dx, dy, dtheta) the SLAM sees, in the
        previous odometry pose's frame.
      command: f32[2] the commanded (v m/s, omega rad/s) of the action (before actuation noise).
      coverage: f32[] fraction of reachable free cells swept (0 when coverage is off).
      collision: bool[] the robot came closer than ``collision_radius`` to a wall.
      time_limit: bool[] the episode reached ``max_steps`` decisions without a collision.
      success: bool[] coverage above ``success_coverage``.
      time: i32[] decisions taken this episode.
    """

    pose: jnp.ndarray
    odom_pose: jnp.ndarray
    odom_delta: jnp.ndarray
    command: jnp.ndarray
    coverage: jnp.ndarray
    collision: jnp.ndarray
    time_limit: jnp.ndarray
    success: jnp.ndarray
    time: jnp.ndarray


class WorldEnv:
    """The lidar robot in a 2D grid world (pure functions, gymnax-style reset).

    ``reset(key, params) -> (obs, state)`` and
    ``step(key, state, action, params) -> (obs, state, info)`` with a :class:`WorldInfo`.
    Observations are the ``n_beams`` noisy ranges in metres. Actions are indices into
    ``params.actions``; being jitted, ``step`` cannot raise on an out-of-range index (JAX
    clamps it), so validate actions outside (the Gymnasium adapter does). The world pays no
    reward and ends no episode: the task (:mod:`activeslam.task`) does both, from
    ``info.collision`` and ``info.time_limit``.
    """

    num_actions = len(PAPER_ACTIONS)

    def __init__(self, config: EnvConfig | None = None, **overrides):
        self.config = dataclasses.replace(config or EnvConfig(), **overrides)
        self.beam_angles = beam_angles(self.config.n_beams, self.config.fov)
        self._beam_cos, self._beam_sin = jnp.cos(self.beam_angles), jnp.sin(self.beam_angles)
        # Compiled once per env: make_params is called for every map a user loads.
        self._derive = jax.jit(self._derived)
        self._derive_batched = jax.jit(jax.vmap(self._derived, in_axes=(0, None)))

    # ------------------------------------------------------------------ params
    def make_params(self, map: str | GridMap | MapData = "env1", **overrides: Any) -> EnvParams:
        """EnvParams for a built-in name, a map file path, a GridMap or a MapData.

        A MapData whose leaves carry a leading batch axis (``stack_maps``) gives params
        batched the same way (vmap them with ``in_axes=0``).
        Keyword overrides set any EnvParams field (``lidar_noise_std=0.02``, ...).
        """
        if isinstance(map, str):
            map = load_map(map)
        if isinstance(map, GridMap):
            map.validate_start()
            map = to_map_data(map)
        return self.derive_params(map, EnvParams, **overrides)

    def derive_params(self, map: MapData, cls: type = EnvParams, **fields: Any) -> Any:
        """``cls`` (EnvParams or a subclass of it) for ``map`` with the start scan, start sweep
        and random-start logits derived from it; ``fields`` set the other fields."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(fields) - names
        if unknown:
            raise TypeError(f"unknown environment parameter(s) {sorted(unknown)}; valid: {sorted(names - {'map'})}")
        base = cls(map=map, start_ranges=jnp.zeros(()), start_swept=jnp.zeros(()), start_logits=jnp.zeros(()), **fields)
        batched = map.occupancy.ndim == 3
        ranges, swept, logits = (self._derive_batched if batched else self._derive)(map, base)
        derived = {"map": map, "start_ranges": ranges, "start_swept": swept, "start_logits": logits}
        if batched:
            # Every other leaf gets the batch axis too, so the params vmap with in_axes=0.
            n = map.occupancy.shape[0]
            batch = lambda x: jnp.broadcast_to(jnp.asarray(x), (n,) + jnp.shape(x))  # noqa: E731
            rest = {f.name: jax.tree.map(batch, getattr(base, f.name)) for f in dataclasses.fields(cls) if f.name not in derived}
            return cls(**derived, **rest)
        return base.replace(**derived)

    def _derived(self, map_data: MapData, params: EnvParams):
        cfg = self.config
        # Cached for every reset, so it can afford a budget no beam can exhaust.
        iters = max(cfg.ray_iters, LONG_ITERS)
        ranges = cast_scan(map_data, map_data.start_pose, self._beam_cos, self._beam_sin, params.lidar_max_range, iters)
        if cfg.coverage:
            swept = sweep_scan(map_data, _no_cells(map_data), map_data.start_pose, ranges, cfg.fov)
        else:
            swept = jnp.zeros((1, 1), jnp.uint8)
        if cfg.random_start:
            h, w = map_data.reachable.shape
            ii, jj = jnp.meshgrid(jnp.arange(h), jnp.arange(w), indexing="ij")
            centres = map_data.origin + (jnp.stack([jj, ii], -1) + 0.5) * map_data.resolution
            ok = map_data.reachable & (obstacle_distance(map_data, centres) >= cfg.start_clearance)
            logits = jnp.where(ok, 0.0, -jnp.inf)
        else:
            logits = jnp.zeros((1, 1))
        return ranges, swept, logits

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array, params: EnvParams) -> tuple[jnp.ndarray, EnvState]:
        """The first observation f32[n_beams] and state of an episode (start pose: the map's,
        or a random free one with ``random_start``)."""
        cfg = self.config
        k_obs, k_start = jax.random.split(key)
        m = params.map
        if cfg.random_start:
            k_cell, k_head, k_jit = jax.random.split(k_start, 3)
            h, w = m.reachable.shape
            flat = jax.random.categorical(k_cell, params.start_logits.reshape(-1))
            cell = jnp.stack([flat % w, flat // w]).astype(jnp.float32)
            xy = m.origin + (cell + 0.5) * m.resolution
            theta = jax.random.uniform(k_head, (), minval=-jnp.pi, maxval=jnp.pi)
            pose = jnp.concatenate([xy, theta[None]])
            true_ranges = cast_scan(m, pose, self._beam_cos, self._beam_sin, params.lidar_max_range, cfg.ray_iters)
            swept = sweep_scan(m, _no_cells(m), pose, true_ranges, cfg.fov) if cfg.coverage else jnp.zeros((1, 1), jnp.uint8)
        else:
            pose = m.start_pose
            true_ranges = params.start_ranges
            swept = params.start_swept
        obs = self._observe(k_obs, true_ranges, params)
        coverage = coverage_fraction(m, swept) if cfg.coverage else jnp.zeros(())
        state = EnvState(pose=pose, odom_pose=pose, time=jnp.zeros((), jnp.int32), swept=swept, coverage=coverage)
        return obs, state

    def step(
        self, key: jax.Array, state: EnvState, action: int | jnp.ndarray, params: EnvParams
    ) -> tuple[jnp.ndarray, EnvState, WorldInfo]:
        """Apply action ``action`` for ``params.action_time`` seconds: (obs, state, info).

        ``key`` is split in four: actuation, lidar and odometry noise, and a fourth subkey
        that the world leaves to its user (the task's filter, :func:`spare_key`).
        """
        cfg = self.config
        k_act, k_obs, k_odom, _ = jax.random.split(key, 4)
        command = params.actions[action]
        gain = 1.0 + params.actuation_noise_std * jax.random.normal(k_act, (2,))
        v, omega = command[0] * gain[0], command[1] * gain[1]
        path = integrate_action(state.pose, v, omega, params.action_time, cfg.n_substeps)
        collision, index = path_collision(params.map, path, params.collision_radius)
        end = path[index]
        pose = jnp.stack([end[0], end[1], wrap_angle(end[2])])

        true_ranges = cast_scan(params.map, pose, self._beam_cos, self._beam_sin, params.lidar_max_range, cfg.ray_iters)
        obs = self._observe(k_obs, true_ranges, params)
        odom_delta = noisy_odometry(k_odom, relative_motion(state.pose, pose), params.odom_noise)
        odom_pose = compose(state.odom_pose, odom_delta)

        if cfg.coverage:
            swept = sweep_scan(params.map, state.swept, pose, true_ranges, cfg.fov)
            coverage = coverage_fraction(params.map, swept)
        else:
            swept, coverage = state.swept, state.coverage
        time = state.time + 1
        new_state = EnvState(pose=pose, odom_pose=odom_pose, time=time, swept=swept, coverage=coverage)
        info = WorldInfo(
            pose=pose,
            odom_pose=odom_pose,
            odom_delta=odom_delta,
            command=command,
            coverage=coverage,
            collision=collision,
            time_limit=(time >= params.max_steps) & ~collision,
            success=coverage > params.success_coverage,
            time=time,
        )
        return obs, new_state, info

    def _observe(self, key: jax.Array, true_ranges: jnp.ndarray, params: EnvParams) -> jnp.ndarray:
        return lidar_reading(
            key,
            true_ranges,
            params.lidar_noise_std,
            params.lidar_min_range,
            params.lidar_max_range,
            params.lidar_range_resolution,
        )

    @property
    def observation_shape(self) -> tuple[int]:
        return (self.config.n_beams,)


def spare_key(key: jax.Array) -> jax.Array:
    """The subkey of a step's ``key`` that :meth:`WorldEnv.step` leaves unused (for the
    filter the task runs beside the world, so that the world's noise is the same with or
    without it)."""
    return jax.random.split(key, 4)[3]
