"""The fused trainer: a whole training run as jitted ``lax.scan`` chunks, vmapped over runs.

A *run* is one learner (a seed, or a variant of the same shapes) with its ``num_envs``
environments. Every piece of a run's state is in one :class:`RunState` pytree, so a chunk
is a pure function ``RunState[R] -> (RunState[R], StepLog[R, T])`` compiled once and
called by a host loop (progress, evaluation, checkpoints: see :mod:`experiment`).
Runs are independent and each stops learning once it has completed ``episodes``
episodes (later steps of its chunk are no-ops), so a run's numbers depend on its seed
only: not on the other runs vmapped beside it, nor on the chunk length, nor on devices.

The batch of runs is sharded over the available devices (``jax.sharding``): along the run
axis when the device count divides it (no communication at all), else along the
environment axis when it divides that, else replicated. The devices may belong to several
processes (multi-controller JAX, :mod:`activeslam.agents.distributed`): each process then
initialises and steps only the runs on its own devices, and the host reads here (``done``,
``evaluate``, :func:`episodes_from_logs`) gather the other processes' runs.

Example (CartPole)::

    from activeslam.agents import DQN, Trainer, TrainConfig, dqn_config
    from activeslam.agents.envs import CartPole
    env = CartPole()
    agent = DQN(dqn_config("d3qn", init="random"), env.num_actions)
    trainer = Trainer(env, env.default_params, agent, TrainConfig(episodes=200))
    runs = trainer.init(jax.random.split(jax.random.key(0), 3))   # 3 seeds
    runs, logs = trainer.run_chunk(runs)
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from activeslam.agents.distributed import host_array
from activeslam.agents.ppo import Rollout
from activeslam.agents.rollout import greedy_rollout, split_keys
from activeslam.agents.schedules import linear_epsilon
from activeslam.agents.types import Transition
from activeslam.autoreset import auto_reset


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Static configuration of a training run (per run: one seed or variant).

    Attributes:
      episodes: episodes each run completes (paper: 500).
      num_envs: environments per run, stepped in lockstep (paper: 1).
      chunk_steps: environment steps per jitted chunk (each step steps every env once).
      epsilon_start, epsilon_end, exploration_episodes: ε-greedy, linear over the run's first
        ``exploration_episodes`` completed episodes (paper: 1 → 0.02 over 50).
      eval_episodes: greedy episodes per run in :meth:`Trainer.evaluate`.
      eval_steps: steps of a greedy episode (the env's own limit truncates it first).
      env_steps: when > 0, each run's length in env steps (all its envs together) instead of
        ``episodes``: with many envs, a run of a policy that crashes completes its episodes
        in a few hundred steps (and a run that survives gets far more training), so a budget
        of episodes is a budget of survival. ε then falls over the first ``exploration_fraction``
        of the steps and β anneals over all of them.
      exploration_fraction: see ``env_steps``.
    """

    episodes: int = 500
    num_envs: int = 1
    chunk_steps: int = 5000
    epsilon_start: float = 1.0
    epsilon_end: float = 0.02
    exploration_episodes: float = 50
    eval_episodes: int = 10
    eval_steps: int = 500
    env_steps: int = 0
    exploration_fraction: float = 0.1

    def __post_init__(self):
        for name in ("episodes", "num_envs", "chunk_steps", "eval_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.env_steps < 0:
            raise ValueError(f"env_steps must be >= 0, got {self.env_steps}")
        if not 0 < self.exploration_fraction <= 1:
            raise ValueError(f"exploration_fraction must be in (0, 1], got {self.exploration_fraction}")
        if not 0 <= self.epsilon_end <= self.epsilon_start <= 1:
            raise ValueError("need 0 <= epsilon_end <= epsilon_start <= 1")


@struct.dataclass
class RunState:
    """The whole carry of one run (what a checkpoint holds).

    Fields:
      agent: the learner's state (parameters, target, optimiser, replay, counters).
      env_state: the environments' states, leaves [E, ...].
      obs: f32[E, *obs_shape] current observations.
      key: u32[2] the run's PRNG key data.
      episodes: i32[] episodes completed.
      env_steps: i32[] environment steps taken (all envs).
      ep_return: f32[E] return so far of each env's current episode: the extrinsic reward
        (``info.extrinsic_reward`` where the env reports it, e.g. R_F under R_aug; else the
        env's reward).
      ep_learn_return: f32[E] the same for the reward the learner optimises (the env's, or a
        reward hook's).
      ep_length: i32[E] steps so far of each current episode.
    """

    agent: Any
    env_state: Any
    obs: jnp.ndarray
    key: jnp.ndarray
    episodes: jnp.ndarray
    env_steps: jnp.ndarray
    ep_return: jnp.ndarray
    ep_learn_return: jnp.ndarray
    ep_length: jnp.ndarray


@struct.dataclass
class StepLog:
    """What one step of a chunk reports (stacked to [T, ...] by the scan).

    ``done`` marks an episode ending at this step (on an active run); the ``ep_*`` fields are
    then that episode's totals. ``success`` is ``info.success`` where the env gives it.
    """

    done: jnp.ndarray  # bool[E]
    ep_return: jnp.ndarray  # f32[E]
    ep_learn_return: jnp.ndarray  # f32[E]
    ep_length: jnp.ndarray  # i32[E]
    terminated: jnp.ndarray  # bool[E]
    success: jnp.ndarray  # bool[E]
    active: jnp.ndarray  # bool[]
    epsilon: jnp.ndarray  # f32[]
    loss: jnp.ndarray  # f32[]
    q: jnp.ndarray  # f32[]
    updated: jnp.ndarray  # bool[]
    info: dict = struct.field(default_factory=dict)  # Trainer.record_info's keys -> f32[E]


def _info_value(info: Any, name: str, default: Any) -> Any:
    """``info.name`` where the env's step info has that field, else ``default``."""
    value = getattr(info, name, None)
    return default if value is None else value


class Trainer:
    """Fused, vmapped, sharded training of ``agent`` on any gymnax-style ``env``.

    Args:
      env: ``reset(key, params) -> (obs, state)`` and ``step(key, state, action, params) ->
        (obs, state, reward, terminated, truncated, info)``, with ``num_actions``; not
        auto-resetting (the trainer wraps it: :func:`activeslam.autoreset.auto_reset`). Where
        its step info has ``extrinsic_reward`` and ``success`` fields, the logged return and
        success read them.
      env_params: its params, shared by all runs; with ``run_params=True`` a batch with a
        leading run axis, run ``r`` stepping ``env_params[r]`` (a sweep over η, the lidar noise,
        a map per run: the runs of one program may differ in any params leaf).
      agent: an :class:`~activeslam.agents.types.Agent`.
      config: :class:`TrainConfig`.
      eval_env, eval_params: what :meth:`evaluate` runs greedily (default: ``env``); e.g. the
        same world with ground-truth coverage on, which training does not need.
      record_info: ``info -> {name: f32[E]}``, values of the env's step info recorded at every
        step (``StepLog.info``), e.g. D-opt and entropy from the SLAM env, for per-step
        analyses of training.
      init_policy: ``obs -> i32[] action``: pre-train the agent on it (``agent.pretrain``).
      devices: devices to shard over (default: all, every process's under ``jax.distributed``).
      run_params: whether ``env_params`` carries a leading run axis (see ``env_params``); the
        greedy evaluations use ``eval_params`` (shared) either way.
      progress_every: every this many steps of a chunk, each run reports its completed episodes
        to the host (``jax.debug.callback``), and :attr:`on_progress` (when set) receives
        ``(step in chunk, i32[R] episodes, in no particular order)``: a progress bar that moves
        inside a chunk (with several processes, process 0 receives every run's reports).
        0 (default) compiles no callback. The numbers do not depend on it.
    """

    def __init__(
        self,
        env: Any,
        env_params: Any,
        agent: Any,
        config: TrainConfig,
        *,
        eval_env: Any = None,
        eval_params: Any = None,
        record_info: Callable[[Any], dict] | None = None,
        init_policy: Callable[[jnp.ndarray], jnp.ndarray] | None = None,
        devices: list | None = None,
        run_params: bool = False,
        progress_every: int = 0,
    ):
        self.env = env
        self.train_env = auto_reset(env)
        self.env_params = env_params
        self.run_params = run_params
        self.agent = agent
        self.config = config
        self.eval_env = eval_env if eval_env is not None else env
        if eval_params is None and run_params:
            raise ValueError("run_params=True needs eval_params (the shared params of the greedy evaluations)")
        self.eval_params = eval_params if eval_params is not None else env_params
        self.record_info = record_info
        self.init_policy = init_policy
        self.devices = list(devices) if devices is not None else jax.devices()
        self.mesh = Mesh(np.asarray(self.devices), ("d",))
        self.progress_every = int(progress_every)
        self.on_progress: Callable[[int, np.ndarray], None] | None = None
        # Called with the decisions made so far, every 25 steps of a greedy evaluation (compiled in
        # only while set).
        self.on_eval_progress: Callable[[int], None] | None = None
        self._ticks: dict = {}
        self._fired: set = set()
        self._n_runs = 0
        self._chunk_fns: dict = {}
        self._eval_fns: dict = {}
        self._init_fns: dict = {}

    # ------------------------------------------------------------------ init
    def _init_run(self, key: jax.Array, hyper: Any, params: Any = None, source: Any = None):
        cfg = self.config
        params = self.env_params if params is None else params
        k_agent, k_pre, k_reset, k_run = jax.random.split(key, 4)
        obs, env_state = jax.vmap(self.train_env.reset, in_axes=(0, None))(
            jax.random.split(k_reset, cfg.num_envs), params
        )
        agent_state = self.agent.init(k_agent, obs[0], hyper)
        metrics = {}
        if source is not None:
            agent_state = self.agent.transfer(agent_state, source)
        elif self.init_policy is not None:
            agent_state, metrics = self.agent.pretrain(agent_state, k_pre, self.env, params, self.init_policy)
        e = cfg.num_envs
        run = RunState(
            agent=agent_state,
            env_state=env_state,
            obs=obs.astype(jnp.float32),
            key=jax.random.key_data(k_run),
            episodes=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
            ep_return=jnp.zeros(e, jnp.float32),
            ep_learn_return=jnp.zeros(e, jnp.float32),
            ep_length=jnp.zeros(e, jnp.int32),
        )
        return run, metrics

    def stack_hypers(self, hypers: list | None, n: int) -> Any:
        """A batch of ``n`` per-run hyper-parameter pytrees (the agent's default if None)."""
        if hypers is None:
            hypers = [self.agent.hyper()] * n
        if len(hypers) != n:
            raise ValueError(f"{len(hypers)} hyper-parameter sets for {n} runs")
        return jax.tree.map(lambda *xs: jnp.stack(xs), *hypers)

    def init(self, keys: jax.Array, hypers: list | None = None, sources: Any = None) -> tuple[RunState, dict]:
        """Initial states of ``len(keys)`` runs (one typed PRNG key each) and the pre-training
        metrics (arrays [R]); ``hypers`` optionally gives each run its own agent hyper-parameters.

        ``sources``: learner states [R] of earlier runs (e.g. a restored workdir's ``runs.agent``)
        whose learned parts each run starts from (``agent.transfer``: parameters, not the replay),
        instead of a fresh or pre-trained initialisation: training *on*, in another map or with
        another reward."""
        n_runs = keys.shape[0]
        params, axis = self._params_arg(n_runs)
        args, in_axes = (keys, self.stack_hypers(hypers, n_runs), params), (0, 0, axis)
        if sources is not None:
            n = jax.tree.leaves(sources)[0].shape[0]
            if n != n_runs:
                raise ValueError(f"{n} source learner states for {n_runs} runs")
            args, in_axes = (*args, sources), (*in_axes, 0)
        cache = (n_runs, sources is not None)
        if cache not in self._init_fns:
            # Each device computes only its own runs, which are born sharded (global arrays under
            # jax.distributed, never whole on one host); the metrics [R] lie beside their runs.
            fn = jax.vmap(self._init_run, in_axes=in_axes)
            shardings = self.shardings(jax.eval_shape(fn, *args)[0])
            self._init_fns[cache] = jax.jit(fn, out_shardings=(shardings, shardings.episodes))
        return self._init_fns[cache](*args)

    def _params_arg(self, n_runs: int) -> tuple[Any, int | None]:
        """(params argument, its vmap axis): the per-run batch, or None (the shared params are
        closed over, constants of the compiled program)."""
        if not self.run_params:
            return None, None
        n = jax.tree.leaves(self.env_params)[0].shape[0]
        if n != n_runs:
            raise ValueError(f"env_params holds {n} runs' params for {n_runs} runs")
        return self.env_params, 0

    def abstract_runs(self, n_runs: int, hypers: list | None = None) -> RunState:
        """Shapes, dtypes and shardings of ``n_runs`` runs, without computing them (for restore)."""
        keys = jax.random.split(jax.random.key(0), n_runs)
        params, axis = self._params_arg(n_runs)
        shapes, _ = jax.eval_shape(jax.vmap(self._init_run, in_axes=(0, 0, axis)), keys, self.stack_hypers(hypers, n_runs),
                                   params)
        shardings = self.shardings(shapes)
        return jax.tree.map(lambda s, sh: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=sh), shapes, shardings)

    # ------------------------------------------------------------------ sharding
    def shardings(self, runs: RunState) -> RunState:
        """A NamedSharding per leaf: the run axis over devices if it divides, else the env axis."""
        n_dev = len(self.devices)
        n_runs = runs.episodes.shape[0]
        replicated = NamedSharding(self.mesh, PartitionSpec())
        if n_dev == 1:
            return jax.tree.map(lambda _: replicated, runs)
        if n_runs % n_dev == 0:
            by_run = NamedSharding(self.mesh, PartitionSpec("d"))
            return jax.tree.map(lambda _: by_run, runs)
        if self.config.num_envs % n_dev == 0:
            by_env = NamedSharding(self.mesh, PartitionSpec(None, "d"))
            env_fields = ("env_state", "obs", "ep_return", "ep_learn_return", "ep_length")
            return runs.replace(
                **{f: jax.tree.map(lambda _: replicated, getattr(runs, f)) for f in ("agent", "key", "episodes", "env_steps")},
                **{f: jax.tree.map(lambda _: by_env, getattr(runs, f)) for f in env_fields},
            )
        return jax.tree.map(lambda _: replicated, runs)

    def shard(self, runs: RunState) -> RunState:
        return jax.device_put(runs, self.shardings(runs))

    # ------------------------------------------------------------------ a run's length
    def _active(self, run: RunState) -> jnp.ndarray:
        """Whether the run still learns (bool[]): its episodes, or its env steps, not yet done."""
        cfg = self.config
        return run.env_steps < cfg.env_steps if cfg.env_steps else run.episodes < cfg.episodes

    def _progress(self, run: RunState) -> jnp.ndarray:
        """The fraction of the run done (f32[]; β annealing, PPO's step-size anneal)."""
        cfg = self.config
        if cfg.env_steps:
            return run.env_steps.astype(jnp.float32) / cfg.env_steps
        return run.episodes.astype(jnp.float32) / cfg.episodes

    def _epsilon(self, run: RunState) -> jnp.ndarray:
        cfg = self.config
        if cfg.env_steps:
            return linear_epsilon(run.env_steps, cfg.epsilon_start, cfg.epsilon_end,
                                  cfg.exploration_fraction * cfg.env_steps)
        return linear_epsilon(run.episodes, cfg.epsilon_start, cfg.epsilon_end, cfg.exploration_episodes)

    def _count(self, run: RunState) -> jnp.ndarray:
        """What the run's length counts: episodes, or env steps (the progress reports' unit)."""
        return run.env_steps if self.config.env_steps else run.episodes

    # ------------------------------------------------------------------ one step
    def _step(self, run: RunState, params: Any) -> tuple[RunState, StepLog]:
        active = self._active(run)
        key, k_act, k_env, k_learn = jax.random.split(jax.random.wrap_key_data(run.key), 4)
        epsilon = self._epsilon(run)
        action = self.agent.act(run.agent, run.obs, k_act, epsilon)
        out = self._env_step(run, k_env, action, params, active)
        transition = Transition(obs=run.obs, action=action, reward=out["learn_reward"], next_obs=out["final_obs"],
                                terminated=out["terminated"])
        agent_state, metrics = self.agent.learn(run.agent, transition, k_learn, self._progress(run), active)
        return self._advance(run, key, out, agent_state, metrics, epsilon, active)

    def _env_step(self, run: RunState, key: jax.Array, action: jnp.ndarray, params: Any, active: jnp.ndarray) -> dict:
        """Every env of a run steps once (held where the run is not ``active``)."""
        params = self.env_params if params is None else params
        # A finished run's environments are held: their state comes back unchanged (the
        # task does it without copying its particle maps).
        keys = jax.random.split(key, self.config.num_envs)
        if self.config.num_envs == 1:  # the chunk's carry holds the one env's state (see _packed)
            out = self.train_env.step_held(keys[0], run.env_state, action[0], params, ~active)
            env_state = out[1]
            obs, _, reward, terminated, truncated, info = jax.tree.map(lambda a: a[None], out)
        else:
            obs, env_state, reward, terminated, truncated, info = jax.vmap(
                self.train_env.step_held, in_axes=(0, 0, 0, None, None))(keys, run.env_state, action, params, ~active)
        learn_reward = reward.astype(jnp.float32)
        return {"obs": obs.astype(jnp.float32), "env_state": env_state, "learn_reward": learn_reward,
                "reward": _info_value(info.step, "extrinsic_reward", learn_reward).astype(jnp.float32),
                "terminated": terminated, "truncated": truncated, "final_obs": info.final_obs.astype(jnp.float32),
                "info": info.step}

    def _advance(self, run: RunState, key: jax.Array, out: dict, agent_state: Any, metrics: dict,
                 epsilon: jnp.ndarray, active: jnp.ndarray) -> tuple[RunState, StepLog]:
        """The run after one step of its envs (``_env_step``'s ``out``) and that step's log."""
        e = self.config.num_envs
        terminated = out["terminated"]
        done = terminated | out["truncated"]
        ep_return = run.ep_return + out["reward"]
        ep_learn_return = run.ep_learn_return + out["learn_reward"]
        ep_length = run.ep_length + 1
        success = _info_value(out["info"], "success", jnp.zeros(e, bool))
        log = StepLog(
            done=done & active,
            ep_return=ep_return,
            ep_learn_return=ep_learn_return,
            ep_length=ep_length,
            terminated=terminated,
            success=success,
            active=active,
            epsilon=epsilon,
            loss=metrics["loss"],
            q=metrics["q"],
            updated=metrics["updated"],
            info={} if self.record_info is None else
            {k: v.astype(jnp.float32) for k, v in self.record_info(out["info"]).items()},
        )
        keep = lambda new, old: jax.tree.map(  # noqa: E731
            lambda n, o: jnp.where(active.reshape((1,) * n.ndim) if n.ndim else active, n, o), new, old
        )
        new = RunState(
            agent=agent_state,  # masked inside learn()
            env_state=out["env_state"],  # held by the env where not active
            obs=keep(out["obs"], run.obs),
            key=jnp.where(active, jax.random.key_data(key), run.key),
            episodes=run.episodes + jnp.where(active, done.sum(), 0).astype(jnp.int32),
            env_steps=run.env_steps + jnp.where(active, e, 0).astype(jnp.int32),
            ep_return=keep(jnp.where(done, 0.0, ep_return), run.ep_return),
            ep_learn_return=keep(jnp.where(done, 0.0, ep_learn_return), run.ep_learn_return),
            ep_length=keep(jnp.where(done, 0, ep_length), run.ep_length),
        )
        return new, log

    def _report(self, run: RunState, t: jnp.ndarray) -> None:
        """Every ``progress_every`` steps of a chunk, the run's count to :meth:`_tick` (``t`` is
        shared by the vmapped runs: one report per run and tick); nothing when reports are off."""
        every = self.progress_every
        if every:
            jax.lax.cond((t + 1) % every == 0, lambda: jax.debug.callback(self._tick, t + 1, self._count(run)),
                         lambda: None)

    def _packed(self, run: RunState, unpack: bool = False) -> RunState:
        """The run as a chunk's scan carries it: with one env, its env state without the env
        axis (and back, ``unpack``). A size-1 axis in the carry lets XLA's CPU layout
        assignment give the particle maps a permuted layout, and every step then copies them
        (SLAM training measured 2.2x slower); ``_env_step`` steps such a state unbatched."""
        if self.config.num_envs != 1:
            return run
        fix = (lambda a: a[None]) if unpack else (lambda a: a[0])
        return run.replace(env_state=jax.tree.map(fix, run.env_state))

    def _chunk(self, run: RunState, params: Any, steps: int) -> tuple[RunState, StepLog]:
        def body(r, t):
            r, log = self._step(r, params)
            self._report(r, t)
            return r, log

        run, logs = jax.lax.scan(body, self._packed(run), jnp.arange(steps), length=steps)
        return self._packed(run, unpack=True), logs

    def _eval_tick(self, t):
        if self.on_eval_progress is not None:
            self.on_eval_progress(int(t))

    def _tick(self, t, episodes):
        # Under vmap the callback runs once per run, in any order (in a multi-process run, on process
        # 0 only, for every run): report a tick once all have.
        t = int(t)
        if t in self._fired:
            return
        seen = self._ticks.setdefault(t, [])
        seen.append(int(episodes))
        if len(seen) >= self._n_runs:
            del self._ticks[t]
            self._fired.add(t)
            if self.on_progress is not None:
                self.on_progress(t, np.asarray(seen))

    def run_chunk(self, runs: RunState, steps: int | None = None) -> tuple[RunState, StepLog]:
        """Advance every run by ``steps`` (default ``chunk_steps``) env steps; logs are [R, T, ...],
        laid out by the compiler beside the runs that wrote them (no communication): read them on
        the host with :func:`episodes_from_logs` or :func:`~activeslam.agents.distributed.host_array`."""
        steps = steps or self.config.chunk_steps
        self._n_runs, self._ticks, self._fired = runs.episodes.shape[0], {}, set()
        params, axis = self._params_arg(runs.episodes.shape[0])
        if steps not in self._chunk_fns:
            shardings = self.shardings(runs)
            if axis is None:
                fn = jax.vmap(lambda r: self._chunk(r, None, steps))
                self._chunk_fns[steps] = jax.jit(fn, in_shardings=(shardings,), out_shardings=(shardings, None))
            else:
                by_run = jax.tree.map(lambda _: shardings.episodes, params)
                fn = jax.vmap(lambda r, p: self._chunk(r, p, steps))
                self._chunk_fns[steps] = jax.jit(fn, in_shardings=(shardings, by_run), out_shardings=(shardings, None))
        if axis is None:
            return self._chunk_fns[steps](runs)
        return self._chunk_fns[steps](runs, params)

    def done(self, runs: RunState) -> bool:
        """Whether every run has completed its episodes, or its env steps (every process must ask:
        it gathers)."""
        if self.config.env_steps:
            return bool(np.all(host_array(runs.env_steps) >= self.config.env_steps))
        return bool(np.all(host_array(runs.episodes) >= self.config.episodes))

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, runs: RunState, key: jax.Array, episodes: int | None = None) -> dict:
        """Greedy episodes of every run on ``eval_env``: a dict of numpy arrays [R, episodes]
        (``return``, ``length``, ``success``, ``collision``). Each run uses ``fold_in(key, r)``;
        its episodes the keys ``split(·, episodes)``."""
        return self._evaluate("agent", self.agent.greedy_action, runs.agent, runs.episodes.shape[0], key, episodes)

    def evaluate_policy(self, policy: Callable[[jnp.ndarray], jnp.ndarray], n_runs: int, key: jax.Array,
                        episodes: int | None = None) -> dict:
        """:meth:`evaluate` of a policy that does not learn (``obs -> i32[] action``) on the same
        episodes as ``n_runs`` runs (the same resets and sensor noise): a baseline row."""
        def act(_, obs):
            return jax.vmap(policy)(obs).astype(jnp.int32)

        return self._evaluate(("policy", policy), act, jnp.zeros(n_runs), n_runs, key, episodes)

    def _evaluate(self, name: Any, greedy_action: Callable, states: Any, n_runs: int, key: jax.Array,
                  episodes: int | None) -> dict:
        n = episodes or self.config.eval_episodes
        # The reports are compiled in only while someone listens (a progress bar).
        tick = self._eval_tick if self.on_eval_progress is not None else None
        if (name, n, tick is None) not in self._eval_fns:

            def record(action, reward, terminated, truncated, info):
                return {"reward": _info_value(info, "extrinsic_reward", reward).astype(jnp.float32),
                        "success": _info_value(info, "success", jnp.array(False)), "terminated": terminated}

            def episodes_of(agent_states, run_keys):
                keys = jax.vmap(lambda k: jax.random.split(k, n))(run_keys)
                return greedy_rollout(self.eval_env, greedy_action, agent_states, keys, self.eval_params,
                                      self.config.eval_steps, record, step_keys=split_keys, on_chunk=tick)

            self._eval_fns[(name, n, tick is None)] = jax.jit(episodes_of)
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(n_runs))
        alive, rec = jax.tree.map(host_array, self._eval_fns[(name, n, tick is None)](states, keys))
        # A sequential float32 sum, step by step, as an episode accumulates its return.
        ret = np.cumsum(np.where(alive, rec["reward"], np.float32(0)), axis=-1, dtype=np.float32)[..., -1]
        last = np.maximum(alive.sum(-1) - 1, 0)[..., None]
        return {
            "return": ret,
            "length": alive.sum(-1).astype(np.int32),
            "success": np.take_along_axis(rec["success"], last, -1)[..., 0] & alive.any(-1),
            "collision": (alive & rec["terminated"]).any(-1),
        }


class RolloutTrainer(Trainer):
    """:class:`Trainer` for an on-policy learner that learns from whole rollouts (PPO,
    :class:`~activeslam.agents.ppo.PPO`), PureJaxRL's shape in the same family: the same envs,
    run state, logs, sharding, checkpoints, resume and evaluations.

    Every iteration each run's envs step ``agent.config.num_steps`` times under the policy
    (``agent.sample``), then ``agent.update`` learns from that rollout; a chunk is a
    ``lax.scan`` over iterations, so ``chunk_steps`` must be a multiple of ``num_steps``.
    A run that completes its episodes (or env steps) during a rollout makes no update from it (its later
    steps are held, as in :class:`Trainer`). The update's loss and mean value are logged on
    the last step of its rollout (``StepLog.updated``); ``epsilon`` is 0.
    """

    def __init__(self, env: Any, env_params: Any, agent: Any, config: TrainConfig, **kwargs):
        if kwargs.get("init_policy") is not None:
            raise ValueError("an on-policy learner starts from its own initialisation (no init_policy)")
        steps = agent.config.num_steps
        if config.chunk_steps % steps:
            raise ValueError(f"chunk_steps ({config.chunk_steps}) must be a multiple of the rollout length {steps}")
        if (config.num_envs * steps) % agent.config.minibatches:
            raise ValueError(f"a rollout of {config.num_envs} envs x {steps} steps does not split into "
                             f"{agent.config.minibatches} minibatches")
        super().__init__(env, env_params, agent, config, **kwargs)

    def _chunk(self, run: RunState, params: Any, steps: int) -> tuple[RunState, StepLog]:
        agent = self.agent
        length = agent.config.num_steps
        if steps % length:
            raise ValueError(f"a chunk of {steps} steps is not a whole number of rollouts of {length}")
        no_update = {"loss": jnp.zeros((), jnp.float32), "q": jnp.zeros((), jnp.float32),
                     "updated": jnp.zeros((), bool)}

        def collect(r, t):
            active = self._active(r)
            key, k_act, k_env = jax.random.split(jax.random.wrap_key_data(r.key), 3)
            action, log_prob, value = agent.sample(r.agent, r.obs, k_act)
            out = self._env_step(r, k_env, action, params, active)
            step = Rollout(obs=r.obs, action=action, log_prob=log_prob, value=value, reward=out["learn_reward"],
                           terminated=out["terminated"], done=out["terminated"] | out["truncated"],
                           next_value=agent.value(r.agent, out["final_obs"]))
            r, log = self._advance(r, key, out, r.agent, no_update, jnp.zeros((), jnp.float32), active)
            self._report(r, t)
            return r, (log, step)

        def iteration(r, i):
            r, (logs, rollout) = jax.lax.scan(collect, r, i * length + jnp.arange(length))
            active = self._active(r)  # still learning once the rollout is in
            key, k_update = jax.random.split(jax.random.wrap_key_data(r.key))
            agent_state, m = agent.update(r.agent, rollout, k_update, active, self._progress(r))
            r = r.replace(agent=agent_state, key=jnp.where(active, jax.random.key_data(key), r.key))
            logs = logs.replace(loss=logs.loss.at[-1].set(m["loss"]), q=logs.q.at[-1].set(m["value"]),
                                updated=logs.updated.at[-1].set(active))
            return r, logs

        run, logs = jax.lax.scan(iteration, self._packed(run), jnp.arange(steps // length))
        return self._packed(run, unpack=True), jax.tree.map(lambda x: x.reshape((steps,) + x.shape[2:]), logs)


def episodes_from_logs(logs: StepLog, env_steps_before: np.ndarray, num_envs: int, step_before: int = 0) -> list[dict]:
    """Per-run lists of finished episodes in order, from a chunk's logs [R, T, ...].

    Returns one dict of numpy arrays per run: ``return``, ``learn_return``, ``length``,
    ``terminated``, ``success``, ``env_steps`` (the run's env steps when it ended),
    ``step`` (the lockstep step of the program, ``step_before + t + 1``), ``epsilon``.
    """
    logs = jax.tree.map(host_array, logs)
    out = []
    for r in range(logs.done.shape[0]):
        t, e = np.nonzero(logs.done[r])  # row-major: by step, then env
        steps = env_steps_before[r] + np.cumsum(logs.active[r]) * num_envs
        out.append(
            {
                "return": logs.ep_return[r][t, e],
                "learn_return": logs.ep_learn_return[r][t, e],
                "length": logs.ep_length[r][t, e],
                "terminated": logs.terminated[r][t, e],
                "success": logs.success[r][t, e],
                "env_steps": steps[t],
                "step": step_before + t + 1,
                "epsilon": logs.epsilon[r][t],
            }
        )
    return out
