"""A training experiment on the lidar world: configs, workdir, logs, checkpoints, resume.

:func:`run_experiment` is what ``python -m experiments.train`` calls. It builds the fused
:class:`~activeslam.agents.trainer.Trainer` from an :class:`ExperimentConfig`, runs it in
chunks and, in the workdir, writes:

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
  (:func:`load_step_logs` reads them back per episode).

Training uses the world without coverage tracking (10× cheaper per step); the greedy
evaluations, which measure success (coverage > 95 %), run with it.

Example::

    cfg = ExperimentConfig(agent="d3qn", map="env1", episodes=500, seeds=5)
    summary = run_experiment(cfg, "runs/d3qn")
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from activeslam.agents.dqn import AGENTS as DEEP_AGENTS
from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.heuristic import reactive_action
from activeslam.agents.qlearning import QLearning, QLearningConfig
from activeslam.agents.tensorboard import EventWriter
from activeslam.agents.trainer import Trainer, TrainConfig, episodes_from_logs

AGENT_NAMES = ("qlearning",) + DEEP_AGENTS
REWARDS = ("extrinsic", "aug")
CRITERIA = ("d", "a", "t", "e", "entropy")
PRESETS = ("paper", "scaled")
INITS = ("heuristic", "random")
LOSSES = ("mse", "huber")

# Preset values that differ from the paper's (the paper preset is every class's defaults).
SCALED = dict(num_envs=1024, updates_per_step=4, buffer_size=200_000, batch_size=256, learning_starts=10_000,
              target_update_period=2_500, chunk_steps=200)

STEP_INFO = ("d_opt", "entropy")  # recorded at every training step when the SLAM runs

EPISODE_FIELDS = ["chunk", "run", "agent", "seed", "episode", "step", "env_steps", "return", "learn_return", "length",
                  "collision", "epsilon"]
CHUNK_FIELDS = ["chunk", "step", "wall_s", "episodes", "mean_return", "collision_rate", "eval_success_rate",
                "eval_return", "env_steps", "env_steps_per_s", "updates", "loss", "q", "epsilon"]


class ConfigError(ValueError):
    """An invalid flag, value or combination (its message is one line, for the CLI)."""


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Everything that defines a training experiment (the CLI's flags, resolved).

    ``agent`` may list several deep agents of the same shapes (``"dqn,ddqn"``), trained side
    by side in one vmapped program; runs are ordered agent-major, then seed.
    ``None`` fields take the preset's value (:meth:`resolved`).
    """

    agent: str = "d3qn"
    reward: str = "extrinsic"
    criterion: str | None = None
    map: str = "env1"
    episodes: int = 100
    seeds: int = 2
    seed: int = 0
    preset: str = "paper"
    num_envs: int | None = None
    updates_per_step: int | None = None
    init: str | None = None
    loss: str = "mse"
    chunk_steps: int | None = None
    eval_episodes: int = 10
    eval_every: int = 1
    checkpoint_every: int = 50
    eta: float | None = None
    init_from: str | None = None
    log_uncertainty: bool = False

    @property
    def uses_slam(self) -> bool:
        """Whether training runs the particle filter (R_aug needs it; --log-uncertainty asks for it)."""
        return self.reward == "aug" or self.log_uncertainty

    @property
    def agents(self) -> tuple[str, ...]:
        return tuple(a.strip() for a in self.agent.split(","))

    def validate(self) -> "ExperimentConfig":
        """Raise :class:`ConfigError` (one line) on any invalid value or combination."""
        for a in self.agents:
            if a not in AGENT_NAMES:
                raise ConfigError(f"--agent: unknown agent {a!r}; choose from {', '.join(AGENT_NAMES)}")
        if len(set(self.agents)) != len(self.agents):
            raise ConfigError(f"--agent: {self.agent!r} lists an agent twice")
        if len(self.agents) > 1:
            shapes = {dqn_config(a).shape_key() for a in self.agents if a in DEEP_AGENTS}
            if "qlearning" in self.agents or len(shapes) > 1:
                raise ConfigError(
                    f"--agent: {self.agent} cannot share one program (different shapes); "
                    "only agents of the same network and replay can (dqn,ddqn)"
                )
        if self.reward not in REWARDS:
            raise ConfigError(f"--reward: unknown reward {self.reward!r}; choose from {', '.join(REWARDS)}")
        if self.criterion is not None and self.criterion not in CRITERIA:
            raise ConfigError(f"--criterion: unknown criterion {self.criterion!r}; choose from {', '.join(CRITERIA)}")
        if self.criterion is not None and self.reward != "aug":
            raise ConfigError("--criterion only applies to --reward aug (the extrinsic reward has no uncertainty term)")
        if self.eta is not None and self.reward != "aug":
            raise ConfigError("--eta only applies to --reward aug (the scale of its uncertainty term)")
        if self.eta is not None and not self.eta > 0:
            raise ConfigError(f"--eta must be > 0, got {self.eta}")
        if self.init_from is not None:
            self._validate_init_from()
        if self.preset not in PRESETS:
            raise ConfigError(f"--preset: unknown preset {self.preset!r}; choose from {', '.join(PRESETS)}")
        if self.init is not None and self.init not in INITS:
            raise ConfigError(f"--init: unknown initialisation {self.init!r}; choose from {', '.join(INITS)}")
        if self.init is not None and "qlearning" in self.agents:
            raise ConfigError("--init applies to the deep agents (dqn, ddqn, d3qn), not to tabular qlearning")
        if self.loss not in LOSSES:
            raise ConfigError(f"--loss: unknown loss {self.loss!r}; choose from {', '.join(LOSSES)}")
        if self.loss != "mse" and "qlearning" in self.agents:
            raise ConfigError("--loss applies to the deep agents, not to tabular qlearning")
        if self.preset == "paper" and self.num_envs not in (None, 1):
            raise ConfigError("--num-envs needs --preset scaled (the paper preset runs one env per learner)")
        if self.updates_per_step is not None and "qlearning" in self.agents:
            raise ConfigError("--updates-per-step applies to the deep agents, not to tabular qlearning")
        for name, low in [("episodes", 1), ("seeds", 1), ("seed", 0), ("num_envs", 1), ("updates_per_step", 1),
                          ("chunk_steps", 1), ("eval_episodes", 1), ("eval_every", 0), ("checkpoint_every", 1)]:
            value = getattr(self, name)
            if value is not None and value < low:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= {low}, got {value}")
        try:
            from activeslam.world.io import load_map

            load_map(self.map)
        except Exception as err:  # noqa: BLE001 - any failure to load is a bad --map
            message = " ".join(str(err).split())
            raise ConfigError(f"--map {self.map!r}: {message}") from None
        return self

    def _validate_init_from(self) -> None:
        src = self.init_from
        if not os.path.exists(os.path.join(src, "config.json")) or not has_checkpoint(src):
            raise ConfigError(f"--init-from {src!r}: no checkpointed training run there")
        if self.init is not None:
            raise ConfigError("--init and --init-from exclude each other (--init-from starts from a trained run)")
        source = load_config(src)
        if source.agents != self.agents:
            raise ConfigError(f"--init-from {src!r} holds {source.agent}, not {self.agent}")
        if source.seeds != self.seeds:
            raise ConfigError(f"--init-from {src!r} holds {source.seeds} seeds; pass --seeds {source.seeds}")

    def resolved(self) -> "ExperimentConfig":
        """The config with the preset's values in its ``None`` fields."""
        scaled = self.preset == "scaled"
        deep = "qlearning" not in self.agents
        return dataclasses.replace(
            self,
            num_envs=self.num_envs or (SCALED["num_envs"] if scaled else 1),
            updates_per_step=self.updates_per_step or (SCALED["updates_per_step"] if scaled and deep else 1),
            init=self.init or ("heuristic" if deep and self.init_from is None else None),
            criterion=self.criterion or (None if self.reward != "aug" else "entropy" if not deep else "d"),
            eta=self.eta or (None if self.reward != "aug" else 1.0 if not deep else 0.01),
            chunk_steps=self.chunk_steps or (SCALED["chunk_steps"] if scaled else 10_000),
        )

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------- building
def build(config: ExperimentConfig) -> tuple[Trainer, jax.Array, list | None, list[tuple[str, int]]]:
    """The trainer, the runs' keys and hyper-parameters, and each run's ``(agent, seed)``."""
    from activeslam.world.env import ActiveSLAMEnv, EnvConfig

    cfg = config.resolved()
    if cfg.reward == "aug":  # R_aug (Eq. 12) is the SLAM env's own reward; R_F is logged beside it
        env = ActiveSLAMEnv(EnvConfig(coverage=False, slam=True, reward="aug", criterion=cfg.criterion))
        params = env.make_params(cfg.map, eta=cfg.eta)
    elif cfg.log_uncertainty:  # R_F, with the filter run alongside to record its uncertainty
        env = ActiveSLAMEnv(EnvConfig(coverage=False, slam=True))
        params = env.make_params(cfg.map)
    else:
        env = ActiveSLAMEnv(EnvConfig(coverage=False))
        params = env.make_params(cfg.map)
    eval_env = ActiveSLAMEnv(EnvConfig(coverage=True))
    eval_params = eval_env.make_params(cfg.map)
    scaled = cfg.preset == "scaled"
    train_cfg = TrainConfig(
        episodes=cfg.episodes,
        num_envs=cfg.num_envs,
        chunk_steps=cfg.chunk_steps,
        exploration_episodes=max(1.0, cfg.episodes / 10) if scaled else 50,
        # Training on from a trained run: its exploration is over, ε stays at its final value.
        epsilon_start=TrainConfig.epsilon_end if cfg.init_from else TrainConfig.epsilon_start,
        eval_episodes=cfg.eval_episodes,
        eval_steps=int(params.max_steps),
        log_info=STEP_INFO if cfg.uses_slam else (),
    )
    labels = [(a, cfg.seed + s) for a in cfg.agents for s in range(cfg.seeds)]
    keys = jnp.stack([jax.random.key(seed) for _, seed in labels])
    init_policy = None
    if cfg.agents == ("qlearning",):
        agent = QLearning(QLearningConfig(), env.num_actions, env.config.n_beams)
        hypers = None
    else:
        # Training on (--init-from) keeps the source's initialisation setting, so its loss (the
        # margin term on the heuristic's demonstrations) goes on; nothing is pre-trained again.
        source_init = load_config(cfg.init_from).resolved().init if cfg.init_from else None
        overrides = dict(init=cfg.init or source_init or "random", loss=cfg.loss, updates_per_step=cfg.updates_per_step)
        if scaled:
            overrides.update({k: SCALED[k] for k in ("buffer_size", "batch_size", "learning_starts", "target_update_period")})
        configs = {a: dqn_config(a, **overrides) for a in cfg.agents}
        agent = DQN(configs[cfg.agents[0]], env.num_actions, input_scale=1.0 / float(params.lidar_max_range),
                    name=cfg.agent)
        hypers = [agent.hyper(configs[a]) for a, _ in labels]
        if cfg.init == "heuristic" and not cfg.init_from:
            init_policy = reactive_action
    trainer = Trainer(env, params, agent, train_cfg, eval_env=eval_env, eval_params=eval_params, init_policy=init_policy)
    return trainer, keys, hypers, labels


# ---------------------------------------------------------------------------- files
def _atomic_write(path: str, text: str):
    tmp = f"{path}.tmp.{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _truncate_csv(path: str, fields: list[str], last_chunk: int):
    """Keep the header and the rows of chunks <= last_chunk (a resumed run redoes the rest)."""
    rows = []
    if os.path.exists(path):
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r["chunk"]) <= last_chunk]
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(path + ".tmp", path)


def _write_step_log(workdir: str, chunk: int, logs: Any):
    """The chunk's per-step info values [R, T, E] with the done [R, T, E] and active [R, T] masks."""
    os.makedirs(os.path.join(workdir, "steps"), exist_ok=True)
    path = os.path.join(workdir, "steps", f"chunk_{chunk:06d}.npz")
    arrays = {k: np.asarray(v) for k, v in logs.info.items()}
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, done=np.asarray(logs.done), active=np.asarray(logs.active), **arrays)
    os.replace(tmp, path)


def _truncate_step_logs(workdir: str, last_chunk: int):
    folder = os.path.join(workdir, "steps")
    if os.path.isdir(folder):
        for name in os.listdir(folder):
            if not name.startswith("chunk_") or int(name[6:12]) > last_chunk:
                os.remove(os.path.join(folder, name))


def load_step_logs(workdir: str, key: str = "entropy") -> list[list[np.ndarray]]:
    """Per run, per training episode (in order), the values of ``info[key]`` at its steps.

    Reads ``steps/chunk_*.npz`` (written when the SLAM runs in training). Environments of a
    run are taken one after the other; an episode still running at the end is dropped.
    """
    folder = os.path.join(workdir, "steps")
    names = sorted(n for n in os.listdir(folder) if n.startswith("chunk_") and n.endswith(".npz"))
    if not names:
        raise FileNotFoundError(f"{folder} holds no step logs")
    chunks = [np.load(os.path.join(folder, n)) for n in names]
    values = np.concatenate([c[key] for c in chunks], 1)  # [R, T, E]
    done = np.concatenate([c["done"] for c in chunks], 1)
    active = np.concatenate([c["active"] for c in chunks], 1)
    out = []
    for r in range(values.shape[0]):
        episodes = []
        for e in range(values.shape[2]):
            steps = np.nonzero(active[r])[0]
            ends = np.nonzero(done[r, steps, e])[0]
            start = 0
            for end in ends:
                episodes.append(values[r, steps[start : end + 1], e])
                start = end + 1
        out.append(episodes)
    return out


def _append_csv(path: str, fields: list[str], rows: list[dict]):
    with open(path, "a", newline="") as f:
        csv.DictWriter(f, fields).writerows(rows)


def _checkpoint_manager(workdir: str):
    import orbax.checkpoint as ocp

    options = ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(os.path.join(workdir, "checkpoints")), options=options)


def _save(manager, chunk: int, runs: Any, meta: dict):
    import orbax.checkpoint as ocp

    manager.save(chunk, args=ocp.args.Composite(state=ocp.args.StandardSave(runs), meta=ocp.args.JsonSave(meta)))
    manager.wait_until_finished()


def _restore(manager, trainer: Trainer, n_runs: int, hypers: list | None) -> tuple[Any, dict]:
    import orbax.checkpoint as ocp

    step = manager.latest_step()
    abstract = trainer.abstract_runs(n_runs, hypers)
    restored = manager.restore(
        step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
    )
    return restored["state"], restored["meta"]


def has_checkpoint(workdir: str) -> bool:
    path = os.path.join(workdir, "checkpoints")
    return os.path.isdir(path) and any(d.isdigit() for d in os.listdir(path))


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
            raise ConfigError(f"--resume: --{k.replace('_', '-')}={mine[k]!r} differs from the run in {workdir} ({stored.get(k)!r})")
    elif os.path.exists(os.path.join(workdir, "config.json")):
        raise ConfigError(f"--workdir {workdir} already holds a run; pass --resume to continue it or choose another")


def load_config(workdir: str) -> ExperimentConfig:
    with open(os.path.join(workdir, "config.json")) as f:
        return ExperimentConfig(**json.load(f))


def restore_experiment(workdir: str) -> tuple[Trainer, Any, list[tuple[str, int]]]:
    """The trainer and the latest checkpointed runs of a workdir (e.g. to evaluate a policy)."""
    config = load_config(workdir)
    trainer, _, hypers, labels = build(config)
    runs, _ = _restore(_checkpoint_manager(workdir), trainer, len(labels), hypers)
    return trainer, runs, labels


# ---------------------------------------------------------------------------- running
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
    exactly the state an uninterrupted run would have.
    """
    config.validate()
    cfg = config.resolved()
    check_workdir(config, workdir, resume)
    trainer, keys, hypers, labels = build(cfg)
    os.makedirs(workdir, exist_ok=True)
    episodes_csv = os.path.join(workdir, "episodes.csv")
    chunks_csv = os.path.join(workdir, "chunks.csv")
    manager = _checkpoint_manager(workdir)
    t_start = time.time()
    if resume:
        runs, meta = _restore(manager, trainer, len(labels), hypers)
        for path, fields in [(episodes_csv, EPISODE_FIELDS), (chunks_csv, CHUNK_FIELDS)]:
            _truncate_csv(path, fields, meta["chunk"])
        _truncate_step_logs(workdir, meta["chunk"])
        print_fn(f"resumed {workdir} at chunk {meta['chunk']} (episodes {np.asarray(runs.episodes).tolist()})")
    else:
        _atomic_write(os.path.join(workdir, "config.json"), json.dumps(cfg.to_json(), indent=2) + "\n")
        for path, fields in [(episodes_csv, EPISODE_FIELDS), (chunks_csv, CHUNK_FIELDS)]:
            _truncate_csv(path, fields, -1)
        sources = restore_experiment(cfg.init_from)[1].agent if cfg.init_from else None
        runs, pre = trainer.init(keys, hypers, sources)
        meta = {"chunk": 0, "step": 0, "wall_s": 0.0, "pretrain": {k: np.asarray(v).tolist() for k, v in pre.items()}}
        if pre:
            agree = np.asarray(pre["pretrain_agreement"])
            print_fn(f"heuristic initialisation: greedy action = heuristic's on {100 * agree.mean():.1f} % of its states")
    tb = EventWriter(os.path.join(workdir, "tb"), resume_step=meta["step"] if resume else None)
    chunk, step, wall_before = meta["chunk"], meta["step"], meta["wall_s"]
    target = cfg.episodes
    eval_key = jax.random.key(cfg.seed + 1_000_003)
    last_saved = np.asarray(runs.episodes).min() // cfg.checkpoint_every
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=target * len(labels), initial=int(np.minimum(np.asarray(runs.episodes), target).sum()),
                   unit="ep", desc=f"{cfg.agent} {os.path.basename(str(cfg.map))}", dynamic_ncols=True)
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
            _append_csv(episodes_csv, EPISODE_FIELDS, _episode_rows(chunk, episodes, runs, labels, target))
            if logs.info:
                _write_step_log(workdir, chunk, logs)
            _append_csv(chunks_csv, CHUNK_FIELDS, [row])
            _tensorboard(tb, row, episodes)
            if bar is not None:
                bar.update(int(np.minimum(np.asarray(runs.episodes), target).sum()) - bar.n)
                bar.set_postfix_str(_postfix(row), refresh=True)
            done = trainer.done(runs)
            now_saved = np.asarray(runs.episodes).min() // cfg.checkpoint_every
            if done or now_saved > last_saved:
                meta = dict(meta, chunk=chunk, step=step, wall_s=row["wall_s"])
                _save(manager, chunk, runs, meta)
                tb.flush()
                last_saved = now_saved
            chunks_this_call += 1
            if stop_after_chunks is not None and chunks_this_call >= stop_after_chunks and not done:
                return {"stopped_at_chunk": chunk, "state": runs}
    finally:
        if bar is not None:
            bar.close()
        tb.close()
    summary = _final_summary(trainer, runs, labels, cfg, eval_key, wall_before + time.time() - t_start)
    _atomic_write(os.path.join(workdir, "summary.json"), json.dumps(summary, indent=2) + "\n")
    table = format_summary(summary)
    _atomic_write(os.path.join(workdir, "summary.md"), table + "\n")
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


def _tensorboard(tb: EventWriter, row: dict, episodes: list[dict]):
    scalars = {
        f"train/{k}": row[k]
        for k in ("mean_return", "collision_rate", "env_steps_per_s", "loss", "q", "epsilon", "episodes")
        if row[k] != ""
    }
    scalars.update({f"eval/{k}": row[k] for k in ("eval_success_rate", "eval_return") if row[k] != ""})
    tb.scalars(scalars, row["step"])
    for r, e in enumerate(episodes):
        for ret, s in zip(e["return"], e["step"]):
            tb.scalar(f"run{r}/return", float(ret), int(s))


def _postfix(row: dict) -> str:
    parts = [f"ret {row['mean_return']:.1f}" if row["mean_return"] != "" else "ret -"]
    if row["eval_success_rate"] != "":
        parts.append(f"success {100 * row['eval_success_rate']:.0f}%")
    parts.append(f"{row['env_steps_per_s']:,.0f} env-steps/s")
    return ", ".join(parts)


def _final_summary(trainer, runs, labels, cfg, eval_key, wall_s) -> dict:
    ev = trainer.evaluate(runs, jax.random.fold_in(eval_key, 0))
    per_run = []
    for r, (agent, seed) in enumerate(labels):
        per_run.append({
            "agent": agent, "seed": seed,
            "success_rate": float(ev["success"][r].mean()), "return": float(ev["return"][r].mean()),
            "steps": float(ev["length"][r].mean()), "collision_rate": float(ev["collision"][r].mean()),
            "train_episodes": int(np.asarray(runs.episodes)[r]), "env_steps": int(np.asarray(runs.env_steps)[r]),
        })
    return {"map": cfg.map, "episodes": cfg.episodes, "eval_episodes": cfg.eval_episodes, "wall_s": wall_s,
            "runs": per_run}


def format_summary(summary: dict) -> str:
    """A Markdown table: one row per run, then mean (std) per agent over its seeds (Table 3 style)."""
    head = "| agent | seed | SR % | steps | R (extrinsic) | collisions % | train episodes | env steps |"
    lines = [f"Greedy evaluation in {summary['map']}: {summary['eval_episodes']} episodes per run "
             f"after {summary['episodes']} training episodes ({summary['wall_s']:.0f} s)", "", head,
             "|" + "---|" * 8]
    for r in summary["runs"]:
        lines.append(f"| {r['agent']} | {r['seed']} | {100 * r['success_rate']:.0f} | {r['steps']:.0f} | "
                     f"{r['return']:.1f} | {100 * r['collision_rate']:.0f} | {r['train_episodes']} | {r['env_steps']} |")
    for agent in dict.fromkeys(r["agent"] for r in summary["runs"]):
        rs = [r for r in summary["runs"] if r["agent"] == agent]
        m = lambda k, s=1.0: (np.mean([s * r[k] for r in rs]), np.std([s * r[k] for r in rs]))  # noqa: E731
        sr, st, ret, col = m("success_rate", 100), m("steps"), m("return"), m("collision_rate", 100)
        solved = sum(r["success_rate"] == 1.0 for r in rs)
        lines.append(f"| **{agent}** | mean ({len(rs)}) | {sr[0]:.1f} ({sr[1]:.1f}) | {st[0]:.0f} ({st[1]:.0f}) | "
                     f"{ret[0]:.1f} ({ret[1]:.1f}) | {col[0]:.0f} | | |")
        lines.append(f"| | 100 % success | {solved} of {len(rs)} seeds | | | | | |")
    return "\n".join(lines)
