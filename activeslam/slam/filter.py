"""The Rao-Blackwellised particle filter (gmapping, ``GridSlamProcessor::processScan``).

One call of :func:`filter_step` processes one odometry increment and one scan:

1. **motion** (every step): every particle draws its pose from gmapping's motion model
   (``motion.py``); the distance and rotation travelled since the last update accumulate;
2. **update schedule**: the step is an *update* when the odometry has travelled
   ``linear_update`` (1 m) or turned ``angular_update`` (0.5 rad) since the last update, or
   after ``temporal_update`` steps (off by default), as gmapping's ROS node. Only an update
   runs steps 3-6; between updates the particles diffuse under the motion model alone;
3. **scan matching**: each particle's pose is refined by hill climbing on its own map,
   falling back to the motion-model pose when the best score is not above ``min_score``
   (``scan_matcher.py``); with ``SLAMConfig.proposal = "gaussian"`` a matched particle is
   then drawn from a Gaussian fit of the scan likelihood around its matched pose;
4. **weights**: the log-likelihood of the scan at the refined pose is added to the
   particle's log-weight; the normalised weights are
   ``w̄ ∝ exp((log w - max log w) / (ogain * n))`` and ``N_eff = 1 / Σ w̄²``;
5. **resampling** (systematic) when ``N_eff < resample_threshold * n`` (the paper: n/4); the
   log-weights restart at zero. Surviving particles keep their slot and their map; only
   the slots of discarded particles receive a copy of a survivor's map;
6. **mapping**: the scan is added to every particle's map at its pose (``grid.py``).

The **posterior** (Eq. 13-14), every step: the weighted mean pose μ and covariance Σ of the
particles with their normalised weights (a circular mean for θ, wrapped residuals); at an
update, of the matched particles with the new weights *before* resampling (as Eq. 14 is
written: after resampling, most particles are copies and Σ is singular); otherwise of the
particles after the motion step. Σ thus grows with travel between updates and shrinks at
them.

Everything is a pure function of arrays with static shapes; vmap it over environments
(``jax.vmap(filter_step, in_axes=(0, 0, 0, 0, None, None, None))``) and it compiles once.
Under ``vmap``, a per-environment branch would become a select that runs both sides, so
the update (steps 3-6) is batched by hand (a custom batching rule): the environments due
an update this step are gathered, ``SLAMConfig.update_lanes(batch)`` at a time, in as many
passes as needed, and matched and mapped in place on the batch's maps. The cost of a
batched step follows the number of updates due, not the batch size; nothing is skipped.
The map copies of step 5 are made in place too, in a loop over the copies needed.

Example::

    import jax
    from activeslam.slam import SLAMConfig, SLAMParams, reset_filter, filter_step

    config, params = SLAMConfig(map_shape=(240, 240)), SLAMParams()
    state = reset_filter(key, config, params, pose0, origin, ranges0, beam_angles)
    state, info = filter_step(key, state, odom_delta, ranges, beam_angles, params, config)
    info.mu, info.sigma, info.n_eff, info.updated, info.resampled, info.criteria["d_opt"]
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from activeslam import uncertainty
from activeslam.se2 import wrap_angle
from activeslam.slam import grid, scan_matcher
from activeslam.slam.motion import draw_from_motion
from activeslam.slam.types import FilterInfo, FilterState, SLAMConfig, SLAMParams

# ----------------------------------------------------------------------------- weights


def normalised_weights(log_weights: jnp.ndarray, gain: jnp.ndarray | float = 1.0) -> jnp.ndarray:
    """w̄ = softmax(gain * log_weights) (gmapping ``normalize()`` with gain 1 / (ogain n)).

    Args:
      log_weights: f32[P]; gain: scalar.
    Returns:
      f32[P] non-negative weights summing to one.
    """
    z = gain * (log_weights - jnp.max(log_weights))
    w = jnp.exp(z)
    return w / jnp.sum(w)


def effective_sample_size(weights: jnp.ndarray) -> jnp.ndarray:
    """N_eff = 1 / Σ w̄² of normalised weights f32[P] (f32[], between 1 and P)."""
    return 1.0 / jnp.sum(weights**2)


def systematic_resample(key: jax.Array, weights: jnp.ndarray) -> jnp.ndarray:
    """Systematic resampling: one uniform offset, P evenly spaced pointers.

    Particle j is drawn ``floor(P w̄_j)`` or ``ceil(P w̄_j)`` times, ``P w̄_j`` in
    expectation (unbiased), with the least variance of the standard schemes.

    Args:
      key: PRNG key; weights: f32[P] normalised weights.
    Returns:
      i32[P] the drawn indices, non-decreasing.
    """
    n = weights.shape[0]
    u = (jax.random.uniform(key, (), weights.dtype) + jnp.arange(n, dtype=weights.dtype)) / n
    cdf = jnp.cumsum(weights)
    cdf = cdf.at[-1].set(1.0)  # round-off must not push the last pointer past the end
    return jnp.clip(jnp.searchsorted(cdf, u, side="right"), 0, n - 1).astype(jnp.int32)


def slot_sources(indices: jnp.ndarray) -> jnp.ndarray:
    """Place a resampled set so that survivors keep their slot (fewest map copies).

    Args:
      indices: i32[P] drawn particle indices (any order).
    Returns:
      i32[P] ``src`` with ``src[p] = p`` for every drawn particle p and, for the slots of
      particles not drawn, the extra copies of the others; as a multiset, ``src`` equals
      ``indices``.
    """
    n = indices.shape[0]
    copies = jnp.zeros(n, jnp.int32).at[indices].add(1)
    extras = jnp.repeat(jnp.arange(n, dtype=jnp.int32), jnp.maximum(copies - 1, 0), total_repeat_length=n)
    dead = copies == 0
    rank = jnp.cumsum(dead) - 1
    return jnp.where(dead, extras[jnp.clip(rank, 0, n - 1)], jnp.arange(n, dtype=jnp.int32))


# ----------------------------------------------------------------------------- posterior


def pose_mean_and_covariance(particles: jnp.ndarray, weights: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Weighted mean pose and covariance of a particle set (Eq. 13-14).

    θ's mean is circular, ``atan2(Σ w̄ sin θ, Σ w̄ cos θ)``, and its residuals are wrapped
    to [-π, π) before the outer products.

    Args:
      particles: f32[P, 3] poses (x, y, θ); weights: f32[P] normalised.
    Returns:
      (mu f32[3], sigma f32[3, 3]) in (m, m, rad).
    """
    xy = jnp.sum(weights[:, None] * particles[:, :2], 0)
    theta = jnp.arctan2(jnp.sum(weights * jnp.sin(particles[:, 2])), jnp.sum(weights * jnp.cos(particles[:, 2])))
    mu = jnp.concatenate([xy, theta[None]])
    r = particles - mu
    r = r.at[:, 2].set(wrap_angle(r[:, 2]))
    sigma = jnp.einsum("p,pi,pj->ij", weights, r, r)
    return mu, 0.5 * (sigma + sigma.T)


# ----------------------------------------------------------------------------- map copies


def _copy_slots_loop(maps: tuple[jnp.ndarray, ...], src: jnp.ndarray) -> tuple[jnp.ndarray, ...]:
    """maps[b, p] <- maps[b, src[b, p]] for every (b, p) with src != p, in place.

    maps: tuple of [B, P, ...]; src: i32[B, P]. A survivor's slot is never overwritten
    (``slot_sources``), so the copies do not interfere.
    """
    b, p = src.shape
    need = (src != jnp.arange(p, dtype=src.dtype)).reshape(-1)
    count = jnp.sum(need)
    order = jnp.nonzero(need, size=b * p, fill_value=0)[0]

    def copy(k, maps):
        flat = order[k]
        e, slot = flat // p, flat % p
        source = src[e, slot]
        out = []
        for m in maps:
            zeros = (0,) * (m.ndim - 2)
            piece = jax.lax.dynamic_slice(m, (e, source) + zeros, (1, 1) + m.shape[2:])
            out.append(jax.lax.dynamic_update_slice(m, piece, (e, slot) + zeros))
        return tuple(out)

    return jax.lax.fori_loop(0, count, copy, tuple(maps))


@jax.custom_batching.custom_vmap
def _copy_slots(maps, src):
    return _copy_slots_loop(maps, src)


@_copy_slots.def_vmap
def _copy_slots_vmap(axis_size, in_batched, maps, src):
    # Fold the new batch axis into the leading one and copy in one loop, instead of the
    # default rule (a select over every map of the batch at every step).
    maps_batched, src_batched = in_batched
    maps = tuple(m if bt else jnp.broadcast_to(m, (axis_size,) + m.shape) for m, bt in zip(maps, maps_batched))
    if not src_batched:
        src = jnp.broadcast_to(src, (axis_size,) + src.shape)
    flat = tuple(m.reshape((-1,) + m.shape[2:]) for m in maps)
    out = _copy_slots(flat, src.reshape((-1,) + src.shape[2:]))
    out = tuple(o.reshape(m.shape) for o, m in zip(out, maps))
    return out, tuple(True for _ in out)


def copy_particle_maps(maps: tuple[jnp.ndarray, ...], src: jnp.ndarray) -> tuple[jnp.ndarray, ...]:
    """``maps[p] <- maps[src[p]]`` for every slot whose source is another particle.

    Args:
      maps: tuple of f32[P, ...] per-particle arrays; src: i32[P] from ``slot_sources``.
    Returns:
      the tuple with the copies made (only ``src[p] != p`` slots are written).
    """
    out = _copy_slots(tuple(m[None] for m in maps), src[None])
    return tuple(o[0] for o in out)


def _clear_loop(maps: tuple[jnp.ndarray, ...], flags: jnp.ndarray, fills: tuple[float, ...]) -> tuple[jnp.ndarray, ...]:
    """maps[b] <- fill for every b with flags[b], in place (maps: tuple of [B, ...])."""
    count = jnp.sum(flags)
    order = jnp.nonzero(flags, size=flags.shape[0], fill_value=0)[0]

    def clear(k, maps):
        e = order[k]
        out = []
        for m, fill in zip(maps, fills):
            piece = jnp.full((1,) + m.shape[1:], fill, m.dtype)
            out.append(jax.lax.dynamic_update_slice(m, piece, (e,) + (0,) * (m.ndim - 1)))
        return tuple(out)

    return jax.lax.fori_loop(0, count, clear, tuple(maps))


# ----------------------------------------------------------------------------- the filter


def init_filter(config: SLAMConfig, pose: jnp.ndarray, origin: jnp.ndarray) -> FilterState:
    """A filter at a known pose with empty maps and equal weights (the paper's: known start pose).

    Args:
      config: shapes.
      pose: f32[3] start pose (x, y, theta) (m, rad).
      origin: f32[2] world position of the grid's lower-left corner (m).
    """
    p = config.n_particles
    pose = jnp.asarray(pose, jnp.float32)
    return FilterState(
        particles=jnp.broadcast_to(pose, (p, 3)),
        log_weights=jnp.zeros((p,), jnp.float32),
        counts=grid.empty_counts(config),
        match=grid.empty_match(config),
        origin=jnp.asarray(origin, jnp.float32),
        step=jnp.zeros((), jnp.int32),
        n_resamples=jnp.zeros((), jnp.int32),
        n_updates=jnp.zeros((), jnp.int32),
        travel=jnp.zeros((), jnp.float32),
        turn=jnp.zeros((), jnp.float32),
        since=jnp.zeros((), jnp.int32),
    )


def centred_origin(config: SLAMConfig, pose: jnp.ndarray) -> jnp.ndarray:
    """f32[2] the origin that puts ``pose`` at the centre of the grid."""
    w, h = config.extent
    return jnp.asarray(pose, jnp.float32)[:2] - jnp.asarray([w / 2, h / 2], jnp.float32)


def register_scan(
    key: jax.Array, state: FilterState, ranges: jnp.ndarray, beam_angles: jnp.ndarray, params: SLAMParams, config: SLAMConfig
) -> FilterState:
    """Add a scan to every particle's map at the particle's pose (no motion, no matching)."""
    keys = jax.random.split(key, config.n_particles)
    counts, match = jax.vmap(grid.register_scan, in_axes=(0, 0, 0, None, 0, None, None, None, None))(
        keys, state.counts, state.match, state.origin, state.particles, ranges, beam_angles, params, config
    )
    return state.replace(counts=counts, match=match)


def reset_filter(
    key: jax.Array,
    config: SLAMConfig,
    params: SLAMParams,
    pose: jnp.ndarray,
    origin: jnp.ndarray,
    ranges: jnp.ndarray,
    beam_angles: jnp.ndarray,
) -> FilterState:
    """``init_filter`` followed by the first scan registered at the known start pose."""
    return register_scan(key, init_filter(config, pose, origin), ranges, beam_angles, params, config)


def reset_where(
    key: jax.Array,
    done: jnp.ndarray,
    state: FilterState,
    pose: jnp.ndarray,
    ranges: jnp.ndarray,
    beam_angles: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
) -> FilterState:
    """``reset_filter`` where ``done``, the state unchanged elsewhere: for auto-reset.

    A ``jnp.where`` over the whole state would read and write every map of a batch at
    every step; here, also under vmap, only the maps of the environments that are done
    are cleared (in place, in a loop over them) and receive the start scan (in passes, as
    the scheduled update's map update): a step where no episode ended touches no map.

    Args:
      key: PRNG key; done: bool[] whether to reset.
      state: the filter; pose: f32[3] the new episode's start pose.
      ranges: f32[n_beams] the new episode's first scan.
    """
    p = config.n_particles
    pose = jnp.asarray(pose, jnp.float32)
    impl = str(jax.random.key_impl(key))
    params_b = jax.tree.map(lambda a: jnp.asarray(a)[None], params)
    args = (jnp.asarray(done, bool)[None], jax.random.key_data(key)[None], pose[None], state.counts[None],
            state.match[None], state.origin[None], jnp.asarray(ranges, jnp.float32)[None],
            jnp.asarray(beam_angles, jnp.float32)[None], params_b)
    counts, match = (o[0] for o in _batched(_reset_batch, config, impl)(*args))
    start = jnp.broadcast_to(pose, (p, 3))
    fresh = FilterState(
        particles=jnp.where(done, start, state.particles),
        log_weights=jnp.where(done, 0.0, state.log_weights),
        counts=counts,
        match=match,
        origin=state.origin,
        step=jnp.where(done, 0, state.step),
        n_resamples=jnp.where(done, 0, state.n_resamples),
        n_updates=jnp.where(done, 0, state.n_updates),
        travel=jnp.where(done, 0.0, state.travel),
        turn=jnp.where(done, 0.0, state.turn),
        since=jnp.where(done, 0, state.since),
    )
    return fresh


def update_due(state: FilterState, odom_delta: jnp.ndarray, params: SLAMParams):
    """Accumulate an odometry increment and decide whether this step is an update.

    Returns:
      (due bool[], travel f32[], turn f32[], since i32[]): the totals *including* this step
      (gmapping's ``m_linearDistance``, ``m_angularDistance``; reset at an update by the caller).
    """
    travel = state.travel + jnp.hypot(odom_delta[0], odom_delta[1])
    turn = state.turn + jnp.abs(wrap_angle(odom_delta[2]))
    since = state.since + 1
    temporal = (params.temporal_update > 0) & (since >= params.temporal_update)
    due = (travel >= params.linear_update) | (turn >= params.angular_update) | temporal
    return due, travel, turn, since


def _lanes(order, c, k, b):
    """The filters of pass ``c``: indices i32[k] (``b`` where the pass has no filter), clipped, valid."""
    idx = jax.lax.dynamic_slice(order, (c * k,), (k,))
    return idx, jnp.minimum(idx, b - 1), idx < b


def _map_passes(order, n_passes, k, map_keys, poses, counts, match, origin, ranges, beam_angles, params, config):
    """Register each listed filter's scan in its particles' maps at ``poses``, ``k`` filters a
    pass, in place (``order``: i32 filter indices, ``b`` for none; every other argument has the
    batch axis B). ``map_keys[e]`` is split into the particles' keys, as ``register_scan``."""
    b, p = poses.shape[:2]
    h, w = config.map_shape
    hw = h * w
    slot_of = lambda e: e[:, None] * p + jnp.arange(p, dtype=jnp.int32)  # noqa: E731
    # The beams' world directions, for every filter (due or not) before the passes: computed
    # inside a pass, XLA fuses the cos and sin into every consumer of the scan's cells and
    # evaluates them again for each of a hit's nine neighbours (the same values).
    dir_x, dir_y = grid.beam_directions(poses, beam_angles[:, None, :])

    def map_pass(c, carry):
        count_rows, match_rows = carry
        idx, e, valid = _lanes(order, c, k, b)
        prm = jax.tree.map(lambda a: a[e], params)
        pkeys = jax.vmap(lambda key: jax.random.split(key, p))(map_keys[e])
        cells = lambda key, org, pose, r, angles, prm, dx, dy: grid.scan_cells(  # noqa: E731
            key, org, pose, r, angles, prm, config, (dx, dy))
        free, hit_index, update, hi, hj, hit = jax.vmap(jax.vmap(cells, in_axes=(0, None, 0, None, None, None, 0, 0)))(
            pkeys, origin[e], poses[e], ranges[e], beam_angles[e], prm, dir_x[e], dir_y[e])
        slots = slot_of(e)
        total = b * p * hw

        def rows(local):
            ok = valid.reshape((-1,) + (1,) * (local.ndim - 1)) & (local < hw)
            return jnp.where(ok, slots.reshape(slots.shape + (1,) * (local.ndim - 2)) * hw + local, total).reshape(-1)

        if config.n_free_samples:
            count_rows = count_rows.at[rows(free), 1].add(1.0, mode="drop")
        count_rows = count_rows.at[rows(hit_index)].add(update.reshape(-1, 4), mode="drop")
        offers = lambda org, hi, hj, hit, prm, slot: grid.match_offers(  # noqa: E731
            count_rows, match_rows, org, hi, hj, hit, prm, config, slot)
        index, values = jax.vmap(jax.vmap(offers, in_axes=(None, 0, 0, 0, None, 0)))(
            origin[e], hi, hj, hit & valid[:, None, None], prm, slots)
        match_rows = match_rows.at[rows(index)].set(values.reshape(-1, 2), mode="drop")
        return count_rows, match_rows

    count_rows, match_rows = jax.lax.fori_loop(
        0, n_passes, map_pass, (counts.reshape(b * p * hw, 4), match.reshape(b * p * hw, 2)))
    return count_rows.reshape(counts.shape), match_rows.reshape(match.shape)


def _due_order(due, config):
    """(order, n_passes, k): the due filters' indices in passes of ``config.update_lanes(B)``."""
    b = due.shape[0]
    k = config.update_lanes(b)
    passes = -(-b // k)
    # One pass of padding beyond the last: with a single possible pass (k = b), the slice of
    # the due filters would start at a constant 0, the loop's whole body would be invariant
    # and XLA would hoist it out of the loop, running it even when nothing is due.
    order = jnp.nonzero(due, size=(passes + 1) * k, fill_value=b)[0].astype(jnp.int32)
    return order, (jnp.sum(due.astype(jnp.int32)) + k - 1) // k, k


def _reset_batch(done, keys, pose, counts, match, origin, ranges, beam_angles, params, config, impl):
    """Clear the maps of the ``done`` filters of a batch and register their first scan at
    ``pose``, in place (every argument with the batch axis B; ``keys`` key data)."""
    b, p = counts.shape[:2]
    counts, match = _clear_loop((counts, match), done, (0.0, grid.NO_MATCH))
    order, n_passes, k = _due_order(done, config)
    poses = jnp.broadcast_to(pose[:, None, :], (b, p, 3))
    keys = jax.random.wrap_key_data(keys, impl=impl)
    return _map_passes(order, n_passes, k, keys, poses, counts, match, origin, ranges, beam_angles, params, config)


def _update_batch(due, keys, drawn, log_weights, counts, match, origin, ranges, beam_angles, params, config, impl):
    """Steps 3-6 of the module docstring for the due filters of a batch, in place.

    Every argument has a leading batch axis B (``params``' leaves included); ``keys`` is the
    key data of (resampling key, mapping key) per filter. Returns, per filter, the poses
    before resampling, the new log-weights, normalised weights, N_eff, whether it resampled,
    the resampling sources, the matcher's scores, likelihoods, acceptances and evaluations,
    the poses after resampling, and the maps.
    """
    b, p = drawn.shape[:2]
    h, w = config.map_shape
    hw = h * w
    if b * p * hw >= 2**31:
        raise ValueError(f"{b} filters x {p} particles x {hw} cells exceed int32 cell indices; use smaller batches")
    keys = jax.random.wrap_key_data(keys, impl=impl)
    order, n_passes, k = _due_order(due, config)
    slot_of = lambda e: e[:, None] * p + jnp.arange(p, dtype=jnp.int32)  # noqa: E731
    match_rows = match.reshape(b * p * hw, 2)
    lanes_of = lambda e: jax.tree.map(lambda a: a[e], params)  # noqa: E731

    # 3-4. Matching and weights, pass by pass (reads the maps only).
    def match_pass(c, carry):
        poses, lw, score, loglik, matched, evaluations = carry
        idx, e, _ = _lanes(order, c, k, b)
        prm = lanes_of(e)
        r, angles, org, start = ranges[e], beam_angles[e], origin[e], drawn[e]
        usable = jax.vmap(scan_matcher.usable_beams)(r, prm)
        bx, by = jax.vmap(scan_matcher.beam_points)(r, angles, usable)
        slots = slot_of(e)
        climb = lambda org, pose, bx, by, usable, prm, slot: scan_matcher.hill_climb(  # noqa: E731
            match_rows, org, pose, bx, by, usable, prm, config, slot)
        climb = jax.vmap(jax.vmap(climb, in_axes=(None, 0, None, None, None, None, 0)))
        pose_m, sc, ev = climb(org, start, bx, by, usable, prm, slots)
        ok = sc > prm.min_score[:, None]
        pz = jnp.where(ok[..., None], pose_m, start)
        pz = pz.at[..., 2].set(wrap_angle(pz[..., 2]))

        def likelihood(org, pose, bx, by, usable, prm, slot):
            d2 = scan_matcher.endpoint_sq_distance(
                match_rows, org, pose[0], pose[1], jnp.cos(pose[2]), jnp.sin(pose[2]), bx, by, config, slot)
            return scan_matcher.scan_likelihood(d2, usable, prm)

        ll = jax.vmap(jax.vmap(likelihood, in_axes=(None, 0, None, None, None, None, 0)))(org, pz, bx, by, usable, prm, slots)
        if config.proposal == "gaussian":
            # Draw each matched particle from the likelihood's Laplace fit around its matched
            # pose; its weight increment is the fit's evidence (a failed match keeps the
            # motion-model pose and its likelihood, as above).
            fit = lambda org, pose, bx, by, usable, prm, slot: scan_matcher.laplace_proposal(  # noqa: E731
                match_rows, org, pose, bx, by, usable, prm, config, slot)
            scale, _, log_ev = jax.vmap(jax.vmap(fit, in_axes=(None, 0, None, None, None, None, 0)))(
                org, pz, bx, by, usable, prm, slots)
            noise = jax.vmap(lambda kk: jax.random.normal(jax.random.fold_in(kk, 1), (p, 3)))(keys[e, 1])
            drawn_pz = pz + jnp.einsum("kpij,kpj->kpi", scale, noise)
            drawn_pz = drawn_pz.at[..., 2].set(wrap_angle(drawn_pz[..., 2]))
            pz = jnp.where(ok[..., None], drawn_pz, pz)
            ll = jnp.where(ok, log_ev, ll)
        put = lambda a, v: a.at[idx].set(v, mode="drop")  # noqa: E731
        return (put(poses, pz), put(lw, log_weights[e] + ll), put(score, sc), put(loglik, ll), put(matched, ok),
                put(evaluations, ev))

    zeros = jnp.zeros((b, p), jnp.float32)
    init = (drawn, log_weights, zeros, zeros, jnp.zeros((b, p), bool), jnp.zeros((b, p), jnp.int32))
    poses, lw, score, loglik, matched, evaluations = jax.lax.fori_loop(0, n_passes, match_pass, init)

    # 4-5. Weights and resampling decisions of every filter (cheap; unchanged where not due).
    gain = 1.0 / (params.ogain * p)
    weights = jax.vmap(normalised_weights)(lw, gain)
    n_eff = jax.vmap(effective_sample_size)(weights)
    resampled = due & (n_eff < params.resample_threshold * p)
    drawn_idx = jax.vmap(systematic_resample)(keys[:, 0], weights)
    src = jnp.where(resampled[:, None], jax.vmap(slot_sources)(drawn_idx), jnp.arange(p, dtype=jnp.int32))
    after = jnp.take_along_axis(poses, src[..., None], axis=1)
    counts, match = _copy_slots_loop((counts, match), src)

    # 6. Mapping, pass by pass, in place.
    counts, match = _map_passes(order, n_passes, k, keys[:, 1], after, counts, match, origin, ranges, beam_angles, params,
                                config)
    return poses, lw, weights, n_eff, resampled, src, score, loglik, matched, evaluations, after, counts, match


@functools.lru_cache(maxsize=None)
def _batched(fn, config: SLAMConfig, impl: str):
    """``fn`` (``_update_batch`` or ``_reset_batch``) for ``config``, with a batching rule that
    folds new batch axes into the leading one (nested vmaps: one batch of B1 * B2 * ... filters)."""

    @jax.custom_batching.custom_vmap
    def update(*args):
        return fn(*args, config, impl)

    @update.def_vmap
    def rule(axis_size, in_batched, *args):
        args = [jax.tree.map(lambda a, bt: a if bt else jnp.broadcast_to(a, (axis_size,) + jnp.shape(a)), x, bx)
                for x, bx in zip(args, in_batched)]
        flat = jax.tree.map(lambda a: a.reshape((-1,) + a.shape[2:]), args)
        out = update(*flat)
        out = jax.tree.map(lambda o: o.reshape((axis_size, -1) + o.shape[1:]), out)
        return out, jax.tree.map(lambda _: True, out)

    return update


def filter_step(
    key: jax.Array,
    state: FilterState,
    odom_delta: jnp.ndarray,
    ranges: jnp.ndarray,
    beam_angles: jnp.ndarray,
    params: SLAMParams,
    config: SLAMConfig,
    active: jnp.ndarray | bool = True,
) -> tuple[FilterState, FilterInfo]:
    """Process one odometry increment and one scan (see the module docstring).

    Args:
      key: PRNG key.
      state: the filter.
      odom_delta: f32[3] odometry increment (dx, dy, dθ) in the previous odometry pose's
        frame (the world's ``WorldInfo.odom_delta``).
      ranges: f32[n_beams] readings (m); ``>= params.max_range`` means no return.
      beam_angles: f32[n_beams] beam angles relative to the heading (rad).
      params, config: see ``types.py`` (``config`` is static under jit).
      active: bool[]; where False the filter is held: the state comes back unchanged,
        and its maps are neither read nor written (a trainer's finished runs).
    Returns:
      (state, info): the new filter and a :class:`~activeslam.slam.types.FilterInfo` (the
      posterior μ and Σ, N_eff, whether the step updated and resampled, the weights,
      particles, matcher scores and every criterion of Σ).
    """
    p = config.n_particles
    k_motion, k_resample, k_map = jax.random.split(key, 3)
    odom_delta = jnp.asarray(odom_delta, jnp.float32)
    ranges = jnp.asarray(ranges, jnp.float32)
    beam_angles = jnp.asarray(beam_angles, jnp.float32)

    # 1. Motion model (every step); 2. the schedule.
    drawn = draw_from_motion(k_motion, state.particles, odom_delta, params)
    due, travel, turn, since = update_due(state, odom_delta, params)
    active = jnp.asarray(active, bool)
    due = due & active

    # 3-6. The update, where due (a batch of one here; under vmap, the due filters of the batch).
    impl = str(jax.random.key_impl(key))
    keys = jax.random.key_data(jnp.stack([k_resample, k_map]))
    params_b = jax.tree.map(lambda a: jnp.asarray(a)[None], params)
    args = (due[None], keys[None], drawn[None], state.log_weights[None], state.counts[None], state.match[None],
            state.origin[None], ranges[None], beam_angles[None], params_b)
    out = _batched(_update_batch, config, impl)(*args)
    (before, log_weights, weights, n_eff, resampled, src, score, loglik, matched, evaluations, poses, counts,
     match) = (o[0] for o in out)

    # Posterior (Eq. 13-14): at an update, before resampling; otherwise after the motion step.
    mu, sigma = pose_mean_and_covariance(before, weights)
    log_weights = jnp.where(resampled, 0.0, log_weights)
    weights = jnp.where(resampled, 1.0 / p, weights)

    new_state = FilterState(
        particles=poses,
        log_weights=log_weights,
        counts=counts,  # not written where nothing is due (held filters included)
        match=match,
        origin=state.origin,
        step=state.step + 1,
        n_resamples=state.n_resamples + resampled.astype(jnp.int32),
        n_updates=state.n_updates + due.astype(jnp.int32),
        travel=jnp.where(due, 0.0, travel),
        turn=jnp.where(due, 0.0, turn),
        since=jnp.where(due, 0, since),
    )
    small = lambda new, old: jnp.where(active, new, old)  # noqa: E731
    new_state = new_state.replace(**{f: small(getattr(new_state, f), getattr(state, f)) for f in
                                     ("particles", "log_weights", "step", "n_resamples", "n_updates", "travel", "turn",
                                      "since")})
    info = FilterInfo(
        mu=mu,
        sigma=sigma,
        n_eff=n_eff,
        updated=due,
        resampled=resampled,
        weights=weights,
        particles=poses,
        score=score[src],
        likelihood=loglik[src],
        matched=matched[src],
        evaluations=evaluations[src],
        criteria=uncertainty.all_criteria(sigma),
    )
    return new_state, info


@functools.partial(jax.jit, static_argnames=("config",))
def filter_step_jit(key, state, odom_delta, ranges, beam_angles, params, config):
    """``filter_step`` jitted with ``config`` static (a convenience for host loops)."""
    return filter_step(key, state, odom_delta, ranges, beam_angles, params, config)
