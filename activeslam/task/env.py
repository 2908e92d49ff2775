"""The active-SLAM task: the lidar world, a particle filter beside it, and a reward.

:class:`ActiveSLAMEnv` is the gymnax 1.0-style environment the learners train on::

    import jax
    from activeslam.task import ActiveSLAMEnv

    env = ActiveSLAMEnv(coverage=False)                       # R_F (Eq. 11), no filter
    params = env.make_params("env1")
    obs, state = env.reset(jax.random.key(0), params)
    obs, state, reward, terminated, truncated, info = env.step(jax.random.key(1), state, 0, params)

    env = ActiveSLAMEnv(slam=True, reward="aug", criterion="d")   # R_aug (Eq. 12) on the filter's Σ
    params = env.make_params("env1", eta=0.01, lidar_noise_std=0.02)

Each decision steps the world (:class:`~activeslam.world.env.WorldEnv`); with ``slam=True``
the filter (:mod:`activeslam.slam`) then processes the decision's odometry increment and
scan, and the reward (:mod:`activeslam.task.rewards`) is paid on what the world and the
filter report. ``terminated`` is a collision (R_F −100), ``truncated`` the 500-decision
limit, through which a learner bootstraps. ``info`` is a :class:`StepInfo`.

The static :class:`TaskConfig` extends the world's :class:`~activeslam.world.env.EnvConfig`
with the filter's shapes; :class:`TaskParams` extends its
:class:`~activeslam.world.env.EnvParams` with the filter's constants
(:class:`~activeslam.slam.SLAMParams`) and the reward's (:class:`RewardParams`), so any of
them can be vmapped over and swept.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from activeslam.autoreset import AutoResetInfo, AutoResetWrapper
from activeslam.slam import host
from activeslam.slam.filter import filter_step, reset_filter, reset_where
from activeslam.slam.types import PROPOSALS, FilterState, SLAMConfig, SLAMParams
from activeslam.task.rewards import RewardFn, RewardParams, extrinsic_reward, make_reward
from activeslam.world.env import EnvConfig, EnvParams, EnvState, WorldEnv, WorldInfo, spare_key
from activeslam.world.io import load_map
from activeslam.world.maps import GridMap, MapData, to_map_data


@dataclasses.dataclass(frozen=True)
class TaskConfig(EnvConfig):
    """The world's static configuration plus the filter's.

    Attributes (beyond :class:`~activeslam.world.env.EnvConfig`'s):
      slam: run a particle filter beside the world; ``info`` then reports its ``sigma``
        (3x3), every criterion, ``n_eff`` and ``resampled``.
      slam_particles, slam_matcher_iters, slam_free_samples, slam_proposal: the filter's
        shapes and proposal (:class:`~activeslam.slam.SLAMConfig`). Its grid covers the
        world map plus ``host.MARGIN_CELLS`` cells a side at the map's resolution.
    """

    slam: bool = False
    slam_particles: int = 5
    slam_matcher_iters: int = 18
    slam_free_samples: int = 16
    slam_proposal: str = "mode"

    def __post_init__(self):
        super().__post_init__()
        if self.slam_particles < 1:
            raise ValueError(f"slam_particles must be >= 1, got {self.slam_particles}")
        if self.slam_matcher_iters < 0 or self.slam_free_samples < 0:
            raise ValueError("slam_matcher_iters and slam_free_samples must be >= 0")
        if self.slam_proposal not in PROPOSALS:
            raise ValueError(f"slam_proposal must be one of {PROPOSALS}, got {self.slam_proposal!r}")

    def slam_config(self, map_shape: tuple[int, int]) -> SLAMConfig:
        """The filter's static config for a world map of ``map_shape`` cells."""
        shape, _ = host.grid_for_map(map_shape, 0.0, 0.0)
        return SLAMConfig(
            n_particles=self.slam_particles,
            n_beams=self.n_beams,
            map_shape=shape,
            matcher_iters=self.slam_matcher_iters,
            n_free_samples=self.slam_free_samples,
            proposal=self.slam_proposal,
        )


@struct.dataclass
class TaskParams(EnvParams):
    """The world's constants plus the filter's and the reward's (one pytree)."""

    filter: SLAMParams = struct.field(default_factory=SLAMParams)
    reward: RewardParams = struct.field(default_factory=RewardParams)


@struct.dataclass
class TaskState(EnvState):
    """The world's state plus the filter (``slam``: a :class:`~activeslam.slam.FilterState`
    with ``slam=True``, else None)."""

    slam: FilterState | None = None


@struct.dataclass
class StepInfo(WorldInfo):
    """What one decision of the task reports: the world's :class:`WorldInfo` fields and

    Fields:
      extrinsic_reward: f32[] R_F (Eq. 11), also under R_aug (the paper's Table 3 reports it).
      sigma: f32[3, 3] the filter's pose covariance (Eq. 14), or None without the filter.
      slam_pose: f32[3] the filter's mean pose (Eq. 13), or None.
      n_eff: f32[] effective sample size of the weights, or None.
      updated: bool[] whether the filter updated at this decision (matching, weights, map;
        gmapping's schedule), or None.
      resampled: bool[] whether the filter resampled at this decision, or None.
      criteria: {record key: f32[]} every criterion of ``sigma`` (``d_opt``, ``entropy``,
        ...: :data:`activeslam.uncertainty.CRITERION_KEYS`), or None.
    """

    extrinsic_reward: jnp.ndarray
    sigma: jnp.ndarray | None = None
    slam_pose: jnp.ndarray | None = None
    n_eff: jnp.ndarray | None = None
    updated: jnp.ndarray | None = None
    resampled: jnp.ndarray | None = None
    criteria: dict | None = None


# Constants that must be strictly positive (the others of non-negative default: >= 0).
_POSITIVE = {"action_time", "lidar_max_range", "lidar_range_resolution", "max_steps", "success_coverage", "eta", "sigma",
             "lsigma", "ogain", "lstep", "astep"}
_AT_MOST_ONE = {"success_coverage", "resample_threshold", "occ_threshold"}


def check_params(world: EnvParams, filt: SLAMParams, reward: RewardParams) -> None:
    """Raise one clear ValueError naming the first constant that is not finite or out of range
    (what the CLI's ``--set``, the Gymnasium adapter and ``make_params`` all pass through)."""
    defaults = {**_fields(EnvParams, EnvParams(map=None, start_ranges=None, start_swept=None, start_logits=None)),
                **_fields(SLAMParams, SLAMParams()), **_fields(RewardParams, RewardParams())}
    values = {**{k: v for k, v in _fields(EnvParams, world).items() if k in _WORLD_PARAM_FIELDS},
              **_fields(SLAMParams, filt), **_fields(RewardParams, reward)}
    for name, value in values.items():
        a = np.asarray(value, np.float64)
        shown = a.tolist()
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {shown}")
        if np.all(np.asarray(defaults[name]) >= 0) and np.any(a < 0):
            raise ValueError(f"{name} must be >= 0, got {shown}")
        if name in _POSITIVE and np.any(a <= 0):
            raise ValueError(f"{name} must be > 0, got {shown}")
        if name in _AT_MOST_ONE and np.any(a > 1):
            raise ValueError(f"{name} must be <= 1, got {shown}")
    if np.any(np.asarray(world.lidar_min_range) >= np.asarray(world.lidar_max_range)):
        raise ValueError(f"lidar_min_range ({world.lidar_min_range}) must be below lidar_max_range ({world.lidar_max_range})")


def _fields(cls: type, obj: Any) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(cls)}


_CONFIG_FIELDS = {f.name for f in dataclasses.fields(TaskConfig)}
_WORLD_PARAM_FIELDS = {f.name for f in dataclasses.fields(EnvParams)} - {"map", "start_ranges", "start_swept", "start_logits"}
_REWARD_PARAM_FIELDS = {f.name for f in dataclasses.fields(RewardParams)}
_FILTER_PARAM_FIELDS = {f.name for f in dataclasses.fields(SLAMParams)}


class ActiveSLAMEnv:
    """World + filter + reward, gymnax 1.0 style (module docstring).

    Args:
      config: a :class:`TaskConfig` (default: the paper's world, no filter).
      reward: a :class:`~activeslam.task.rewards.RewardFn` object, or its name
        (``"extrinsic"``: R_F; ``"aug"``: R_aug, which needs ``slam=True``).
      criterion: ``f`` of R_aug when ``reward="aug"`` (``"d"``, ``"a"``, ``"t"``, ``"e"``,
        ``"entropy"``; default ``"d"``).
      **overrides: :class:`TaskConfig` fields (``coverage=False``, ``slam=True``, ...).
    """

    def __init__(self, config: TaskConfig | None = None, *, reward: str | RewardFn = "extrinsic",
                 criterion: str | None = None, **overrides: Any):
        unknown = set(overrides) - _CONFIG_FIELDS
        if unknown:
            raise TypeError(f"unknown task configuration field(s) {sorted(unknown)}; valid: {sorted(_CONFIG_FIELDS)}")
        self.config = dataclasses.replace(config or TaskConfig(), **overrides)
        self.reward = make_reward(reward, criterion) if isinstance(reward, str) else reward
        if self.reward.needs_filter and not self.config.slam:
            raise ValueError("reward 'aug' (Eq. 12) needs the filter's covariance: set slam=True")
        self.world = WorldEnv(EnvConfig(**_fields(EnvConfig, self.config)))
        self.beam_angles = self.world.beam_angles

    num_actions = WorldEnv.num_actions

    @property
    def observation_shape(self) -> tuple[int]:
        return self.world.observation_shape

    # ------------------------------------------------------------------ params
    def make_params(self, map: str | GridMap | MapData = "env1", **overrides: Any) -> TaskParams:
        """TaskParams for a built-in name, a map file path, a GridMap or a MapData.

        A MapData whose leaves carry a leading batch axis (``stack_maps``) gives params
        batched the same way (vmap them with ``in_axes=0``). Keyword overrides set any
        world constant (``lidar_noise_std=0.02``), reward constant (``eta=1e-3``) or filter
        constant (``resample_threshold=0.5``) by its field name, or a whole ``filter=``
        :class:`~activeslam.slam.SLAMParams` or ``reward=`` :class:`RewardParams`. The
        filter's no-return range follows the lidar's ``lidar_max_range`` unless ``filter``
        or ``max_range`` is given.
        """
        if isinstance(map, str):
            map = load_map(map)
        if isinstance(map, GridMap):
            map.validate_start()
            map = to_map_data(map)
        if self.config.slam:
            resolutions = np.unique(np.asarray(map.resolution))
            if not np.allclose(resolutions, SLAMConfig().resolution, rtol=0, atol=1e-6):
                raise ValueError(
                    f"slam=True needs maps at the filter's {SLAMConfig().resolution} m resolution, "
                    f"got {resolutions.tolist()}"
                )
        world_kw = {k: v for k, v in overrides.items() if k in _WORLD_PARAM_FIELDS}
        reward_kw = {k: v for k, v in overrides.items() if k in _REWARD_PARAM_FIELDS}
        filter_kw = {k: v for k, v in overrides.items() if k in _FILTER_PARAM_FIELDS}
        unknown = set(overrides) - set(world_kw) - set(reward_kw) - set(filter_kw) - {"filter", "reward"}
        if unknown:
            valid = sorted(_WORLD_PARAM_FIELDS | _REWARD_PARAM_FIELDS | _FILTER_PARAM_FIELDS | {"filter", "reward"})
            raise TypeError(f"unknown environment parameter(s) {sorted(unknown)}; valid: {valid}")
        world_defaults = EnvParams(map=map, start_ranges=jnp.zeros(()), start_swept=jnp.zeros(()),
                                   start_logits=jnp.zeros(()), **world_kw)
        filt = overrides.get("filter")
        if filt is None:
            # The filter treats readings at the lidar's max range as no return.
            filt = host.params_for_lidar(world_defaults.lidar_max_range).replace(**filter_kw)
        elif filter_kw:
            raise TypeError("give filter constants either in filter= or by name, not both")
        reward = overrides.get("reward") or RewardParams()
        reward = reward.replace(**reward_kw)
        check_params(world_defaults, filt, reward)
        return self.world.derive_params(map, TaskParams, **world_kw, filter=filt, reward=reward)

    def _slam_setup(self, params: TaskParams) -> tuple[SLAMConfig, jnp.ndarray]:
        _, origin = host.grid_for_map(params.map.occupancy.shape, params.map.origin, params.map.resolution)
        return self.config.slam_config(params.map.occupancy.shape), origin

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array, params: TaskParams) -> tuple[jnp.ndarray, TaskState]:
        k_world, k_slam = jax.random.split(key)
        obs, world = self.world.reset(k_world, params)
        filt = None
        if self.config.slam:
            config, origin = self._slam_setup(params)
            filt = reset_filter(k_slam, config, params.filter, world.pose, origin, obs, self.beam_angles)
        return obs, TaskState(**_fields(EnvState, world), slam=filt)

    def step(
        self, key: jax.Array, state: TaskState, action: int | jnp.ndarray, params: TaskParams, active=True
    ) -> tuple[jnp.ndarray, TaskState, jnp.ndarray, jnp.ndarray, jnp.ndarray, StepInfo]:
        """One decision. ``active=False`` holds the filter (no map read or written, its state
        unchanged); the auto-reset's ``step_held`` uses it for a trainer's finished runs."""
        obs, world, w = self.world.step(key, state, action, params)
        filt, slam_info, criteria = None, {}, None
        if self.config.slam:
            config, _ = self._slam_setup(params)
            filt, full = filter_step(spare_key(key), state.slam, w.odom_delta, obs, self.beam_angles, params.filter, config,
                                     active)
            criteria = full.criteria
            slam_info = dict(sigma=full.sigma, slam_pose=full.mu, n_eff=full.n_eff, updated=full.updated,
                             resampled=full.resampled)
        reward = self.reward(w, criteria, params.reward)
        info = StepInfo(**_fields(WorldInfo, w), extrinsic_reward=extrinsic_reward(w, params.reward),
                        criteria=criteria, **slam_info)
        new_state = TaskState(**_fields(EnvState, world), slam=filt)
        return obs, new_state, reward, w.collision, w.time_limit, info

    def auto_reset(self) -> "TaskAutoReset":
        """The auto-resetting version of this env (what the trainer steps)."""
        return TaskAutoReset(self)


class TaskAutoReset(AutoResetWrapper):
    """Auto-reset that clears only the filters of finished episodes.

    A ``where`` over every particle map of a batch would cost more than the filter step
    itself; the world resets by ``where``, the filter by
    :func:`~activeslam.slam.filter.reset_where`.
    """

    def step_held(self, key, state, action, params, hold):
        """``step`` with the state unchanged where ``hold``, without copying particle maps:
        the filter is held inside the step and no held episode is reset."""
        k_step, k_reset, k_spare = jax.random.split(key, 3)
        obs, next_state, reward, terminated, truncated, info = self.env.step(k_step, state, action, params, ~hold)
        done = terminated | truncated
        reset_obs, new_state = self.reset_done(k_reset, k_spare, done & ~hold, next_state, params)
        small = lambda n, o: jnp.where(hold, o, n)  # noqa: E731
        world = jax.tree.map(small, EnvState(**_fields(EnvState, new_state)), EnvState(**_fields(EnvState, state)))
        held = TaskState(**_fields(EnvState, world), slam=new_state.slam)  # the filter held itself
        return (jnp.where(done, reset_obs, obs), held, reward, terminated, truncated,
                AutoResetInfo(final_obs=obs, step=info))

    def reset_done(self, key, spare_key, done, state, params):
        env = self.env
        reset_obs, reset_world = env.world.reset(key, params)
        world = jax.tree.map(lambda r, s: jnp.where(done, r, s), reset_world, EnvState(**_fields(EnvState, state)))
        filt = None
        if env.config.slam:
            config, _ = env._slam_setup(params)
            filt = reset_where(spare_key, done, state.slam, reset_world.pose, reset_obs, env.beam_angles, params.filter,
                               config)
        return reset_obs, TaskState(**_fields(EnvState, world), slam=filt)
