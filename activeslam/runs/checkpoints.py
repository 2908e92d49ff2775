"""Orbax checkpoints of a training run's whole carry, and what evaluation needs from them.

``checkpoints/<chunk>/`` in a workdir holds every run's :class:`~activeslam.agents.trainer.RunState`
(parameters, target, optimiser, replay, env states, keys, counters) and a JSON ``meta``;
:func:`load_policy` returns a workdir's learners and their labels without building a trainer's
environments.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax
import jax.numpy as jnp

from activeslam.runs.build import build_agent
from activeslam.runs.config import load_config
from activeslam.task.env import TaskConfig


def checkpoint_manager(workdir: str):
    import orbax.checkpoint as ocp

    options = ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(os.path.join(workdir, "checkpoints")), options=options)


def save_runs(manager, chunk: int, runs: Any, meta: dict):
    import orbax.checkpoint as ocp

    manager.save(chunk, args=ocp.args.Composite(state=ocp.args.StandardSave(runs), meta=ocp.args.JsonSave(meta)))
    manager.wait_until_finished()


def restore_runs(manager, abstract: Any) -> tuple[Any, dict]:
    """The latest checkpoint's runs (shaped, typed and sharded like ``abstract``) and its meta."""
    import orbax.checkpoint as ocp

    step = manager.latest_step()
    restored = manager.restore(
        step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
    )
    return restored["state"], restored["meta"]


@dataclasses.dataclass
class Policy:
    """What evaluation needs of a training run: its learner, the learners' states and labels.

    Attributes:
      config: the run's resolved :class:`~activeslam.runs.config.ExperimentConfig`.
      agent: the learner (``agent.greedy_action(state, obs f32[E, n_beams]) -> i32[E]``).
      states: the learners' states, leaves [R, ...] (one per run: agent-major, then seed).
      labels: ``(agent name, seed)`` per run.
    """

    config: Any
    agent: Any
    states: Any
    labels: list


def restore_agents(manager, abstract_agents: Any) -> Any:
    """The learners' states alone (``RunState.agent``) of the latest checkpoint, shaped like
    ``abstract_agents`` (a partial restore: the env states, replay aside, are not read into a
    trainer's buffers)."""
    import orbax.checkpoint as ocp

    item = {"agent": abstract_agents}
    restore_args = ocp.checkpoint_utils.construct_restore_args(item)
    args = ocp.args.Composite(state=ocp.args.PyTreeRestore(item, restore_args=restore_args, partial_restore=True))
    return manager.restore(manager.latest_step(), args=args)["state"]["agent"]


def load_policy(workdir: str) -> Policy:
    """The greedy policies of a workdir's latest checkpoint, built from its config.json alone
    (no environment, no trainer)."""
    config = load_config(workdir).resolved()
    agent, hypers, labels, _ = build_agent(config)
    static, _ = config.env_settings()
    obs = jnp.zeros((TaskConfig(**static).n_beams,), jnp.float32)
    keys = jax.random.split(jax.random.key(0), len(labels))
    hyper_batch = jax.tree.map(lambda *xs: jnp.stack(xs), *(hypers or [agent.hyper()] * len(labels)))
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    shapes = jax.eval_shape(jax.vmap(lambda k, h: agent.init(k, obs, h)), keys, hyper_batch)
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device), shapes)
    states = restore_agents(checkpoint_manager(workdir), abstract)
    return Policy(config=config, agent=agent, states=states, labels=labels)
