"""Greedy evaluation of trained agents with the SLAM on: ``python -m experiments.evaluate [flags]``.

``--policies random,heuristic,frontier,toed`` adds the policies that do not learn (with or
without ``--workdir``), evaluated in the same protocol and the same keys.

The paper's Table 3 and Fig. 6 protocol (50 episodes per seed in env1-3)::

    python -m experiments.evaluate --workdir runs/dqn,runs/ddqn,runs/d3qn,runs/d3qn_aug \\
        --names runs/d3qn_aug=D3QN‡ --maps env1,env2,env3 --episodes 50 --out results.json --figures figs

writes ``results.json`` (everything), ``results.csv`` (one row per map, agent and seed) and
``results.md`` (the tables), prints the tables, and with ``--figures DIR`` draws Fig. 6 per
map and Fig. 7 per map and agent (``fig6_<map>.png``, ``fig7_<map>_<agent>.png``) and both
as grids (``fig6.png``: one panel per map; ``fig7.png``: agents by maps), and with
``--video DIR`` animates the first episode of each agent's lowest seed per map
(``<map>_<agent>.gif``, as ``python -m experiments.render`` draws it). A map of ``--maps`` may
carry its resolution and a start pose: ``room.png@0.05@1:1:0`` (``MAP[@RES][@X:Y:THETA]``).
The library behind it is :mod:`activeslam.evaluation`.
"""

from __future__ import annotations

import argparse
import os
import sys

from activeslam.evaluation import MAP_SPEC_HELP
from activeslam.viz.episode import DEFAULT_EVERY, DEFAULT_FPS
from experiments.cli import ArgumentParser


def parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m experiments.evaluate",
        description="Evaluate trained agents greedily with the particle-filter SLAM on (Placed & Castellanos "
        "2020, Table 3 and Figs. 6-7): success rate, steps, extrinsic return, collisions, resamplings, D-opt per "
        "step with its 95 % CI and coverage over time, per map and agent, mean (std) over the trained seeds.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    a = p.add_argument
    a("--workdir", default="", help="training workdir(s) of python -m experiments.train, comma-separated (or none, "
      "with --policies)")
    a("--policies", default="", help="policies that do not learn, evaluated beside the agents under the same keys, "
      "comma-separated: random, heuristic, frontier (nearest frontier on the filter's map), toed (the TOED planner)")
    a("--policy-seeds", default="0", help="the policies' run seeds, comma-separated: each runs --episodes under the "
      "keys of the agents trained with that seed, so its episodes pair with theirs (default 0; e.g. 0,1,2,3,4 "
      "beside 5-seed agents)")
    a("--maps", default="env1,env2,env3", help=f"maps, comma-separated, each {MAP_SPEC_HELP}")
    a("--episodes", type=int, default=50, help="greedy episodes per trained seed (paper: 50)")
    a("--seed", type=int, default=0, help="evaluation seed (resets, sensor noise, the filter)")
    a("--out", default="results.json", help="results JSON; its .csv and .md siblings are written beside it")
    a("--names", default=None, help="display labels, DIR=NAME,... (e.g. runs/d3qn_aug=D3QN‡)")
    a("--trajectories", type=int, default=1, help="episodes of the lowest seed kept in full for Fig. 7")
    a("--figures", default=None, help="also draw Fig. 6 per map and Fig. 7 per map and agent as PNGs into DIR")
    a("--video", default=None, metavar="DIR", help="also write one animated GIF per map and agent into DIR: its "
      "first episode of the lowest seed, true map beside the best particle's map (python -m experiments.render)")
    a("--video-every", type=int, default=DEFAULT_EVERY, help="decisions per frame of the --video GIFs")
    a("--video-fps", type=float, default=DEFAULT_FPS, help="frames per second of the --video GIFs")
    a("--max-envs", type=int, default=256, help="environments stepped together at most (memory: about 6.5 MB "
      "of particle maps each in env1)")
    a("--set", action="append", default=None, metavar="SCOPE.FIELD=VALUE", dest="overrides",
      help="set a world, reward, filter or task-shape parameter of the evaluation env (as on train: env.FIELD=V, "
      "filter.FIELD=V, config.FIELD=V), on top of each training run's own; repeatable; recorded in the results")
    return p


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _names(text: str | None) -> dict[str, str]:
    from activeslam.evaluation import EvaluationError

    out = {}
    for item in _split(text or ""):
        if "=" not in item:
            raise EvaluationError(f"--names: {item!r} is not DIR=NAME")
        k, v = item.split("=", 1)
        if not k.strip() or not v.strip():
            raise EvaluationError(f"--names: {item!r} is not DIR=NAME")
        out[k.strip()] = v.strip()
    return out


def _safe(name: str) -> str:
    base = os.path.splitext(os.path.basename(name))[0] or name
    base = base.replace("‡", "ddag").replace("†", "dag")
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in base)


def _safe_map(item: str) -> str:
    """A file-name part for a --maps item: ``room.png@0.05@1:1:0`` -> ``room_0_05_1_1_0``."""
    from activeslam.evaluation import parse_map_spec

    spec = parse_map_spec(item)
    if spec.map == spec.text:
        return _safe(item)
    rest = spec.text[len(spec.map) + 1:]
    return _safe(spec.map) + "_" + "".join(c if c.isalnum() or c == "-" else "_" for c in rest)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from activeslam.evaluation import EvaluationError, check_inputs

    workdirs, maps, policies = _split(args.workdir), _split(args.maps), _split(args.policies)
    from activeslam.runs.config import ConfigError, parse_overrides

    try:
        names = _names(args.names)
        try:
            overrides = parse_overrides(args.overrides)
        except ConfigError as err:
            raise EvaluationError(str(err)) from None
        try:
            policy_seeds = [int(v) for v in _split(args.policy_seeds)]
        except ValueError:
            raise EvaluationError(f"--policy-seeds: expected comma-separated integers, got {args.policy_seeds!r}") from None
        if not policy_seeds or min(policy_seeds) < 0 or len(set(policy_seeds)) != len(policy_seeds):
            raise EvaluationError(f"--policy-seeds must be distinct integers >= 0, got {args.policy_seeds!r}")
        check_inputs(workdirs, maps, args.episodes, names, policies)
        if args.trajectories < 0:
            raise EvaluationError(f"--trajectories must be >= 0, got {args.trajectories}")
        if args.max_envs < 1:
            raise EvaluationError(f"--max-envs must be >= 1, got {args.max_envs}")
        if os.path.isdir(args.out):
            raise EvaluationError(f"--out {args.out} is a directory; give a file name such as results.json")
        if args.figures is not None and os.path.exists(args.figures) and not os.path.isdir(args.figures):
            raise EvaluationError(f"--figures {args.figures} exists and is not a directory")
        if args.video is not None and os.path.exists(args.video) and not os.path.isdir(args.video):
            raise EvaluationError(f"--video {args.video} exists and is not a directory")
        if args.video_every < 1:
            raise EvaluationError(f"--video-every must be >= 1, got {args.video_every}")
        if not 0 < args.video_fps <= 50:
            raise EvaluationError(f"--video-fps must be in (0, 50] (GIF frames last 20 ms at least), got {args.video_fps}")
    except EvaluationError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    from activeslam.evaluation import evaluate_workdirs, markdown_tables, write_results
    from activeslam.runs.checkpoints import CheckpointError

    print(f"evaluating {', '.join(workdirs + policies)} on {', '.join(maps)}: {args.episodes} episodes per seed, SLAM on")
    try:
        results = evaluate_workdirs(workdirs, maps, args.episodes, seed=args.seed, keep_trajectories=args.trajectories,
                                    names=names, max_envs=args.max_envs, overrides=overrides, policies=policies,
                                    policy_seeds=policy_seeds)
    except (CheckpointError, EvaluationError) as err:  # every checkpoint of a workdir unreadable (a corrupt newest one only warns)
        print(f"error: {err}", file=sys.stderr)
        return 2
    paths = write_results(results, args.out)
    print(markdown_tables(results))
    print(f"results in {paths['json']}, {paths['csv']} and {paths['markdown']}")
    if args.figures is not None:
        from activeslam.evaluation import parse_map_spec
        from activeslam.viz.figures import fig6_dopt, fig6_grid, fig7_grid, fig7_trajectory, save_figure

        # Fig. 7 loads its map again by name (activeslam.viz.figures), which knows no @RES / @X:Y:THETA.
        plain = [m for m in results["maps"] if parse_map_spec(m).map == m]
        written = [save_figure(fig6_grid(results), os.path.join(args.figures, "fig6.png"))]
        if args.trajectories > 0 and plain:
            written.append(save_figure(fig7_grid(results, maps=plain), os.path.join(args.figures, "fig7.png")))
        for m, entry in results["maps"].items():
            written.append(save_figure(fig6_dopt(results, m), os.path.join(args.figures, f"fig6_{_safe_map(m)}.png")))
            if args.trajectories > 0 and m not in plain:
                print(f"fig7: {m} skipped (a map with @RES or @X:Y:THETA); --video draws its episode")
            elif args.trajectories > 0:
                for agent in entry["agents"]:
                    path = os.path.join(args.figures, f"fig7_{_safe_map(m)}_{_safe(agent)}.png")
                    written.append(save_figure(fig7_trajectory(results, m, agent), path))
        print(f"figures in {args.figures}: {', '.join(os.path.basename(w) for w in written)}")
    if args.video is not None:
        from activeslam.evaluation import first_episodes
        from activeslam.viz.episode import save_episode_gif

        written = []
        for m, label, record in first_episodes(workdirs, maps, args.seed, names, every=args.video_every,
                                               overrides=overrides):
            path = os.path.join(args.video, f"{_safe_map(m)}_{_safe(label)}.gif")
            written.append(save_episode_gif(record, path, fps=args.video_fps))
        print(f"videos in {args.video}: {', '.join(os.path.basename(w) for w in written)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
