"""Train the paper's learners on the lidar world: ``python -m experiments.train [flags]``.

With no flags: a short D3QN run in env1 (100 episodes, 2 seeds, about 1-2 minutes on two
CPU cores) that prints its summary table. The paper's experiment is
``python -m experiments.train --agent d3qn --map env1 --episodes 500 --seeds 5``.
See ``--help``; the library behind it is :mod:`activeslam.runs` (flag defaults come from
:class:`activeslam.runs.config.ExperimentConfig`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from activeslam.runs.config import CRITERIA, defaults
from activeslam.task.rewards import ETA, ETA_QLEARNING
from experiments.cli import ArgumentParser

DEFAULTS = defaults()
SET_HELP = ("set any world, reward, filter or task-shape parameter, repeatable: env.FIELD=V (world and reward "
            "constants: lidar_noise_std, odom_noise=a,b,c,d,e, collision_radius, max_steps, eta, ...), filter.FIELD=V "
            "(the particle filter: resample_threshold, srr, lsigma, ...), config.FIELD=V (static shapes: n_beams, "
            "slam_particles, slam_matcher_iters, ray_iters, ...); recorded in config.json")


def _eta(text: str) -> float | str:
    if text == "calibrated":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'calibrated', got {text!r}") from None


def _etas(text: str) -> tuple[float, ...] | str:
    if text == "calibrated":
        return text
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers or 'calibrated', got {text!r}") from None


def _pose(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected X,Y,THETA (three numbers), got {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m experiments.train",
        description="Train Q-learning, DQN, DDQN or D3QN (Placed & Castellanos 2020) on a lidar world, "
        "fused in JAX and vmapped over seeds. Writes CSV and TensorBoard metrics, orbax checkpoints and a "
        "summary table (greedy success rate, steps, extrinsic return) to --workdir.",
    )
    a = p.add_argument
    a("--agent", default=None, help=f"qlearning | dqn | ddqn | d3qn | ppo (clipped PPO with GAE, random init; 4096 "
      f"envs under --preset scaled); agents of one shape may share a program: dqn,ddqn (default {DEFAULTS['agent']})")
    a("--reward", default=None, help=f"extrinsic (R_F, Eq. 11) | aug (R_aug, Eq. 12: R_F + tanh(eta / f(Sigma)), Sigma "
      f"from the particle filter run in every env; R_F is logged beside it) (default {DEFAULTS['reward']})")
    a("--criterion", default=None, help=f"uncertainty criterion f of R_aug (Eq. 1-5): {' | '.join(CRITERIA)} "
      "(only with --reward aug; default d, entropy for qlearning)")
    a("--eta", type=_eta, default=None, help=f"eta of R_aug (only with --reward aug; default {ETA:g}, {ETA_QLEARNING:g} "
      "for qlearning as in the paper's Sec. 4.1), or 'calibrated': tanh(eta / f) is 0.5 at the median decision of "
      "8 heuristic episodes with the filter on in the training map (eta and the rule go in config.json; "
      "python -m experiments.calibrate shows them)")
    a("--etas", type=_etas, default=None, help="an eta sweep in one program: one run per eta and seed, each "
      "with its own env params, comma-separated numbers or 'calibrated' (tanh(eta / f) = 0.5 at the 5/25/50/75/95 %% "
      "percentiles of f over heuristic episodes in the training map); only with --reward aug")
    a("--map", default=None, help=f"built-in map name (env1, env2, env3, round) or a map file path "
      f"(ROS YAML, PNG, JSON) (default {DEFAULTS['map']})")
    a("--resolution", type=float, default=None, help="metres per pixel of a plain image map (--map room.png "
      "--resolution 0.05); a built-in or JSON map may take one too")
    a("--threshold", type=float, default=None, help="darkness in [0, 1) above which an image map's pixel is "
      "occupied (default 0.5)")
    a("--start-pose", type=_pose, default=None, metavar="X,Y,THETA", help="start pose in metres and radians, "
      "replacing the map's own (validated: free, 0.2 m from any wall)")
    a("--train-maps", default=None, metavar="KIND:N", help="train on N procedural 10 x 10 m maps (KIND maze, rooms or "
      "mixed; seeds 0..N-1, disjoint from the held-out suites), a new one drawn per episode; --map is then the map of "
      "the greedy evaluations during training")
    a("--episodes", type=int, default=None, help=f"training episodes per run (default {DEFAULTS['episodes']}; paper 500)")
    a("--env-steps", type=int, default=None, help="each run's length in env steps (all its envs together) instead of "
      "--episodes: with many envs a crashing policy's episodes are over in a few hundred steps, so an episode budget "
      "trains the seeds that survive longest; epsilon then falls over the first 10 %% of the steps")
    a("--seeds", type=int, default=None, help=f"seeds, trained side by side in one vmapped program "
      f"(default {DEFAULTS['seeds']}; paper 5)")
    a("--seed", type=int, default=None, help=f"first seed; runs use seed, seed+1, ... (default {DEFAULTS['seed']})")
    a("--workdir", default=None, help="output directory (default runs/<agent>_<map>_<time>); must not hold a run "
      "unless --resume")
    a("--preset", default=None, help="paper: one env per learner, one update per step, Table 2 | scaled: "
      "1024 envs per learner, bigger buffer and batch, --updates-per-step updates per step "
      f"(default {DEFAULTS['preset']})")
    a("--num-envs", type=int, default=None, help="environments per learner (scaled preset only; default 1024, ppo 4096)")
    a("--updates-per-step", type=int, default=None, help="gradient updates per env step (default: 1 paper, 4 scaled)")
    a("--init", default=None, help="deep agents' initialisation: heuristic (pre-trained on the reactive lidar "
      "heuristic, the paper's non-random initialisation) | random (default heuristic)")
    a("--init-from", default=None, help="start every run from the final learner of the training run in this "
      "workdir (same agents and number of seeds; a fresh replay; epsilon stays at its final value): to train on "
      "with another reward (D3QN with R_aug) or in another map (DQN in env2)")
    a("--log-uncertainty", action="store_true", default=None, help="run the particle filter in training with "
      "--reward extrinsic too, and record D-opt and entropy at every step (steps/*.npz; implied by --reward aug)")
    a("--margin", type=float, default=None, help="weight of the large-margin loss toward the heuristic's "
      "demonstrations that a heuristic-initialised deep agent keeps during RL (DQfD; default 1, or the --init-from "
      "run's; 0: none, as in the paper)")
    a("--loss", default=None, help=f"TD loss of the deep agents: mse (Eq. 9) | huber (default {DEFAULTS['loss']})")
    a("--chunk-steps", type=int, default=None, help="env steps per jitted chunk (one progress update, one "
      "greedy evaluation) (default 10000 paper, 200 scaled)")
    a("--eval-episodes", type=int, default=None, help=f"greedy episodes per run in the final evaluation "
      f"(default {DEFAULTS['eval_episodes']})")
    a("--eval-every", type=int, default=None, help=f"a one-episode greedy evaluation every N chunks, 0 never "
      f"(default {DEFAULTS['eval_every']})")
    a("--checkpoint-every", type=int, default=None, help=f"checkpoint every N episodes (default "
      f"{DEFAULTS['checkpoint_every']})")
    a("--set", action="append", default=None, metavar="SCOPE.FIELD=VALUE", dest="overrides", help=SET_HELP)
    a("--resume", action="store_true", help="continue the killed run in --workdir from its latest checkpoint "
      "(other flags, if given, must match it)")
    a("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    given = {k: v for k, v in vars(args).items() if v is not None and k not in ("workdir", "resume", "no_progress")}
    from activeslam.runs.config import ConfigError, ExperimentConfig, load_config, parse_overrides
    from activeslam.runs.experiment import check_workdir
    from activeslam.runs.lock import WorkdirBusy, check_unlocked

    try:
        if "overrides" in given:
            given["overrides"] = parse_overrides(given["overrides"])
        if "eta" in given or "etas" in given:
            given["eta_rule"] = None  # numbers given by hand; "calibrated" sets it below
        if "env_steps" in given and "episodes" in given:
            raise ConfigError("--env-steps and --episodes both set a run's length; give one")
        if args.resume:
            if args.workdir is None:
                raise ConfigError("--resume needs --workdir (the run to continue)")
            if not os.path.exists(os.path.join(args.workdir, "config.json")):
                raise ConfigError(f"--resume: {args.workdir} holds no run to resume")
            stored = load_config(args.workdir)
            config = ExperimentConfig(**{**stored.to_json(), **given})
        else:
            config = ExperimentConfig(**given)
        if config.eta is not None and config.etas is not None:
            raise ConfigError("--etas and --eta both set eta; give one")
        if "calibrated" in (config.eta, config.etas):
            import dataclasses

            from activeslam.runs.calibration import calibrate_config, rule_text

            sweep = config.etas == "calibrated"
            base = dataclasses.replace(config, eta=None, etas=None, eta_rule=None)
            if args.resume and (stored.eta_rule or "").startswith("calibrated"):
                # The η computed when the run started (a recalibration elsewhere may differ in its last bits).
                config = dataclasses.replace(base, eta=stored.eta, etas=stored.etas, eta_rule=stored.eta_rule)
            elif sweep:
                c = calibrate_config(base.validate())
                config = dataclasses.replace(base, etas=tuple(c["etas"]), eta_rule=rule_text(c, sweep=True))
                print(f"etas calibrated: {', '.join(f'{e:.3g}' for e in c['etas'])} ({config.eta_rule})")
            else:
                c = calibrate_config(base.validate())
                config = dataclasses.replace(base, eta=c["eta"], eta_rule=rule_text(c))
                print(f"eta calibrated: {c['eta']:.4g} ({config.eta_rule}; the term is above 0.99 on "
                      f"{100 * c['above_0.99']:.0f} % of those decisions, below 0.01 on {100 * c['below_0.01']:.0f} %)")
        config.validate()
        workdir = args.workdir or os.path.join(
            "runs", f"{config.agent.replace(',', '+')}_{os.path.splitext(os.path.basename(config.map))[0]}_"
            f"{time.strftime('%Y%m%d-%H%M%S')}"
        )
        check_unlocked(workdir)  # a live writer's PID, rather than check_workdir's 'already holds a run'
        check_workdir(config, workdir, args.resume)
    except (ConfigError, WorkdirBusy) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from activeslam.runs.checkpoints import CheckpointError
    from activeslam.runs.experiment import run_experiment

    where = (f"{config.train_maps} procedural maps (evaluated in {config.map})" if config.train_maps else config.map)
    length = f"{config.env_steps:,} env steps" if config.env_steps else f"{config.episodes} episodes"
    print(f"training {config.agent} in {where}: {length} x {config.seeds} seeds -> {workdir}")
    try:  # a constant out of range (checked as the envs are built), no readable checkpoint, a writer first
        run_experiment(config, workdir, resume=args.resume, progress=not args.no_progress)
    except (ConfigError, CheckpointError, WorkdirBusy) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"metrics, checkpoints and summary in {workdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
