"""SLAM: a gmapping-style Rao-Blackwellised particle filter in JAX (SPEC §2).

``types`` (config, params, state), ``motion`` (gmapping's motion model), ``grid``
(per-particle hit/visit grids and the matcher's lookup table), ``scan_matcher`` (score,
likelihood, hill climbing), ``filter`` (the filter step, resampling, posterior),
``metrics`` (SE(2)-aligned ATE), ``carmen`` (CARMEN logs), ``io`` (TUM trajectories,
ROS maps, figures), ``synthetic`` (CARMEN logs from the simulator), ``benchmark``.
"""

from activeslam.slam.filter import (
    centred_origin,
    criteria,
    effective_sample_size,
    filter_step,
    filter_step_jit,
    grid_for_map,
    init_filter,
    normalised_weights,
    pose_mean_and_covariance,
    register_scan,
    reset_filter,
    reset_where,
    slot_sources,
    systematic_resample,
)
from activeslam.slam.types import NO_MATCH, FilterState, SLAMConfig, SLAMParams

__all__ = [
    "NO_MATCH",
    "FilterState",
    "SLAMConfig",
    "SLAMParams",
    "centred_origin",
    "criteria",
    "effective_sample_size",
    "filter_step",
    "filter_step_jit",
    "grid_for_map",
    "init_filter",
    "normalised_weights",
    "pose_mean_and_covariance",
    "register_scan",
    "reset_filter",
    "reset_where",
    "slot_sources",
    "systematic_resample",
]
