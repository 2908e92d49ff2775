"""Experience replay: uniform and proportional prioritized (Schaul et al. 2016), jit-able.

A buffer is a :class:`ReplayState` pytree (ring storage of any item pytree plus, for PER, a
sum tree over the priorities) and pure functions of it; its static shape lives in
:class:`ReplayConfig`. Everything vmaps over a leading batch of buffers (one per seed).

Prioritized replay (Schaul et al. 2016): a transition's priority is ``p = (|δ| + ε)^α`` with
``α = 0.6`` and ``ε = 1e-6``; new items enter at the largest priority seen so far (1 at
first); sampling is proportional, ``P(i) = p_i / Σ_j p_j``, stratified over ``B`` equal
segments of the total mass (Schaul et al. 2016, App. B.2.1); the importance weights are
``w_i = (N P(i))^-β`` normalised by their maximum over the minibatch (as dqn_zoo and
Dopamine do), with β annealed 0.4 → 1 by the learner.

Example::

    cfg = ReplayConfig(capacity=1000, prioritized=True)
    buf = replay_init(cfg, {"obs": jnp.zeros(4), "action": jnp.zeros((), jnp.int32)})
    buf = replay_add(cfg, buf, batch_of_items)                    # leaves [n, ...]
    idx, items, weights = replay_sample(cfg, buf, key, 64, beta=0.4)
    buf = replay_update_priorities(cfg, buf, idx, td_errors)
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """Static shape and priority constants of a buffer (paper Table 2).

    Attributes:
      capacity: items kept; the oldest is overwritten first (paper: 20 000).
      prioritized: proportional PER instead of uniform sampling.
      alpha: priority exponent α′ (0.6).
      priority_eps: δ added to |TD| so that no item has zero probability (1e-6).
    """

    capacity: int = 20_000
    prioritized: bool = False
    alpha: float = 0.6
    priority_eps: float = 1e-6

    def __post_init__(self):
        if self.capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {self.capacity}")
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"PER alpha must be in [0, 1], got {self.alpha}")


@struct.dataclass
class ReplayState:
    """A replay buffer.

    Fields:
      items: pytree of arrays with a leading ``capacity`` axis.
      position: i32[] next slot to write.
      size: i32[] items stored (≤ capacity).
      tree: :class:`SumTree` of the priorities (a 1-leaf dummy for a uniform buffer).
      max_priority: f32[] largest priority ever set (new items get it).
    """

    items: Any
    position: jnp.ndarray
    size: jnp.ndarray
    tree: SumTree
    max_priority: jnp.ndarray


# ---------------------------------------------------------------------------- sum tree
@struct.dataclass
class SumTree:
    """A two-level sum tree: ``K`` nodes of ``L`` leaves each (a B-ary tree of depth 2).

    Fields:
      leaves: f32[K, L] priorities; leaf ``i`` is ``leaves[i // L, i % L]``.
      sums: f32[K] each node's sum of its leaves.

    With ``L ≈ √N`` every operation is O(√N) work in O(1) vectorised steps, which on a CPU
    is far cheaper than the log₂N dependent gathers of a binary tree (the per-op overhead,
    not the arithmetic, dominates at these sizes).
    """

    leaves: jnp.ndarray
    sums: jnp.ndarray


def sum_tree_init(capacity: int, width: int | None = None) -> SumTree:
    """An all-zero tree over ``capacity`` leaves, ``width`` per node (default ≈ √capacity)."""
    if capacity < 1:
        raise ValueError(f"sum tree capacity must be >= 1, got {capacity}")
    width = width or 1 << max(0, (int(round(capacity**0.5)) - 1).bit_length())
    nodes = -(-capacity // width)
    return SumTree(leaves=jnp.zeros((nodes, width), jnp.float32), sums=jnp.zeros(nodes, jnp.float32))


def sum_tree_get(tree: SumTree, indices: jnp.ndarray) -> jnp.ndarray:
    """Leaf values at ``indices: i32[n]``: f32[n]."""
    width = tree.leaves.shape[1]
    return tree.leaves[indices // width, indices % width]


def sum_tree_set(tree: SumTree, indices: jnp.ndarray, values: jnp.ndarray) -> SumTree:
    """Set leaves ``indices: i32[n]`` to ``values: f32[n]`` and refresh their nodes' sums.

    A node's sum is recomputed from its leaves (not incremented), so repeated indices in one
    call and long runs accumulate no drift.
    """
    width = tree.leaves.shape[1]
    node = indices // width
    leaves = tree.leaves.at[node, indices % width].set(values)
    return SumTree(leaves=leaves, sums=tree.sums.at[node].set(leaves[node].sum(-1)))


def sum_tree_total(tree: SumTree) -> jnp.ndarray:
    """f32[] the sum of all leaves."""
    return tree.sums.sum()


def sum_tree_find(tree: SumTree, mass: jnp.ndarray) -> jnp.ndarray:
    """Leaf index holding cumulative mass ``mass: f32[n]`` (prefix sum ≤ mass < prefix + p).

    Masses at or beyond the total (round-off) land on the last non-zero leaf.
    Returns i32[n].
    """
    nodes, width = tree.leaves.shape
    ends = jnp.cumsum(tree.sums)
    last_node = jnp.max(jnp.where(tree.sums > 0, jnp.arange(nodes), 0))
    node = jnp.minimum((ends[None, :] <= mass[:, None]).sum(-1), last_node)
    rest = mass - (ends[node] - tree.sums[node])
    row = tree.leaves[node]
    last_leaf = jnp.max(jnp.where(row > 0, jnp.arange(width), 0), -1)
    leaf = jnp.minimum((jnp.cumsum(row, -1) <= rest[:, None]).sum(-1), last_leaf)
    return (node * width + leaf).astype(jnp.int32)


# ---------------------------------------------------------------------------- buffer
def replay_init(config: ReplayConfig, item: Any) -> ReplayState:
    """An empty buffer for items shaped like ``item`` (one unbatched example pytree)."""
    items = jax.tree.map(lambda x: jnp.zeros((config.capacity,) + jnp.shape(x), jnp.asarray(x).dtype), item)
    tree = sum_tree_init(config.capacity if config.prioritized else 1)
    return ReplayState(
        items=items,
        position=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
        tree=tree,
        max_priority=jnp.ones((), jnp.float32),
    )


def replay_add(config: ReplayConfig, state: ReplayState, items: Any, mask: jnp.ndarray | bool = True) -> ReplayState:
    """Append a batch ``items`` (leaves ``[n, ...]``, n ≤ capacity) in ring order.

    ``mask: bool[]`` turns the call into a no-op when False (for runs that have finished
    while others in the same vmapped program go on), without copying the storage.
    New items get the maximal priority so far (Schaul et al. 2016, Alg. 1).
    """
    n = jax.tree.leaves(items)[0].shape[0]
    if n > config.capacity:
        raise ValueError(f"cannot add {n} items at once to a buffer of capacity {config.capacity}")
    mask = jnp.asarray(mask)
    slots = (state.position + jnp.arange(n)) % config.capacity

    def write(store, new):
        old = store[slots]
        return store.at[slots].set(jnp.where(mask.reshape((1,) * old.ndim), new.astype(store.dtype), old))

    stored = jax.tree.map(write, state.items, items)
    tree = state.tree
    if config.prioritized:
        tree = sum_tree_set(tree, slots, jnp.where(mask, state.max_priority, sum_tree_get(tree, slots)))
    added = jnp.where(mask, n, 0)
    return state.replace(
        items=stored,
        position=(state.position + added) % config.capacity,
        size=jnp.minimum(state.size + added, config.capacity),
        tree=tree,
    )


def replay_sample(
    config: ReplayConfig, state: ReplayState, key: jax.Array, batch_size: int, beta: jnp.ndarray | float = 0.4
) -> tuple[jnp.ndarray, Any, jnp.ndarray]:
    """Draw ``batch_size`` items with replacement from a non-empty buffer.

    Returns ``(indices: i32[B], items: leaves [B, ...], weights: f32[B])``. Uniform
    buffers draw i.i.d. indices and weights of 1; prioritized ones draw one index from each
    of ``B`` equal strata of the priority mass, with importance weights ``(N P(i))^-β``
    divided by their batch maximum.
    """
    if not config.prioritized:
        indices = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
        weights = jnp.ones(batch_size, jnp.float32)
    else:
        total = sum_tree_total(state.tree)
        segment = total / batch_size
        mass = (jnp.arange(batch_size) + jax.random.uniform(key, (batch_size,))) * segment
        # Round-off can push the last stratum past the stored leaves: clip to the filled part.
        indices = jnp.clip(sum_tree_find(state.tree, mass), 0, jnp.maximum(state.size - 1, 0))
        probs = sum_tree_get(state.tree, indices) / total
        weights = (state.size * probs) ** (-jnp.asarray(beta, jnp.float32))
        weights = weights / weights.max()
    items = jax.tree.map(lambda store: store[indices], state.items)
    return indices, items, weights


def priority(config: ReplayConfig, td_errors: jnp.ndarray) -> jnp.ndarray:
    """``p = (|δ| + ε)^α`` (Schaul et al. 2016, proportional variant; paper Alg. 2)."""
    return (jnp.abs(td_errors) + config.priority_eps) ** config.alpha


def replay_update_priorities(
    config: ReplayConfig,
    state: ReplayState,
    indices: jnp.ndarray,
    td_errors: jnp.ndarray,
    mask: jnp.ndarray | bool = True,
) -> ReplayState:
    """Set the priorities of sampled ``indices: i32[B]`` from their ``td_errors: f32[B]``.

    A no-op for uniform buffers, and when ``mask`` is False.
    """
    if not config.prioritized:
        return state
    mask = jnp.asarray(mask)
    new = priority(config, td_errors).astype(jnp.float32)
    tree = sum_tree_set(state.tree, indices, jnp.where(mask, new, sum_tree_get(state.tree, indices)))
    max_priority = jnp.where(mask, jnp.maximum(state.max_priority, new.max()), state.max_priority)
    return state.replace(tree=tree, max_priority=max_priority)
