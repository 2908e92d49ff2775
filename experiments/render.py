"""One greedy episode of a trained agent as an animated GIF: ``python -m experiments.render WORKDIR [flags]``.

::

    python -m experiments.render runs/d3qn --map env2 --out d3qn_env2.gif

loads the workdir's latest checkpoint, runs one greedy episode with the particle filter on
(the same episode as ``python -m experiments.evaluate``'s episode ``--episode`` of that run
with the same ``--seed``) and draws it decision by decision: the true map with the robot,
its scan and trajectory beside the best particle's map with every particle, the filter's
mean trajectory and its 95 % xy ellipse. The library behind it is
:func:`activeslam.evaluation.record_episode` and :mod:`activeslam.viz.episode`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from activeslam.evaluation import MAP_SPEC_HELP
from activeslam.viz.episode import DEFAULT_EVERY, DEFAULT_FPS
from experiments.cli import ArgumentParser


def parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m experiments.render",
        description="Draw one greedy episode of a trained agent with the particle-filter SLAM on as an animated "
        "GIF: the true map, trajectory and robot beside the best particle's map, the particles, the estimated "
        "trajectory and the 95 % ellipse of the filter's covariance.",
    )
    a = p.add_argument
    a("workdir", metavar="WORKDIR", help="a training workdir of python -m experiments.train")
    a("--map", default=None, help=f"the map, {MAP_SPEC_HELP} (default: the run's training map, with its "
      "resolution, threshold and start pose)")
    a("--out", default=None, help="the GIF to write (default WORKDIR/episode_<map>_run<R>.gif)")
    a("--run", type=int, default=0, help="which trained run of the workdir (0-based: agent-major, then seed; default 0)")
    a("--seed", type=int, default=0, help="evaluation seed (as on evaluate: resets, sensor noise, the filter; default 0)")
    a("--episode", type=int, default=0, help="episode index under that seed (as on evaluate; default 0)")
    a("--steps", type=int, default=None, help="stop after this many decisions (default: the env's limit, 500)")
    a("--every", type=int, default=DEFAULT_EVERY, help="decisions per frame, the last one always drawn (default %(default)s)")
    a("--fps", type=float, default=DEFAULT_FPS, help="frames per second of the GIF (default %(default)s)")
    a("--ellipse-scale", type=float, default=1.0, help="draw the 95 %% ellipse this many times its true size (default 1)")
    a("--set", action="append", default=None, metavar="SCOPE.FIELD=VALUE", dest="overrides",
      help="a world, reward, filter or task-shape parameter of the evaluation env on top of the run's own (as "
      "on evaluate); repeatable")
    return p


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in os.path.splitext(os.path.basename(name))[0])


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from activeslam.evaluation import EvaluationError, check_workdir, load_grid
    from activeslam.runs.checkpoints import CheckpointError
    from activeslam.runs.config import ConfigError, parse_overrides

    try:
        check_workdir(args.workdir, "WORKDIR")
        if args.out is not None and not args.out.lower().endswith(".gif"):
            raise EvaluationError(f"--out {args.out}: the animation is written as a GIF; give a name ending in .gif")
        if args.out is not None and os.path.isdir(args.out):
            raise EvaluationError(f"--out {args.out} is a directory; give a file name such as episode.gif")
        if args.every < 1:
            raise EvaluationError(f"--every must be >= 1, got {args.every}")
        if not (math.isfinite(args.fps) and 0 < args.fps <= 50):
            raise EvaluationError(f"--fps must be in (0, 50] (GIF frames last at least 20 ms), got {args.fps}")
        if args.steps is not None and args.steps < 1:
            raise EvaluationError(f"--steps must be >= 1, got {args.steps}")
        if args.episode < 0:
            raise EvaluationError(f"--episode must be >= 0, got {args.episode}")
        if not (math.isfinite(args.ellipse_scale) and args.ellipse_scale > 0):
            raise EvaluationError(f"--ellipse-scale must be a number > 0, got {args.ellipse_scale}")
        try:
            overrides = parse_overrides(args.overrides)
        except ConfigError as err:
            raise EvaluationError(str(err)) from None
        if args.map is not None:
            load_grid(args.map, "--map")
        from activeslam.evaluation import record_episode
        from activeslam.runs.checkpoints import load_policy

        t0 = time.perf_counter()
        policy = load_policy(args.workdir)
        record = record_episode(policy, args.map, run=args.run, seed=args.seed, episode=args.episode,
                                every=args.every, max_steps=args.steps, overrides=overrides)
    except (EvaluationError, CheckpointError) as err:  # every checkpoint unreadable (a corrupt newest one warns)
        print(f"error: {err}", file=sys.stderr)
        return 2
    from activeslam.viz.episode import frame_size, save_episode_gif

    t1 = time.perf_counter()
    out = args.out or os.path.join(args.workdir, f"episode_{_safe(record.map_name)}_run{args.run}.gif")
    save_episode_gif(record, out, fps=args.fps, ellipse_scale=args.ellipse_scale)
    t2 = time.perf_counter()
    h, w = frame_size(record)
    end = "collision" if record.collision else "success" if record.success else "no collision"
    print(f"{record.map_name}: {record.agent} seed {record.train_seed}, episode {record.episode} (evaluation seed "
          f"{record.seed}): {record.steps} decisions ({end}), R_F {record.extrinsic_return:.1f}, coverage "
          f"{100 * record.coverage[-1]:.0f} %, {int(record.resampled.sum())} resamplings")
    print(f"{out}: {len(record.frame_steps)} frames of {w} x {h} px, {os.path.getsize(out) / 1e6:.1f} MB "
          f"(rollout {t1 - t0:.1f} s, drawing {t2 - t1:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
