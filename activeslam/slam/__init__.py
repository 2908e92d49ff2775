"""SLAM: a gmapping-style Rao-Blackwellised particle filter in JAX.

It knows no environment, task, policy or learner. ``types`` (config, params, state),
``motion`` (gmapping's motion model), ``grid`` (per-particle hit/visit grids and the
matcher's lookup table), ``scan_matcher`` (score, likelihood, hill climbing), ``filter``
(the filter step, resampling, posterior), ``host`` (the filter's grid, shapes and constants
for a world map, a lidar or a log), ``offline`` (the filter over a recorded log),
``metrics`` (SE(2)-aligned ATE), ``carmen`` (CARMEN logs), ``io`` (TUM trajectories, ROS maps).
"""

from activeslam.slam.filter import (
    centred_origin,
    effective_sample_size,
    filter_step,
    filter_step_jit,
    init_filter,
    normalised_weights,
    pose_mean_and_covariance,
    register_scan,
    reset_filter,
    reset_where,
    slot_sources,
    systematic_resample,
)
from activeslam.slam.host import grid_for_map, grid_for_trajectory, params_for_lidar, params_for_log
from activeslam.slam.types import NO_MATCH, FilterState, SLAMConfig, SLAMParams

__all__ = [
    "NO_MATCH",
    "FilterState",
    "SLAMConfig",
    "SLAMParams",
    "centred_origin",
    "effective_sample_size",
    "filter_step",
    "filter_step_jit",
    "grid_for_map",
    "grid_for_trajectory",
    "init_filter",
    "normalised_weights",
    "params_for_lidar",
    "params_for_log",
    "pose_mean_and_covariance",
    "register_scan",
    "reset_filter",
    "reset_where",
    "slot_sources",
    "systematic_resample",
]
