"""Configuration, parameters and state of the particle filter.

``SLAMConfig`` is static (hashable; it fixes every array shape and the program
structure: pass it as a static argument to ``jax.jit``); ``SLAMParams`` holds every
constant as a pytree leaf, so that a sweep can vmap over it; ``FilterState`` is one
filter (one environment): vmap over a leading axis of all three leaves for a batch.

Defaults are gmapping's ROS defaults (openslam_gmapping, ``slam_gmapping``) except where
the paper says otherwise (5 particles, resampling at N_eff < n/4).
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
from flax import struct

# Value of a match-table entry whose 3x3 neighbourhood holds no occupied cell (metres):
# far enough from any endpoint that exp(-d^2 / sigma) underflows to exactly 0.
NO_MATCH = 1.0e4

PROPOSALS = ("mode", "gaussian")
"""Where an update puts a matched particle (``SLAMConfig.proposal``)."""


@dataclasses.dataclass(frozen=True)
class SLAMConfig:
    """Static configuration: everything that fixes array shapes or the program.

    Attributes:
      n_particles: particles (the paper: 5; gmapping's default is 30).
      n_beams: lidar beams per scan (the simulator: 100; the CARMEN logs: 180-361).
      map_shape: (H, W) cells of every particle's grid; row 0 at the bottom, as in
        ``activeslam.world.maps``.
      resolution: cell size (m); gmapping's ``delta`` is 0.05.
      matcher_iters: fixed iteration budget of the hill-climbing scan matcher; each
        iteration scores 6 poses (gmapping evaluates about 110 poses per particle and
        scan on Intel, i.e. 18 iterations).
      n_free_samples: free-space samples traced per beam (stratified along the beam,
        re-jittered every scan), bounding the cost of the map update.
      update_capacity: under ``vmap``, the filters of a batch that are due an update
        (``SLAMParams.linear_update``, ...) are matched and mapped in passes of
        ``ceil(update_capacity * batch)`` filters, at most ``max_update_lanes`` (``None``:
        no cap), as many passes as needed: all due updates run, and the cost follows the
        number due, not the batch (``filter.py``).
      max_update_lanes: the cap on a pass. On a CPU small passes are fastest, as a pass
        pays for all its lanes whether or not each holds a due filter (docs/BENCHMARKS.md);
        on an accelerator, where a pass runs its filters in parallel, ``None`` lets the
        passes grow with the batch.
      proposal: where an update puts a matched particle: ``"mode"``, at the matcher's
        pose (gmapping's ROS node), or ``"gaussian"``, at a draw from a Gaussian fitted to
        the scan likelihood around it (Grisetti et al.'s improved proposal;
        ``scan_matcher.laplace_proposal``), its weight increment the fit's evidence.
    """

    n_particles: int = 5
    n_beams: int = 100
    map_shape: tuple[int, int] = (240, 240)
    resolution: float = 0.05
    matcher_iters: int = 18
    n_free_samples: int = 16
    update_capacity: float = 0.25
    max_update_lanes: int | None = 2
    proposal: str = "mode"

    def __post_init__(self):
        h, w = self.map_shape
        object.__setattr__(self, "map_shape", (int(h), int(w)))
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        if self.n_beams < 1:
            raise ValueError(f"n_beams must be >= 1, got {self.n_beams}")
        if min(self.map_shape) < 8:
            raise ValueError(f"map_shape must be at least 8 x 8 cells, got {self.map_shape}")
        if not self.resolution > 0:
            raise ValueError(f"resolution must be positive (m), got {self.resolution}")
        if self.matcher_iters < 0 or self.n_free_samples < 0:
            raise ValueError("matcher_iters and n_free_samples must be >= 0")
        if not 0 < self.update_capacity <= 1:
            raise ValueError(f"update_capacity must be in (0, 1], got {self.update_capacity}")
        if self.max_update_lanes is not None and self.max_update_lanes < 1:
            raise ValueError(f"max_update_lanes must be >= 1 or None, got {self.max_update_lanes}")
        if self.proposal not in PROPOSALS:
            raise ValueError(f"proposal must be one of {PROPOSALS}, got {self.proposal!r}")

    def update_lanes(self, batch: int) -> int:
        """Filters matched together in one pass of a batch of ``batch`` (``update_capacity``,
        ``max_update_lanes``)."""
        lanes = max(1, min(batch, math.ceil(self.update_capacity * batch)))
        return lanes if self.max_update_lanes is None else min(lanes, self.max_update_lanes)

    @property
    def extent(self) -> tuple[float, float]:
        """(width, height) of the grid in metres."""
        h, w = self.map_shape
        return (w * self.resolution, h * self.resolution)


@struct.dataclass
class SLAMParams:
    """The filter's constants as a pytree (vmap over any leaf to sweep it).

    Motion model (gmapping ``drawFromMotion``; ROS names): ``srr`` translation noise per
    metre of translation, ``srt`` rotation noise per metre, ``str`` translation noise per
    radian of rotation, ``stt`` rotation noise per radian (see ``motion.py``).
    Scan matcher: score kernel ``sigma`` (m²: exp(-d² / sigma)), initial steps ``lstep``
    (m) and ``astep`` (rad), ``max_halvings`` step halvings, ``min_score`` below which the
    odometry pose is kept. Weights: ``lsigma`` (m²) and ``null_likelihood`` of a beam with
    no match (gmapping: -0.5 / lsigma per beam), ``ogain`` (the log-weights are divided by
    ``ogain * n_particles`` before normalising). Resampling when
    ``N_eff < resample_threshold * n_particles``. Map: a cell is occupied when
    ``hits > occ_threshold * visits`` (gmapping's fullness threshold).
    Sensor: readings ``>= max_range`` are no-returns (no hit; free space traced up to
    ``free_range``), readings ``> usable_range`` are not matched nor marked as hits.
    Update schedule (gmapping's ``linearUpdate``, ``angularUpdate``, ``temporalUpdate``): the
    motion model moves the particles at every step; scan matching, weights, resampling and
    the map update run only at the steps where the odometry has travelled ``linear_update``
    metres or turned ``angular_update`` radians (sum of the increments' norms and |dθ|) since
    the last update, or ``temporal_update`` steps have passed (``<= 0``: off). With
    ``linear_update = angular_update = 0`` every step is an update.
    """

    srr: float = 0.1
    srt: float = 0.2
    str: float = 0.1
    stt: float = 0.2
    sigma: float = 0.05
    lsigma: float = 0.075
    null_likelihood: float = -0.5
    ogain: float = 3.0
    lstep: float = 0.05
    astep: float = 0.05
    max_halvings: int = 5
    min_score: float = 0.0
    resample_threshold: float = 0.25
    occ_threshold: float = 0.1
    max_range: float = 10.0
    usable_range: float = 10.0
    free_range: float = 10.0
    linear_update: float = 1.0
    angular_update: float = 0.5
    temporal_update: float = 0.0


@struct.dataclass
class FilterState:
    """One Rao-Blackwellised particle filter (one environment).

    Fields:
      particles: f32[P, 3] particle poses (x, y, theta) in metres and radians.
      log_weights: f32[P] accumulated gmapping log-likelihoods since the last resampling.
      counts: f32[P, H, W, 4] per cell (hits, visits, sum of hit x offsets, sum of hit y
        offsets); offsets are in cells from the cell centre, so that the mean hit point
        of a cell is ``centre + resolution * sum / hits`` (gmapping's PointAccumulator).
      match: f32[P, H, W, 2] the scan matcher's lookup table: for each cell, the mean hit
        point (world metres) of the occupied cell of its 3x3 neighbourhood that lies
        nearest to its centre, ``NO_MATCH`` where there is none. Kept in step with
        ``counts`` around every hit (``grid.py``).
      origin: f32[2] world (x, y) of the lower-left corner of cell [0, 0] (m).
      step: i32[] scans processed since the reset.
      n_resamples: i32[] resamplings since the reset.
      n_updates: i32[] updates (matching, weights, map) since the reset.
      travel: f32[] odometry distance (m) since the last update (or the reset).
      turn: f32[] odometry rotation |dθ| (rad) since the last update.
      since: i32[] steps since the last update.
    """

    particles: jnp.ndarray
    log_weights: jnp.ndarray
    counts: jnp.ndarray
    match: jnp.ndarray
    origin: jnp.ndarray
    step: jnp.ndarray
    n_resamples: jnp.ndarray
    n_updates: jnp.ndarray
    travel: jnp.ndarray
    turn: jnp.ndarray
    since: jnp.ndarray


@struct.dataclass
class FilterInfo:
    """What one filter step reports (one filter; vmap adds leading axes).

    Fields:
      mu: f32[3], sigma: f32[3, 3] posterior mean and covariance (Eq. 13-14) of the
        particles with their normalised weights: at an update, of the matched particles
        before resampling; otherwise after the motion step.
      n_eff: f32[] N_eff of the weights (at an update: before resampling).
      updated: bool[] whether this step was an update (ran the matcher, the weights and
        the map update; ``SLAMParams.linear_update``).
      resampled: bool[] whether this step resampled (a loop closure of the paper's Fig. 7).
      weights: f32[P] normalised weights after this step (uniform after resampling).
      particles: f32[P, 3] the particle poses after this step (after resampling).
      score: f32[P], likelihood: f32[P] each particle's matcher score and log-likelihood
        (with ``proposal = "gaussian"``, of a matched particle: the fit's log-evidence, its
        weight increment; 0 at a step without update).
      matched: bool[P] whether the matched pose was kept (score > min_score).
      evaluations: i32[P] poses scored by the matcher.
      criteria: every criterion of ``sigma`` by its record key (``d_opt``, ``entropy``, ...:
        :data:`activeslam.uncertainty.CRITERION_KEYS`), f32[] each.
    """

    mu: jnp.ndarray
    sigma: jnp.ndarray
    n_eff: jnp.ndarray
    updated: jnp.ndarray
    resampled: jnp.ndarray
    weights: jnp.ndarray
    particles: jnp.ndarray
    score: jnp.ndarray
    likelihood: jnp.ndarray
    matched: jnp.ndarray
    evaluations: jnp.ndarray
    criteria: dict
