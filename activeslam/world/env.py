"""The 2D lidar maze world as a pure-JAX, gymnax-style environment.

Example::

    import jax
    from activeslam.world import ActiveSLAMEnv

    env = ActiveSLAMEnv()
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    obs, state, reward, terminated, truncated, info = env.step(jax.random.key(1), state, 0, params)

    # Thousands of environments in lockstep, each free to hold its own map:
    keys = jax.random.split(jax.random.key(0), 4096)
    obs, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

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
import numpy as np
from flax import struct

from activeslam import slam as rbpf
from activeslam.world.coverage import coverage_fraction, scan_fan
from activeslam.world.maps import GridMap, MapData, to_map_data
from activeslam.world.raycast import DEFAULT_ITERS, LONG_ITERS, beam_directions, cast_scan, obstacle_distance
from activeslam.world.robot import PAPER_ACTIONS, integrate_action, path_collision, wrap_angle
from activeslam.world.sensors import compose, lidar_reading, noisy_odometry, relative_motion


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
      slam: carry a particle filter (``activeslam.slam``) in the state; ``info`` then
        reports its ``sigma`` (3x3), every criterion, ``n_eff`` and ``resampled``.
      slam_particles, slam_matcher_iters, slam_free_samples: the filter's shapes
        (``SLAMConfig``). Its grid covers the world map plus 0.5 m at the map's own
        resolution (the filter knows the world's extent, not its walls).
      reward: "extrinsic" (R_F, Eq. 11) or "aug" (R_aug, Eq. 12, needs ``slam``).
      criterion: f of R_aug: "d" (paper), "a", "t", "e" or "entropy".
    """

    n_beams: int = 100
    fov: float = math.pi
    n_substeps: int = 10
    ray_iters: int = DEFAULT_ITERS
    coverage: bool = True
    random_start: bool = False
    start_clearance: float = 0.3
    slam: bool = False
    slam_particles: int = 5
    slam_matcher_iters: int = 18
    slam_free_samples: int = 16
    reward: str = "extrinsic"
    criterion: str = "d"

    def __post_init__(self):
        if self.n_beams < 2:
            raise ValueError(f"n_beams must be >= 2, got {self.n_beams}")
        if not 0 < self.fov <= 2 * math.pi:
            raise ValueError(f"fov must be in (0, 2 pi] radians, got {self.fov}")
        if self.n_substeps < 1 or self.ray_iters < 1:
            raise ValueError("n_substeps and ray_iters must be >= 1")
        if self.reward not in ("extrinsic", "aug"):
            raise ValueError(f"reward must be 'extrinsic' or 'aug', got {self.reward!r}")
        if self.criterion not in CRITERION_KEYS:
            raise ValueError(f"criterion must be one of {sorted(CRITERION_KEYS)}, got {self.criterion!r}")
        if self.reward == "aug" and not self.slam:
            raise ValueError("reward='aug' (Eq. 12) needs the filter's covariance: set slam=True")

    def slam_config(self, map_shape: tuple[int, int]) -> rbpf.SLAMConfig:
        """The filter's static config for a world map of ``map_shape`` cells."""
        margin = int(math.ceil(_SLAM_MARGIN_CELLS))
        h, w = (8 * int(math.ceil((n + 2 * margin) / 8)) for n in map_shape)
        return rbpf.SLAMConfig(
            n_particles=self.slam_particles,
            n_beams=self.n_beams,
            map_shape=(h, w),
            matcher_iters=self.slam_matcher_iters,
            n_free_samples=self.slam_free_samples,
        )


# The criterion names of EnvConfig -> the keys of the filter's info (Eq. 1-5).
CRITERION_KEYS = {"t": "t_opt", "a": "a_opt", "d": "d_opt", "e": "e_opt", "entropy": "entropy"}
# The SLAM grid's margin around the world map, in cells of the map (0.5 m at 5 cm).
_SLAM_MARGIN_CELLS = 10


@struct.dataclass
class EnvParams:
    """Physical constants and the map, as a pytree (vmap over any leaf to sweep it).

    Defaults are the paper's (Sec. 3.1, Table 2) unless noted.
    """

    map: MapData
    # f32[n_beams] noise-free ranges at the map's start pose (cached: a reset costs no cast).
    start_ranges: jnp.ndarray
    # bool[H, W] cells swept by the start scan (bool[1, 1] when coverage is off).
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
    reward_collision: float = -100.0  # Eq. 11
    reward_forward: float = 1.0  # Eq. 11, omega = 0
    reward_turn: float = -0.05  # Eq. 11, omega != 0
    max_steps: int = 500
    success_coverage: float = 0.95
    eta: float = 0.01  # Eq. 12 scale of the uncertainty term (paper Table 2)
    # The particle filter's constants (gmapping's; used when EnvConfig.slam).
    filter: rbpf.SLAMParams = struct.field(default_factory=rbpf.SLAMParams)


@struct.dataclass
class EnvState:
    """One environment's state.

    Fields:
      pose: f32[3] true pose (x, y, theta).
      odom_pose: f32[3] dead-reckoned pose from the noisy odometry.
      time: i32[] decisions taken this episode.
      swept: bool[H, W] cells seen this episode (bool[1, 1] when coverage is off).
      coverage: f32[] fraction of reachable free cells swept.
      slam: the particle filter (``activeslam.slam.FilterState``) when EnvConfig.slam,
        else None.
    """

    pose: jnp.ndarray
    odom_pose: jnp.ndarray
    time: jnp.ndarray
    swept: jnp.ndarray
    coverage: jnp.ndarray
    slam: rbpf.FilterState | None = None


class ActiveSLAMEnv:
    """The lidar robot in a 2D grid world (gymnax 1.0 style, pure functions).

    ``reset(key, params) -> (obs, state)`` and
    ``step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``.
    Observations are the ``n_beams`` noisy ranges in metres. The reward is R_F (Eq. 11).
    ``terminated`` is a collision (reward -100); ``truncated`` is the 500-decision limit,
    through which a learner should bootstrap. ``info`` holds ``pose``, ``odom_pose``,
    ``odom_delta`` (the odometry increment the SLAM sees), ``coverage``, ``collision``,
    ``success``, ``extrinsic_reward`` (R_F, also under R_aug) and ``time``; with
    ``slam=True`` also ``sigma`` (f32[3, 3]), ``slam_pose`` (the filter's mean), ``n_eff``,
    ``resampled`` and every criterion (``d_opt``, ``a_opt``, ``t_opt``, ``e_opt``,
    ``entropy``). Actions are indices into
    ``params.actions``; being jitted, ``step`` cannot raise on an out-of-range index (JAX
    clamps it), so validate actions outside (the Gymnasium adapter does).
    """

    num_actions = len(PAPER_ACTIONS)

    def __init__(self, config: EnvConfig | None = None, **overrides):
        self.config = dataclasses.replace(config or EnvConfig(), **overrides)
        cos, sin = beam_directions(self.config.n_beams, self.config.fov)
        self._beam_cos, self._beam_sin = cos, sin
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
            from activeslam.world.io import load_map

            map = load_map(map)
        if isinstance(map, GridMap):
            map.validate_start()
            map = to_map_data(map)
        if self.config.slam:
            resolutions = np.unique(np.asarray(map.resolution))
            if not np.allclose(resolutions, rbpf.SLAMConfig().resolution, rtol=0, atol=1e-6):
                raise ValueError(
                    f"slam=True needs maps at the filter's {rbpf.SLAMConfig().resolution} m resolution, "
                    f"got {resolutions.tolist()}"
                )
        fields = {f.name for f in dataclasses.fields(EnvParams)}
        unknown = set(overrides) - fields
        if unknown:
            raise TypeError(f"unknown environment parameter(s) {sorted(unknown)}; valid: {sorted(fields - {'map'})}")
        defaults = EnvParams(map=map, start_ranges=jnp.zeros(()), start_swept=jnp.zeros(()), start_logits=jnp.zeros(()))
        base = defaults.replace(**overrides)
        if "filter" not in overrides:
            # The filter treats readings at the lidar's max range as no return.
            r = base.lidar_max_range
            base = base.replace(filter=base.filter.replace(max_range=r, usable_range=r, free_range=r))
        batched = map.occupancy.ndim == 3
        ranges, swept, logits = (self._derive_batched if batched else self._derive)(map, base)
        derived = {"map": map, "start_ranges": ranges, "start_swept": swept, "start_logits": logits}
        if batched:
            # Every other leaf gets the batch axis too, so the params vmap with in_axes=0.
            n = map.occupancy.shape[0]
            batch = lambda x: jnp.broadcast_to(jnp.asarray(x), (n,) + jnp.shape(x))  # noqa: E731
            rest = {
                f.name: jax.tree.map(batch, getattr(base, f.name)) for f in dataclasses.fields(EnvParams) if f.name not in derived
            }
            return EnvParams(**derived, **rest)
        return base.replace(**derived)

    def _derived(self, map_data: MapData, params: EnvParams):
        cfg = self.config
        # Cached for every reset, so it can afford a budget no beam can exhaust.
        iters = max(cfg.ray_iters, LONG_ITERS)
        ranges = cast_scan(map_data, map_data.start_pose, self._beam_cos, self._beam_sin, params.lidar_max_range, iters)
        if cfg.coverage:
            swept = scan_fan(map_data, map_data.start_pose, ranges, cfg.fov)
        else:
            swept = jnp.zeros((1, 1), bool)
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
        k_world, k_slam = jax.random.split(key)
        obs, state = self.reset_world(k_world, params)
        if self.config.slam:
            scfg = self.config.slam_config(params.map.occupancy.shape)
            filt = rbpf.reset_filter(k_slam, scfg, params.filter, state.pose, self._slam_origin(params), obs, self.beam_angles)
            state = state.replace(slam=filt)
        return obs, state

    def _slam_origin(self, params: EnvParams) -> jnp.ndarray:
        return params.map.origin - _SLAM_MARGIN_CELLS * params.map.resolution

    def reset_world(self, key: jax.Array, params: EnvParams) -> tuple[jnp.ndarray, EnvState]:
        """``reset`` without the filter (``state.slam`` is None): what auto-reset needs."""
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
            swept = scan_fan(m, pose, true_ranges, cfg.fov) if cfg.coverage else jnp.zeros((1, 1), bool)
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
    ) -> tuple[jnp.ndarray, EnvState, jnp.ndarray, jnp.ndarray, jnp.ndarray, dict]:
        cfg = self.config
        k_act, k_obs, k_odom, k_slam = jax.random.split(key, 4)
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
            swept = state.swept | scan_fan(params.map, pose, true_ranges, cfg.fov)
            coverage = coverage_fraction(params.map, swept)
        else:
            swept, coverage = state.swept, state.coverage

        # Eq. 11 on the commanded angular velocity.
        extrinsic = jnp.where(
            collision, params.reward_collision, jnp.where(command[1] == 0, params.reward_forward, params.reward_turn)
        )
        reward = extrinsic
        slam_info = {}
        filt = None
        if cfg.slam:
            scfg = cfg.slam_config(params.map.occupancy.shape)
            filt, full = rbpf.filter_step(k_slam, state.slam, odom_delta, obs, self.beam_angles, params.filter, scfg)
            slam_info = {
                "sigma": full["sigma"],
                "slam_pose": full["mu"],
                "n_eff": full["n_eff"],
                "resampled": full["resampled"],
                **{k: full[k] for k in CRITERION_KEYS.values()},
            }
            if cfg.reward == "aug":
                # Eq. 12: the uncertainty term on non-collision steps only.
                f = full[CRITERION_KEYS[cfg.criterion]]
                reward = jnp.where(collision, extrinsic, extrinsic + jnp.tanh(params.eta / f))
        time = state.time + 1
        terminated = collision
        truncated = (time >= params.max_steps) & ~collision
        new_state = EnvState(pose=pose, odom_pose=odom_pose, time=time, swept=swept, coverage=coverage, slam=filt)
        info = {
            "pose": pose,
            "odom_pose": odom_pose,
            "odom_delta": odom_delta,
            "coverage": coverage,
            "collision": collision,
            "success": coverage > params.success_coverage,
            "extrinsic_reward": extrinsic,
            "time": time,
            **slam_info,
        }
        return obs, new_state, reward, terminated, truncated, info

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

    @property
    def beam_angles(self) -> jnp.ndarray:
        """f32[n_beams] beam angles relative to the heading (rad)."""
        return jnp.linspace(-self.config.fov / 2, self.config.fov / 2, self.config.n_beams)


class AutoResetWrapper:
    """Resets an environment (any gymnax-style one) inside ``step`` when it terminates or
    truncates.

    The returned observation and state are the new episode's; ``info["final_obs"]``
    keeps the last observation of the ended episode (bootstrap from it on truncation).
    Resets are cheap at a fixed start (the start scan is cached in the params); with
    the filter on, only the maps of the finished episodes are cleared.
    """

    def __init__(self, env: ActiveSLAMEnv):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key, params):
        return self.env.reset(key, params)

    def step(self, key, state, action, params):
        k_step, k_reset, k_slam = jax.random.split(key, 3)
        obs, next_state, reward, terminated, truncated, info = self.env.step(k_step, state, action, params)
        # Any gymnax-style env works; the lidar world resets without its filter here.
        reset_world = getattr(self.env, "reset_world", self.env.reset)
        reset_obs, reset_state = reset_world(k_reset, params)
        done = terminated | truncated
        slam = getattr(getattr(self.env, "config", None), "slam", False)
        world = jax.tree.map(
            lambda r, s: jnp.where(done, r, s), reset_state, next_state.replace(slam=None) if slam else next_state
        )
        if slam:
            # Clears only the maps of finished episodes: a select over every particle map
            # of the batch would cost more than the filter step itself.
            scfg = self.env.config.slam_config(params.map.occupancy.shape)
            filt = rbpf.reset_where(
                k_slam, done, next_state.slam, reset_state.pose, reset_obs, self.env.beam_angles, params.filter, scfg
            )
            world = world.replace(slam=filt)
        info = dict(info, final_obs=obs)
        obs = jnp.where(done, reset_obs, obs)
        return obs, world, reward, terminated, truncated, info
