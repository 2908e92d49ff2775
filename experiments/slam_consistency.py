"""Is the filter's Σ pose uncertainty? ``python -m experiments.slam_consistency [--docs]``.

Drives the reactive heuristic with the particle filter on, in each map, under gmapping's
update schedule (the default: an update every 1 m or 0.5 rad) and under an update at every
decision, and reports per map and schedule: the NEES of the filter's mean pose, Spearman's
rank correlation between D-opt and the squared position error (95 % interval, bootstrap
over episodes; "held" when it excludes zero), the 5/50/95 % percentiles of D-opt and the
fraction of decisions where R_aug's term tanh(0.01 / D-opt) (Eq. 12) exceeds 0.99, and
how many episodes closed a loop and resampled at the loop-closing update (the first update
back within 1 m of the start after having been 3 m away). ``--schedule`` runs one schedule
only; ``--proposal gaussian`` draws the matched particles from a Gaussian fit of the scan
likelihood (docs/SLAM.md) and writes its own section; so does ``--set SCOPE.FIELD=VALUE``,
which changes a filter, world or task-shape parameter of every run (as on train: e.g.
``config.slam_particles=30``, gmapping's default particle count, or
``filter.resample_threshold=0.5``).

Writes the tables as a section of ``runs/benchmarks/SLAM.md`` (``--out``), or of the
project's docs/SLAM.md with ``--docs``.
"""

from __future__ import annotations

import pathlib
import re
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser, add_proposal_flag

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "SLAM.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "SLAM.md"


def section_name(proposal: str, overrides: dict) -> str:
    """The Markdown section a run writes: ``slam-consistency``, ``-gaussian`` for that proposal,
    then each ``--set`` setting (``slam-consistency-filter.resample_threshold-0.5``)."""
    parts = ["slam-consistency"] + ([] if proposal == "mode" else [proposal])
    parts += [f"{k}-{re.sub(r'[^A-Za-z0-9_.]+', '_', str(v))}" for k, v in sorted(overrides.items())]
    return "-".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m experiments.slam_consistency", description=__doc__)
    parser.add_argument("--maps", default="env1,env2,env3", help="comma-separated built-in maps (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=64, help="heuristic episodes per map and schedule (default 64)")
    parser.add_argument("--steps", type=int, default=500, help="decisions per episode (default 500)")
    parser.add_argument("--percentile-episodes", type=int, default=10,
                        help="the first N episodes give the D-opt percentiles (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    parser.add_argument("--schedule", choices=("both", "gmapping", "every"), default="both",
                        help="gmapping's (1 m / 0.5 rad), an update at every decision, or both (default)")
    add_proposal_flag(parser)
    parser.add_argument("--set", action="append", default=None, metavar="SCOPE.FIELD=VALUE", dest="overrides",
                        help="set a filter, world or task-shape parameter of every run (filter.FIELD=V, env.FIELD=V, "
                        "config.FIELD=V as on train; e.g. filter.resample_threshold=0.5 or config.slam_particles=30); "
                        "repeatable; the tables then go to a section of their own, named after the settings")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/SLAM.md instead")
    args = parser.parse_args(argv)
    maps = [m for m in args.maps.split(",") if m]
    if not maps:
        parser.error("--maps names no map")
    if args.episodes < 2 or args.steps < 2 or args.percentile_episodes < 1:
        parser.error("--episodes and --steps must be >= 2, --percentile-episodes >= 1")

    from activeslam.bench.slam_consistency import EVERY_DECISION, consistency, heuristic_runs, markdown
    from activeslam.runs.config import ConfigError, parse_overrides, split_overrides
    from activeslam.runs.machine import machine_info

    try:
        overrides = parse_overrides(args.overrides)
    except ConfigError as err:
        parser.error(str(err))
    if "config.slam_proposal" in overrides:
        parser.error("--set config.slam_proposal: use --proposal")
    for field in ("linear_update", "angular_update", "temporal_update"):
        if f"filter.{field}" in overrides:
            parser.error(f"--set filter.{field}: the update schedules are --schedule's")
    static_set, params_set = split_overrides(overrides)

    schedules = [("1 m / 0.5 rad", {}), ("every decision", EVERY_DECISION)]
    schedules = {"both": schedules, "gmapping": schedules[:1], "every": schedules[1:]}[args.schedule]
    static = {**static_set, "slam_proposal": args.proposal}
    rows = []
    for map_name in maps:
        for schedule, schedule_set in schedules:
            runs = heuristic_runs(map_name, args.episodes, args.steps, args.seed, static=static,
                                  **{**params_set, **schedule_set})
            row = {"map": map_name, "schedule": schedule, **consistency(runs, args.percentile_episodes)}
            rows.append(row)
            print(f"{map_name} {schedule}: NEES median {row['nees_median']:.3g}, Spearman {row['spearman']:.2f} "
                  f"[{row['spearman_lo']:.2f}, {row['spearman_hi']:.2f}], D-opt median {row['d_opt_p50']:.2e}, "
                  f"tanh > 0.99 on {100 * row['tanh_above_099']:.0f} %, resampled at {row['loop_resampled']} of "
                  f"{row['loops']} loop closures", flush=True)
    command = "python -m experiments.slam_consistency " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(rows, machine_info(), command.strip())
    path = DOC if args.docs else pathlib.Path(args.out)
    write_section(section_name(args.proposal, overrides), text, path)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
