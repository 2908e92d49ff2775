"""The configuration of a training experiment: :class:`ExperimentConfig`, its presets, its
validation (one clear line per error, for the CLIs) and the ``--set SCOPE.FIELD=VALUE``
overrides of any world, filter or task-shape parameter.

The CLIs take their flag defaults from :class:`ExperimentConfig`; ``config.json`` in a workdir
is :meth:`ExperimentConfig.to_json` of the resolved config.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

from activeslam.agents.dqn import AGENTS as DEEP_AGENTS
from activeslam.agents.dqn import dqn_config
from activeslam.slam.types import SLAMParams
from activeslam.task.env import TaskConfig
from activeslam.task.rewards import ETA, ETA_QLEARNING, REWARDS, RewardParams
from activeslam.uncertainty import CRITERIA as CRITERION_TABLE
from activeslam.uncertainty import CRITERION_KEYS
from activeslam.world.env import EnvParams
from activeslam.world.io import load_map

ON_POLICY = ("ppo",)
AGENT_NAMES = ("qlearning",) + DEEP_AGENTS + ON_POLICY
CRITERIA = tuple(CRITERION_TABLE)
PRESETS = ("paper", "scaled")
TRAIN_MAP_KINDS = ("maze", "rooms", "mixed")
TRAIN_MAP_SIZE = (10.0, 10.0)  # metres: the procedural training maps are env1's size
INITS = ("heuristic", "random")
LOSSES = ("mse", "huber")

# Preset values that differ from the paper's (the paper preset is every class's defaults).
SCALED = dict(num_envs=1024, updates_per_step=4, buffer_size=200_000, batch_size=256, learning_starts=10_000,
              target_update_period=500, chunk_steps=200)

# PPO's preset values: environments per learner and rollout length, as --preset scaled and paper
# give them (the rollout length divides the chunk; a paper-preset learner has one env).
PPO_SCALED = dict(num_envs=4096, num_steps=20, chunk_steps=200)
PPO_PAPER = dict(num_envs=1, num_steps=128, chunk_steps=10_240)

STEP_INFO = CRITERION_KEYS  # every criterion, recorded at every training step when the SLAM runs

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
    env_steps: int | None = None
    """Each run's length in env steps (all its envs together) instead of ``episodes``."""
    seeds: int = 2
    seed: int = 0
    preset: str = "paper"
    num_envs: int | None = None
    updates_per_step: int | None = None
    init: str | None = None
    loss: str = "mse"
    margin: float | None = None
    """λ of the large-margin loss toward the heuristic's demonstrations that a heuristic-initialised
    deep agent keeps during RL (DQfD; None: 1, or the ``init_from`` source's; 0 turns it off, as
    the paper has no such term)."""
    chunk_steps: int | None = None
    eval_episodes: int = 10
    eval_every: int = 1
    checkpoint_every: int = 50
    eta: float | None = None
    etas: tuple[float, ...] | None = None
    """An η sweep in one program: one run per agent, η and seed (agent-major, then η, then seed),
    each stepping its own env params (the trainer's ``run_params``); a run's label names its η
    (``"d3qn η=1.6e-05"``), and the runs of one seed share its key (common random numbers)."""
    eta_rule: str | None = None
    """Where ``eta`` (or ``etas``) came from, when a rule computed it (``--eta calibrated``:
    :func:`activeslam.runs.calibration.rule_text`); recorded in config.json."""
    init_from: str | None = None
    log_uncertainty: bool = False
    resolution: float | None = None
    """Metres per pixel of a plain image map (``--map room.png``); a built-in or JSON map may take one too."""
    threshold: float | None = None
    """Darkness above which an image map's pixel is occupied (default 0.5)."""
    start_pose: tuple[float, float, float] | None = None
    """(x m, y m, theta rad) replacing the map's own start (validated: free, 0.2 m from walls)."""
    train_maps: str | None = None
    """``KIND:N``: train on a pool of N procedural maps (KIND ``maze``, ``rooms`` or ``mixed``,
    seeds 0..N-1 of the training range, 10 x 10 m), a new one per episode (``MapPoolEnv``);
    ``map`` is then the map of the greedy evaluations during training."""
    overrides: dict = dataclasses.field(default_factory=dict)
    """``{"SCOPE.FIELD": value}`` from ``--set`` (:func:`parse_overrides`): ``env.`` world and
    reward constants, ``filter.`` the particle filter's constants, ``config.`` the task's
    static shapes (beams, particles, ...)."""

    @property
    def uses_slam(self) -> bool:
        """Whether training runs the particle filter (R_aug needs it; --log-uncertainty asks for it)."""
        return self.reward == "aug" or self.log_uncertainty

    @property
    def on_policy(self) -> bool:
        """Whether the learner is on-policy (ppo), trained by rollouts."""
        return self.agent in ON_POLICY

    @property
    def ppo_preset(self) -> dict:
        return PPO_SCALED if self.preset == "scaled" else PPO_PAPER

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
        if len(self.agents) > 1 and set(self.agents) & set(ON_POLICY):
            raise ConfigError(f"--agent: {self.agent} cannot share one program: ppo trains alone")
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
        if self.eta is not None and not (isinstance(self.eta, (int, float)) and self.eta > 0 and math.isfinite(self.eta)):
            raise ConfigError(f"--eta must be a finite number > 0 (or 'calibrated'), got {self.eta!r}")
        if self.etas is not None:
            if self.reward != "aug":
                raise ConfigError("--etas only applies to --reward aug (the scale of its uncertainty term)")
            if self.eta is not None or "env.eta" in self.overrides:
                raise ConfigError("--etas and --eta (or --set env.eta) both set eta; give one")
            if (not isinstance(self.etas, tuple) or not self.etas or len(set(self.etas)) != len(self.etas) or not all(
                    isinstance(e, (int, float)) and not isinstance(e, bool) and e > 0 and math.isfinite(e)
                    for e in self.etas)):
                raise ConfigError(f"--etas must be distinct finite numbers > 0, got {self.etas!r}")
            if len({f"{e:.3g}" for e in self.etas}) != len(self.etas):
                raise ConfigError(f"--etas: {self.etas!r} has two values that print alike (3 digits name a run)")
            if self.train_maps is not None:
                raise ConfigError("--etas and --train-maps cannot share a program (each run would need its own pool)")
        if self.eta_rule is not None and self.eta is None and self.etas is None:
            raise ConfigError("eta_rule states where eta came from: it needs eta (or etas)")
        check_overrides(self.overrides)
        if self.eta is not None and "env.eta" in self.overrides:
            raise ConfigError("--eta and --set env.eta=... both set eta; give one")
        if self.init_from is not None:
            self._validate_init_from()
        if self.preset not in PRESETS:
            raise ConfigError(f"--preset: unknown preset {self.preset!r}; choose from {', '.join(PRESETS)}")
        if self.init is not None and self.init not in INITS:
            raise ConfigError(f"--init: unknown initialisation {self.init!r}; choose from {', '.join(INITS)}")
        if self.init is not None and "qlearning" in self.agents:
            raise ConfigError("--init applies to the deep agents (dqn, ddqn, d3qn), not to tabular qlearning")
        if self.on_policy:
            if self.init not in (None, "random"):
                raise ConfigError("--init: ppo starts from a random initialisation (no heuristic pre-training)")
            if self.updates_per_step is not None:
                raise ConfigError("--updates-per-step applies to the Q-learners; ppo makes its epochs x minibatches "
                                  "updates once per rollout")
            if self.loss != "mse":
                raise ConfigError("--loss applies to the Q-learners' TD loss, not to ppo")
        if self.loss not in LOSSES:
            raise ConfigError(f"--loss: unknown loss {self.loss!r}; choose from {', '.join(LOSSES)}")
        if self.margin is not None:
            if isinstance(self.margin, bool) or not isinstance(self.margin, (int, float)) or not (
                    math.isfinite(self.margin) and self.margin >= 0):
                raise ConfigError(f"--margin must be a finite number >= 0, got {self.margin!r}")
            if "qlearning" in self.agents or self.on_policy:
                raise ConfigError("--margin applies to the deep Q-learners (dqn, ddqn, d3qn)")
        if self.loss != "mse" and "qlearning" in self.agents:
            raise ConfigError("--loss applies to the deep agents, not to tabular qlearning")
        if self.chunk_steps is not None and self.on_policy and self.chunk_steps % self.ppo_preset["num_steps"]:
            raise ConfigError(f"--chunk-steps must be a multiple of ppo's rollout length {self.ppo_preset['num_steps']} "
                              f"(--preset {self.preset}), got {self.chunk_steps}")
        if self.preset == "paper" and self.num_envs not in (None, 1):
            raise ConfigError("--num-envs needs --preset scaled (the paper preset runs one env per learner)")
        if self.updates_per_step is not None and "qlearning" in self.agents:
            raise ConfigError("--updates-per-step applies to the deep agents, not to tabular qlearning")
        for name, low in [("episodes", 1), ("seeds", 1), ("seed", 0), ("num_envs", 1), ("updates_per_step", 1),
                          ("chunk_steps", 1), ("env_steps", 1), ("eval_episodes", 1), ("eval_every", 0), ("checkpoint_every", 1)]:
            value = getattr(self, name)
            if value is not None and value < low:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= {low}, got {value}")
        if self.resolution is not None and not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ConfigError(f"--resolution must be a finite number of metres > 0, got {self.resolution}")
        if self.threshold is not None and not 0 <= self.threshold < 1:
            raise ConfigError(f"--threshold must be in [0, 1), got {self.threshold}")
        if self.start_pose is not None and (len(self.start_pose) != 3 or not all(map(math.isfinite, self.start_pose))):
            raise ConfigError(f"--start-pose needs three finite numbers x,y,theta, got {self.start_pose}")
        if self.train_maps is not None:
            self.train_pool_spec()
        try:
            self.grid()
        except Exception as err:  # noqa: BLE001 - any failure to load is a bad --map
            message = " ".join(str(err).split())
            raise ConfigError(f"--map {self.map!r}: {message}") from None
        return self

    def grid(self):
        """The training map as a :class:`~activeslam.world.maps.GridMap` (``map`` with
        ``resolution``, ``threshold`` and ``start_pose`` applied)."""
        options = {} if self.threshold is None else {"threshold": self.threshold}
        return load_map(self.map, start_pose=self.start_pose, resolution=self.resolution, **options)

    def train_pool_spec(self) -> tuple[str, int]:
        """(kind, n) of ``train_maps`` (raises :class:`ConfigError`, one line)."""
        kind, _, n = (self.train_maps or "").partition(":")
        if kind not in TRAIN_MAP_KINDS or not n.isdigit() or int(n) < 1:
            raise ConfigError(f"--train-maps must be KIND:N with KIND one of {', '.join(TRAIN_MAP_KINDS)} and N >= 1, "
                              f"got {self.train_maps!r}")
        return kind, int(n)

    def train_grids(self) -> list:
        """The pool of procedural training maps of ``train_maps`` (``mixed``: mazes at even
        seeds, rooms at odd ones)."""
        from activeslam.world.suites import training_map

        kind, n = self.train_pool_spec()
        kinds = {"maze": ["maze"], "rooms": ["rooms"], "mixed": ["maze", "rooms"]}[kind]
        return [training_map(kinds[i % len(kinds)], i, size_m=TRAIN_MAP_SIZE) for i in range(n)]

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
        if source.etas:
            raise ConfigError(f"--init-from {src!r} is an eta sweep (one run per eta and seed); train on from a run "
                              "with one run per seed")
        if self.margin and source.effective_margin() == 0:
            raise ConfigError(f"--margin {self.margin:g}: the --init-from run {src!r} trained without the margin term "
                              "and keeps no heuristic demonstrations to apply it to")

    def resolved(self) -> "ExperimentConfig":
        """The config with the preset's values in its ``None`` fields."""
        scaled = self.preset == "scaled"
        deep = "qlearning" not in self.agents
        if self.on_policy:
            ppo = self.ppo_preset
            return dataclasses.replace(self, num_envs=self.num_envs or ppo["num_envs"],
                                       init="random" if self.init_from is None else None,
                                       chunk_steps=self.chunk_steps or ppo["chunk_steps"],
                                       criterion=self.criterion or (None if self.reward != "aug" else "d"),
                                       eta=self.eta or (None if self.reward != "aug" or self.etas else ETA))
        return dataclasses.replace(
            self,
            num_envs=self.num_envs or (SCALED["num_envs"] if scaled else 1),
            updates_per_step=self.updates_per_step or (SCALED["updates_per_step"] if scaled and deep else 1),
            init=self.init or ("heuristic" if deep and self.init_from is None else None),
            criterion=self.criterion or (None if self.reward != "aug" else "entropy" if not deep else "d"),
            eta=self.eta or (None if self.reward != "aug" or self.etas else ETA_QLEARNING if not deep else ETA),
            chunk_steps=self.chunk_steps or (SCALED["chunk_steps"] if scaled else 10_000),
        )

    def __post_init__(self):
        if self.start_pose is not None:  # config.json stores a list
            object.__setattr__(self, "start_pose", tuple(float(v) for v in self.start_pose))
        if isinstance(self.etas, list):  # config.json stores a list
            object.__setattr__(self, "etas", tuple(self.etas))

    def effective_margin(self) -> float | None:
        """The margin weight the run trains with: its own, else its ``init_from`` chain's (None: the
        learner's default, 1)."""
        if self.margin is not None or self.init_from is None:
            return self.margin
        return load_config(self.init_from).effective_margin()

    def run_etas(self) -> list[float | None]:
        """η of each run, in the runs' order (agent-major, then η, then seed); None without ``etas``."""
        per_agent = [e for e in self.etas for _ in range(self.seeds)] if self.etas else [None] * self.seeds
        return per_agent * len(self.agents)

    def run_source(self) -> list[int]:
        """The ``init_from`` run each run starts from (the source has one run per agent and seed)."""
        n_eta = len(self.etas) if self.etas else 1
        return [a * self.seeds + s for a in range(len(self.agents)) for _ in range(n_eta) for s in range(self.seeds)]

    def to_json(self) -> dict:
        """The fields as JSON values (tuples as lists), as config.json holds them."""
        return json.loads(json.dumps(dataclasses.asdict(self), allow_nan=False))

    def env_settings(self) -> tuple[dict, dict]:
        """(TaskConfig fields, TaskParams fields by name) that ``overrides`` set."""
        return split_overrides(self.overrides)


def defaults() -> dict:
    """Every :class:`ExperimentConfig` field's default (what the CLIs show and start from)."""
    out = {}
    for f in dataclasses.fields(ExperimentConfig):
        out[f.name] = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return out


# ---------------------------------------------------------------------------- --set
def _scopes() -> dict[str, dict[str, object]]:
    """Scope -> {field: default} of what ``--set`` may change."""
    derived = {"map", "start_ranges", "start_swept", "start_logits"}
    env = {f.name: f for f in dataclasses.fields(EnvParams) if f.name not in derived}
    env.update({f.name: f for f in dataclasses.fields(RewardParams)})
    filt = {f.name: f for f in dataclasses.fields(SLAMParams)}
    static = {f.name: f for f in dataclasses.fields(TaskConfig) if f.name != "slam"}
    return {"env": env, "filter": filt, "config": static}


def _default_of(field: dataclasses.Field):
    return field.default_factory() if field.default_factory is not dataclasses.MISSING else field.default


def _coerce(name: str, text_or_value, default):
    """``text_or_value`` as the type of ``default`` (bool, int, float, a float vector, or the
    text of a static ``config.`` choice such as ``slam_proposal``)."""
    value = text_or_value
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            value = [float(v) for v in value.split(",")] if "," in value else value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"--set {name}: expected true or false, got {text_or_value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise ConfigError(f"--set {name}: expected an integer, got {text_or_value!r}")
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"--set {name}: expected a finite number, got {text_or_value!r}")
        return float(value)
    shape = getattr(default, "shape", None)
    if shape is not None:  # a vector constant, e.g. env.odom_noise
        values = value if isinstance(value, list) else [value]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise ConfigError(f"--set {name}: expected {shape[0]} finite numbers, got {text_or_value!r}")
        if tuple(shape) != (len(values),):
            raise ConfigError(f"--set {name}: expected {shape[0]} comma-separated numbers, got {len(values)}")
        return [float(v) for v in values]
    if isinstance(default, str) and name.startswith("config."):  # a static choice, checked by TaskConfig
        return text_or_value if isinstance(text_or_value, str) else str(value)
    raise ConfigError(f"--set {name}: cannot be set from the command line")


def parse_overrides(items: list[str] | None) -> dict:
    """``["env.lidar_noise_std=0.02", ...]`` -> ``{"env.lidar_noise_std": 0.02}``, checked."""
    out = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not text:
            raise ConfigError(f"--set {item!r}: expected SCOPE.FIELD=VALUE (e.g. env.lidar_noise_std=0.02)")
        out[name.strip()] = text.strip()
    return check_overrides(out)


def check_overrides(overrides: dict) -> dict:
    """The overrides with their values coerced to their fields' types; one clear
    :class:`ConfigError` naming a bad scope, field or value."""
    scopes = _scopes()
    out = {}
    for name, value in overrides.items():
        scope, dot, field = name.partition(".")
        if not dot or scope not in scopes:
            raise ConfigError(f"--set {name}: unknown scope {scope!r}; use one of {', '.join(s + '.' for s in scopes)}")
        if field not in scopes[scope]:
            raise ConfigError(f"--set {name}: {scope} has no field {field!r}; valid: {', '.join(sorted(scopes[scope]))}")
        default = _default_of(scopes[scope][field])
        coerced = _coerce(name, value, default)
        if isinstance(coerced, (int, float)) and not isinstance(coerced, bool) and coerced < 0 <= default:
            raise ConfigError(f"--set {name}: must be >= 0, got {coerced}")
        out[name] = coerced
    try:
        config_kw = {k.split(".", 1)[1]: v for k, v in out.items() if k.startswith("config.")}
        TaskConfig(**config_kw)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"--set config.*: {err}") from None
    return out


def split_overrides(overrides: dict) -> tuple[dict, dict]:
    """Checked ``--set`` overrides as (TaskConfig fields, TaskParams fields by name): the
    keyword arguments of ``TaskConfig(...)`` and of ``ActiveSLAMEnv.make_params(map, ...)``."""
    config = {k.split(".", 1)[1]: v for k, v in overrides.items() if k.startswith("config.")}
    params = {k.split(".", 1)[1]: v for k, v in overrides.items() if not k.startswith("config.")}
    return config, params


def has_checkpoint(workdir: str) -> bool:
    path = os.path.join(workdir, "checkpoints")
    return os.path.isdir(path) and any(d.isdigit() for d in os.listdir(path))


def load_config(workdir: str) -> ExperimentConfig:
    with open(os.path.join(workdir, "config.json")) as f:
        return ExperimentConfig(**json.load(f))
