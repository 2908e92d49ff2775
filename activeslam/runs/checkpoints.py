"""Orbax checkpoints of a training run's whole carry, and what evaluation needs from them.

``checkpoints/<chunk>/`` in a workdir holds every run's :class:`~activeslam.agents.trainer.RunState`
(parameters, target, optimiser, replay, env states, keys, counters), a JSON ``meta`` and
``files.json`` (the size in bytes of every file orbax wrote, to tell a truncated or emptied
checkpoint before reading it); :func:`load_policy` returns a workdir's learners and their labels
without building a trainer's environments.

Restoring tries the checkpoints newest first: an unreadable one (a truncated, emptied or missing
file, or any failure of orbax to read it) is skipped with one ``warning:`` line naming it and why,
and :class:`CheckpointError` (one line) says when none is readable. A resumed run (the workdir's
writer) moves a skipped checkpoint aside to ``checkpoints/<step>.corrupt-<time>``, so that orbax
saves that step anew.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import os
import sys
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp

from activeslam.runs.build import build_agent
from activeslam.runs.config import load_config
from activeslam.runs.logs import atomic_write
from activeslam.task.env import TaskConfig

FILE_SIZES = "files.json"


class CheckpointError(ValueError):
    """No checkpoint of a workdir is readable (its message is one line, for the CLI)."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def checkpoint_manager(workdir: str):
    import orbax.checkpoint as ocp

    options = ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(os.path.join(workdir, "checkpoints")), options=options)


def save_runs(manager, chunk: int, runs: Any, meta: dict):
    import orbax.checkpoint as ocp

    manager.save(chunk, args=ocp.args.Composite(state=ocp.args.StandardSave(runs), meta=ocp.args.JsonSave(meta)))
    manager.wait_until_finished()
    step_dir = _step_dir(manager, chunk)
    if os.path.isdir(step_dir):
        sizes = {os.path.relpath(os.path.join(d, f), step_dir): os.path.getsize(os.path.join(d, f))
                 for d, _, files in os.walk(step_dir) for f in files}
        atomic_write(os.path.join(step_dir, FILE_SIZES), json.dumps(sizes, indent=0, sort_keys=True) + "\n")


def restore_runs(manager, abstract: Any, *, set_aside: bool = False,
                 warn: Callable[[str], None] = _stderr) -> tuple[Any, dict]:
    """The newest readable checkpoint's runs (shaped, typed and sharded like ``abstract``) and its meta.

    Newer unreadable checkpoints are skipped with one ``warn`` line each and, with ``set_aside``
    (a resumed run, which holds the workdir), renamed to ``<step>.corrupt-<time>``.
    """
    import orbax.checkpoint as ocp

    args = ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
    restored = _restore_newest(manager, lambda step: manager.restore(step, args=args), set_aside, warn)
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


def restore_agents(manager, abstract_agents: Any, *, warn: Callable[[str], None] = _stderr) -> Any:
    """The learners' states alone (``RunState.agent``) of the newest readable checkpoint, shaped
    like ``abstract_agents`` (a partial restore: the env states, replay aside, are not read into a
    trainer's buffers). Unreadable newer checkpoints are skipped with one ``warn`` line each."""
    import orbax.checkpoint as ocp

    item = {"agent": abstract_agents}
    restore_args = ocp.checkpoint_utils.construct_restore_args(item)
    args = ocp.args.Composite(state=ocp.args.PyTreeRestore(item, restore_args=restore_args, partial_restore=True))
    return _restore_newest(manager, lambda step: manager.restore(step, args=args), False, warn)["state"]["agent"]


def load_policy(workdir: str, *, warn: Callable[[str], None] = _stderr) -> Policy:
    """The greedy policies of a workdir's newest readable checkpoint, built from its config.json
    alone (no environment, no trainer); raises :class:`CheckpointError` if no checkpoint is readable."""
    config = load_config(workdir).resolved()
    agent, hypers, labels, _ = build_agent(config)
    static, _ = config.env_settings()
    obs = jnp.zeros((TaskConfig(**static).n_beams,), jnp.float32)
    keys = jax.random.split(jax.random.key(0), len(labels))
    hyper_batch = jax.tree.map(lambda *xs: jnp.stack(xs), *(hypers or [agent.hyper()] * len(labels)))
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    shapes = jax.eval_shape(jax.vmap(lambda k, h: agent.init(k, obs, h)), keys, hyper_batch)
    abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device), shapes)
    states = restore_agents(checkpoint_manager(workdir), abstract, warn=warn)
    return Policy(config=config, agent=agent, states=states, labels=labels)


# ---------------------------------------------------------------------------- unreadable checkpoints
def _restore_newest(manager, restore: Callable[[int], Any], set_aside: bool, warn: Callable[[str], None]) -> Any:
    """``restore(step)`` of the newest step it succeeds on; one ``warn`` line per newer step."""
    workdir = _shown(os.path.dirname(str(manager.directory)))
    skipped = []
    for step in sorted(manager.all_steps(), reverse=True):
        step_dir = _step_dir(manager, step)
        why = _damage(step_dir)
        if why is None:
            restored, why = _attempt(restore, step, step_dir)
            if why is None:
                break
        skipped.append((step, why))
    else:
        detail = "; ".join(f"checkpoint {s} ({why})" for s, why in skipped) or "none found"
        raise CheckpointError(f"no readable checkpoint in {workdir}: {detail}")
    for s, why in skipped:
        aside = ""
        if set_aside:
            src = _step_dir(manager, s)
            dst = f"{src}.corrupt-{time.strftime('%Y%m%d-%H%M%S')}"
            os.rename(src, dst)
            aside = f"moved aside to checkpoints/{os.path.basename(dst)}; "
        warn(f"warning: checkpoint {s} in {workdir} is unreadable ({why}); {aside}using checkpoint {step}")
    if skipped and set_aside:
        manager.reload()  # forget the moved steps, so that they are saved anew
    return restored


def _step_dir(manager, step: int) -> str:
    return os.path.join(str(manager.directory), str(step))


def _shown(path: str) -> str:
    """``path`` relative to the working directory when it lies below it, else absolute."""
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def _damage(step_dir: str) -> str | None:
    """What ``files.json`` says is wrong with a checkpoint's files (None: nothing, or no list)."""
    try:
        with open(os.path.join(step_dir, FILE_SIZES)) as f:
            sizes = json.load(f)
    except (OSError, ValueError):
        return None  # written before files.json existed, or killed before it: orbax alone decides
    for rel, size in sorted(sizes.items()):
        path = os.path.join(step_dir, rel)
        if not os.path.isfile(path):
            return f"missing file {rel}"
        now = os.path.getsize(path)
        if now != size:
            kind = "emptied" if now == 0 else "truncated" if now < size else "overwritten"
            return f"{kind} file {rel}: {now} of {size} bytes"
    return None


def _attempt(restore: Callable[[int], Any], step: int, step_dir: str) -> tuple[Any, str | None]:
    """``(restore(step), None)``, or ``(None, why)`` if orbax fails on the step, quietly: what a
    failed restore leaves on ``sys.unraisablehook`` (its abandoned read coroutines, TensorStore's
    callbacks into the closed event loop: dozens of tracebacks) is dropped."""
    previous = sys.unraisablehook

    def hook(unraisable):
        exc, obj = unraisable.exc_value, unraisable.object
        closed_loop = isinstance(exc, RuntimeError) and str(exc) == "Event loop is closed"
        orbax_read = "orbax" in getattr(getattr(obj, "cr_code", None), "co_filename", "")
        if not (closed_loop or orbax_read):
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        try:
            return restore(step), None
        except Exception as err:  # noqa: BLE001 - whatever orbax fails on, the step is unreadable
            why = _reason(err, step_dir)
        # The failure's frames are free now: collect its coroutines and let the reads in flight end.
        gc.collect()
        time.sleep(0.05)
        gc.collect()
        return None, why
    finally:
        sys.unraisablehook = previous


def _reason(err: BaseException, step_dir: str) -> str:
    """The innermost cause of an orbax failure on one line, paths relative to the step, without
    TensorStore's spec dumps."""
    while err.__cause__ is not None:
        err = err.__cause__
    text = " ".join(str(err).split()).replace(step_dir + os.sep, "")
    for noise in (" [tensorstore_spec", " See full TensorStore details"):
        text = text.split(noise)[0]
    text = text if len(text) <= 200 else text[:199] + "…"
    return f"{type(err).__name__}: {text}"
