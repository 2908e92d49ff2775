"""A training experiment on the lidar world: the loop over chunks, the workdir, resume and the summary.

:func:`run_experiment` is what ``python -m experiments.train`` calls. It builds the fused
:class:`~activeslam.agents.trainer.Trainer` from an
:class:`~activeslam.runs.config.ExperimentConfig` (:mod:`activeslam.runs.build`), runs it in
chunks and, in the workdir, writes (:mod:`activeslam.runs.logs`, :mod:`activeslam.runs.checkpoints`):

* ``config.json``: the resolved configuration (checked on ``resume``);
* ``episodes.csv``: one row per training episode and run;
* ``chunks.csv``: one row per chunk (episodes, mean return, greedy success rate, env-steps/s);
* ``tb/events.out.tfevents.*``: the same as TensorBoard scalars;
* ``checkpoints/<step>/``: orbax checkpoints of the *whole* carry (parameters, target,
  optimiser, replay, env states, keys, counters), every ``checkpoint_every`` episodes,
  written to a temporary directory and renamed (atomic);
* ``summary.json`` and ``summary.md``: the final greedy evaluation, per run and over seeds;
* ``steps/chunk_<n>.npz`` (with the SLAM in training: ``--reward aug`` or
  ``--log-uncertainty``): D-opt and entropy of the filter's Σ at every training step
  (:func:`activeslam.runs.logs.load_step_logs` reads them back per episode).

Training uses the world without coverage tracking (10× cheaper per step); the greedy
evaluations, which measure success (coverage > 95 %), run with it.

Example::

    cfg = ExperimentConfig(agent="d3qn", map="env1", episodes=500, seeds=5)
    summary = run_experiment(cfg, "runs/d3qn")
"""

from __future__ import annotations

import json
import os
import time
from typing import Any, Callable

import jax
import numpy as np

from activeslam.agents.trainer import Trainer, episodes_from_logs
from activeslam.policies.heuristic import reactive_action
from activeslam.runs.build import build
from activeslam.runs.checkpoints import checkpoint_manager, restore_runs, save_runs
from activeslam.runs.config import ConfigError, ExperimentConfig, has_checkpoint, load_config
from activeslam.runs.lock import workdir_lock
from activeslam.runs.logs import (
    CHUNK_FIELDS,
    EPISODE_FIELDS,
    append_csv,
    atomic_write,
    tensorboard_scalars,
    tensorboard_writer,
    truncate_csv,
    truncate_step_logs,
    write_step_log,
)
from activeslam.viz import save_figure
from activeslam.viz.training import fig4_training_curves, learning_curves


# ---------------------------------------------------------------------------- workdirs
def check_workdir(config: ExperimentConfig, workdir: str, resume: bool) -> None:
    """Raise :class:`ConfigError` if ``workdir`` cannot take this run (before writing anything)."""
    if resume:
        path = os.path.join(workdir, "config.json")
        if not os.path.exists(path) or not has_checkpoint(workdir):
            raise ConfigError(f"--resume: {workdir} holds no checkpointed run to resume")
        with open(path) as f:
            stored = json.load(f)
        mine = config.resolved().to_json()
        diff = [k for k in mine if stored.get(k) != mine[k]]
        if diff:
            k = diff[0]
            flag = "--set" if k == "overrides" else f"--{k.replace('_', '-')}"
            raise ConfigError(f"--resume: {flag}={mine[k]!r} differs from the run in {workdir} ({stored.get(k)!r})")
    elif os.path.exists(os.path.join(workdir, "config.json")):
        raise ConfigError(f"--workdir {workdir} already holds a run; pass --resume to continue it or choose another")


def restore_experiment(workdir: str) -> tuple[Trainer, Any, list[tuple[str, int]]]:
    """The trainer and the newest readable checkpointed runs of a workdir (to train on from them)."""
    config = load_config(workdir)
    trainer, _, hypers, labels = build(config)
    runs, _ = restore_runs(checkpoint_manager(workdir), trainer.abstract_runs(len(labels), hypers))
    return trainer, runs, labels


# ---------------------------------------------------------------------------- running
# Env steps of a run between two progress reports from inside a chunk: about 0.1-1 s of the paper
# preset's training and one step of the scaled preset's (see docs/BENCHMARKS.md for the cost).
PROGRESS_ENV_STEPS = 256


def run_experiment(
    config: ExperimentConfig,
    workdir: str,
    *,
    resume: bool = False,
    progress: bool = True,
    stop_after_chunks: int | None = None,
    print_fn: Callable[[str], None] = print,
) -> dict:
    """Train, log, checkpoint and evaluate; returns the summary (also written to the workdir)
    plus ``"state"``, the final :class:`~activeslam.agents.trainer.RunState` of every run.

    ``stop_after_chunks`` ends the call after that many chunks of this call (a stand-in for
    a killed run, for tests); ``resume`` continues from the latest checkpoint, and ends with
    exactly the state an uninterrupted run would have. The run holds ``workdir``'s lock
    (:func:`~activeslam.runs.lock.workdir_lock`): a second writer gets
    :class:`~activeslam.runs.lock.WorkdirBusy` before anything is written.
    """
    config.validate()
    with workdir_lock(workdir):
        return _run_locked(config, workdir, resume, progress, stop_after_chunks, print_fn)


def _run_locked(config, workdir, resume, progress, stop_after_chunks, print_fn) -> dict:
    cfg = config.resolved()
    check_workdir(config, workdir, resume)
    trainer, keys, hypers, labels = build(cfg)
    os.makedirs(workdir, exist_ok=True)
    episodes_csv = os.path.join(workdir, "episodes.csv")
    chunks_csv = os.path.join(workdir, "chunks.csv")
    manager = checkpoint_manager(workdir)
    t_start = time.time()
    if resume:
        runs, meta = restore_runs(manager, trainer.abstract_runs(len(labels), hypers), set_aside=True, warn=print_fn)
        for path, fields in [(episodes_csv, EPISODE_FIELDS), (chunks_csv, CHUNK_FIELDS)]:
            truncate_csv(path, fields, meta["chunk"])
        truncate_step_logs(workdir, meta["chunk"])
        print_fn(f"resumed {workdir} at chunk {meta['chunk']} (episodes {np.asarray(runs.episodes).tolist()})")
    else:
        # The --init-from source first: an unreadable one leaves no config.json behind.
        sources = restore_experiment(cfg.init_from)[1].agent if cfg.init_from else None
        if sources is not None and cfg.etas:  # every η's run of a seed starts from that seed's source run
            sources = jax.tree.map(lambda x: x[np.asarray(cfg.run_source())], sources)
        atomic_write(os.path.join(workdir, "config.json"), json.dumps(cfg.to_json(), indent=2) + "\n")
        for path, fields in [(episodes_csv, EPISODE_FIELDS), (chunks_csv, CHUNK_FIELDS)]:
            truncate_csv(path, fields, -1)
        runs, pre = trainer.init(keys, hypers, sources)
        meta = {"chunk": 0, "step": 0, "wall_s": 0.0, "pretrain": {k: np.asarray(v).tolist() for k, v in pre.items()}}
        if pre:
            agree = np.asarray(pre["pretrain_agreement"])
            print_fn(f"heuristic initialisation: greedy action = heuristic's on {100 * agree.mean():.1f} % of its states")
    tb = tensorboard_writer(os.path.join(workdir, "tb"), resume_step=meta["step"] if resume else None)
    chunk, step, wall_before = meta["chunk"], meta["step"], meta["wall_s"]
    # The progress bar counts what ends the runs: episodes, or env steps (--env-steps).
    target = cfg.env_steps or cfg.episodes
    count = (lambda r: np.asarray(r.env_steps)) if cfg.env_steps else (lambda r: np.asarray(r.episodes))
    eval_key = jax.random.key(cfg.seed + 1_000_003)
    last_saved = np.asarray(runs.episodes).min() // cfg.checkpoint_every
    bar, phase = None, ["evaluating"]  # the phase a greedy evaluation's progress names
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=target * len(labels), initial=int(np.minimum(count(runs), target).sum()),
                   unit="step" if cfg.env_steps else "ep", unit_scale=bool(cfg.env_steps), desc=f"{cfg.agent} {os.path.basename(str(cfg.map))}", dynamic_ncols=True)
        # Inside a chunk, every run reports its episodes every PROGRESS_ENV_STEPS of its env steps.
        trainer.progress_every = max(1, -(-PROGRESS_ENV_STEPS // cfg.num_envs))
        limit, last_row = trainer.config.eval_steps, [""]

        def on_progress(t, eps):  # the step too: the bar moves while no episode ends
            bar.update(int(np.minimum(eps, target).sum()) - bar.n)
            bar.set_postfix_str(f"{last_row[0]}chunk {chunk + 1}, step {t} of {cfg.chunk_steps}")

        trainer.on_progress = on_progress
        trainer.on_eval_progress = lambda t: bar.set_postfix_str(f"{last_row[0]}{phase[0]}: decision {t} of {limit}")
    chunks_this_call = 0
    try:
        while not trainer.done(runs):
            t0 = time.time()
            env_steps_before = np.asarray(runs.env_steps)
            runs, logs = trainer.run_chunk(runs)
            jax.block_until_ready(runs)
            dt_train = time.time() - t0
            episodes = episodes_from_logs(logs, env_steps_before, cfg.num_envs, step)
            chunk += 1
            step += cfg.chunk_steps
            row = _chunk_row(chunk, step, logs, runs, episodes, env_steps_before, dt_train)
            if cfg.eval_every and chunk % cfg.eval_every == 0:
                ev = trainer.evaluate(runs, jax.random.fold_in(eval_key, chunk), episodes=1)
                row["eval_success_rate"] = float(ev["success"].mean())
                row["eval_return"] = float(ev["return"].mean())
            row["wall_s"] = wall_before + time.time() - t_start
            append_csv(episodes_csv, EPISODE_FIELDS, _episode_rows(chunk, episodes, runs, labels, target))
            if logs.info:
                write_step_log(workdir, chunk, logs)
            append_csv(chunks_csv, CHUNK_FIELDS, [row])
            tensorboard_scalars(tb, row, episodes)
            if bar is not None:
                bar.update(int(np.minimum(count(runs), target).sum()) - bar.n)
                last_row[0] = _postfix(row) + "; "
                bar.set_postfix_str(_postfix(row), refresh=True)
            done = trainer.done(runs)
            now_saved = np.asarray(runs.episodes).min() // cfg.checkpoint_every
            if done or now_saved > last_saved:
                meta = dict(meta, chunk=chunk, step=step, wall_s=row["wall_s"])
                save_runs(manager, chunk, runs, meta)
                tb.flush()
                last_saved = now_saved
            chunks_this_call += 1
            if stop_after_chunks is not None and chunks_this_call >= stop_after_chunks and not done:
                return {"stopped_at_chunk": chunk, "state": runs}
        phase[0] = "final evaluation"
        summary = _final_summary(trainer, runs, labels, cfg, eval_key, wall_before + time.time() - t_start)
    finally:
        if bar is not None:
            bar.close()
        tb.close()
    atomic_write(os.path.join(workdir, "summary.json"), json.dumps(summary, indent=2) + "\n")
    table = format_summary(summary)
    atomic_write(os.path.join(workdir, "summary.md"), table + "\n")
    write_curves(workdir, cfg, summary)
    print_fn(table)
    return dict(summary, state=runs)


def _chunk_row(chunk, step, logs, runs, episodes, env_steps_before, dt) -> dict:
    returns = np.concatenate([e["return"] for e in episodes])
    collisions = np.concatenate([e["terminated"] for e in episodes])
    updated = np.asarray(logs.updated)
    n_upd = int(updated.sum())
    steps_done = int((np.asarray(runs.env_steps) - env_steps_before).sum())
    return {
        "chunk": chunk,
        "step": step,
        "episodes": int(np.asarray(runs.episodes).sum()),
        "mean_return": float(returns.mean()) if returns.size else "",
        "collision_rate": float(collisions.mean()) if collisions.size else "",
        "eval_success_rate": "",
        "eval_return": "",
        "env_steps": int(np.asarray(runs.env_steps).sum()),
        "env_steps_per_s": steps_done / dt,
        "updates": n_upd,
        "loss": float((np.asarray(logs.loss) * updated).sum() / n_upd) if n_upd else "",
        "q": float((np.asarray(logs.q) * updated).sum() / n_upd) if n_upd else "",
        "epsilon": float(np.asarray(logs.epsilon)[:, -1].mean()),
    }


def _episode_rows(chunk, episodes, runs, labels, target) -> list[dict]:
    rows = []
    done_after = np.asarray(runs.episodes)
    for r, e in enumerate(episodes):
        n = len(e["return"])
        first = int(done_after[r]) - n
        for i in range(n):
            rows.append({
                "chunk": chunk, "run": r, "agent": labels[r][0], "seed": labels[r][1], "episode": first + i + 1,
                "step": int(e["step"][i]), "env_steps": int(e["env_steps"][i]), "return": float(e["return"][i]),
                "learn_return": float(e["learn_return"][i]), "length": int(e["length"][i]),
                "collision": int(e["terminated"][i]), "epsilon": float(e["epsilon"][i]),
            })
    return rows


def _postfix(row: dict) -> str:
    parts = [f"ret {row['mean_return']:.1f}" if row["mean_return"] != "" else "ret -"]
    if row["eval_success_rate"] != "":
        parts.append(f"success {100 * row['eval_success_rate']:.0f}%")
    parts.append(f"{row['env_steps_per_s']:,.0f} env-steps/s")
    return ", ".join(parts)


HEURISTIC_LABEL = "heuristic (no learning)"


def write_curves(workdir: str, cfg: ExperimentConfig, summary: dict) -> str:
    """``curves.png`` in the workdir: every training episode's return (R_F) per agent, mean over
    seeds, its moving average and the heuristic's greedy return (the paper's Fig. 4 layout); and,
    with greedy evaluations during training, ``learning.png`` (:func:`learning_curves`)."""
    window = max(1, min(25, cfg.episodes // 10))
    labels = list(dict.fromkeys(r["agent"] for r in summary["runs"]))
    title = f"Training in {os.path.basename(str(cfg.map))}: {', '.join(labels)} (moving average over {window} episodes)"
    base = summary.get("baseline")
    reference = (f"{base['agent']}, greedy", base["return"]) if base else None
    fig = fig4_training_curves({cfg.agent: workdir}, window=window, title=title, baseline=reference)
    path = save_figure(fig, os.path.join(workdir, "curves.png"), dpi=120)
    if cfg.eval_every:  # greedy success and return against env steps and wall-clock time
        fig = learning_curves({cfg.agent: workdir}, baseline=reference,
                              title=f"Learning in {os.path.basename(str(cfg.map))}: {cfg.agent}, {len(summary['runs'])} "
                              "runs (one greedy episode per run and chunk)")
        save_figure(fig, os.path.join(workdir, "learning.png"), dpi=120)
    return path


def _final_summary(trainer, runs, labels, cfg, eval_key, wall_s) -> dict:
    ev = trainer.evaluate(runs, jax.random.fold_in(eval_key, 0))
    updates = np.asarray(runs.agent.updates)
    per_run = []
    for r, (agent, seed) in enumerate(labels):
        per_run.append({
            "agent": agent, "seed": seed,
            "success_rate": float(ev["success"][r].mean()), "return": float(ev["return"][r].mean()),
            "steps": float(ev["length"][r].mean()), "collision_rate": float(ev["collision"][r].mean()),
            "train_episodes": int(np.asarray(runs.episodes)[r]), "env_steps": int(np.asarray(runs.env_steps)[r]),
            "updates": int(updates[r]),
        })
    # The reactive heuristic on the same greedy episodes (resets, sensor noise) as every run.
    base = trainer.evaluate_policy(reactive_action, len(labels), jax.random.fold_in(eval_key, 0))
    baseline = {"agent": HEURISTIC_LABEL, "success_rate": float(base["success"].mean()),
                "return": float(base["return"].mean()), "steps": float(base["length"].mean()),
                "collision_rate": float(base["collision"].mean())}
    return {"map": cfg.map, "episodes": cfg.episodes, "env_steps": cfg.env_steps, "eval_episodes": cfg.eval_episodes,
            "wall_s": wall_s,
            "runs": per_run, "baseline": baseline}


def update_warnings(summary: dict) -> list[str]:
    """One line per run that made no gradient update: its numbers are its initialisation's."""
    return [f"warning: {r['agent']} seed {r['seed']} made 0 gradient updates ({r['env_steps']} env steps): its "
            "greedy numbers are those of its initialisation (the heuristic's, with --init heuristic), not learning's; "
            "train longer (see --episodes) or on more envs" for r in summary["runs"] if r.get("updates") == 0]


def format_summary(summary: dict) -> str:
    """A Markdown table: one row per run, then mean (std) per agent over its seeds (Table 3 style)."""
    head = "| agent | seed | SR % | steps | R (extrinsic) | collisions % | train episodes | env steps | updates |"
    length = (f"{summary['env_steps']:,} training env steps" if summary.get("env_steps")
              else f"{summary['episodes']} training episodes")
    lines = [f"Greedy evaluation in {summary['map']}: {summary['eval_episodes']} episodes per run "
             f"after {length} ({summary['wall_s']:.0f} s)", "", head,
             "|" + "---|" * 9]
    for r in summary["runs"]:
        lines.append(f"| {r['agent']} | {r['seed']} | {100 * r['success_rate']:.0f} | {r['steps']:.0f} | "
                     f"{r['return']:.1f} | {100 * r['collision_rate']:.0f} | {r['train_episodes']} | {r['env_steps']} | "
                     f"{r.get('updates', '')} |")
    for agent in dict.fromkeys(r["agent"] for r in summary["runs"]):
        rs = [r for r in summary["runs"] if r["agent"] == agent]
        m = lambda k, s=1.0: (np.mean([s * r[k] for r in rs]), np.std([s * r[k] for r in rs]))  # noqa: E731
        sr, st, ret, col = m("success_rate", 100), m("steps"), m("return"), m("collision_rate", 100)
        solved = sum(r["success_rate"] == 1.0 for r in rs)
        lines.append(f"| **{agent}** | mean ({len(rs)}) | {sr[0]:.1f} ({sr[1]:.1f}) | {st[0]:.0f} ({st[1]:.0f}) | "
                     f"{ret[0]:.1f} ({ret[1]:.1f}) | {col[0]:.0f} | | | |")
        lines.append(f"| | 100 % success | {solved} of {len(rs)} seeds | | | | | | |")
    b = summary.get("baseline")
    if b is not None:
        lines.append(f"| {b['agent']} | same episodes | {100 * b['success_rate']:.1f} | {b['steps']:.0f} | "
                     f"{b['return']:.1f} | {100 * b['collision_rate']:.0f} | – | – | – |")
    lines += update_warnings(summary)
    return "\n".join(lines)
