"""The filter on the Radish CARMEN logs: ``python -m experiments.real_logs LOG_DIR [--docs]``.

For each of ``intel``, ``aces``, ``csail`` and ``freiburg-079`` found in LOG_DIR (as
``NAME-corrected.log.gz``), corrupts the odometry by 5 % translational and 5 % rotational
noise plus a 0.02 rad/m yaw bias under each noise seed, runs the filter (5 particles, 0.05 m
cells, the offline runner's defaults, as ``python -m experiments.slam_log``) and reports the
median and worst ATE over the seeds, dead reckoning's, and the throughput. Writes the table
as a section of ``runs/benchmarks/SLAM.md`` (``--out``), or of docs/SLAM.md with ``--docs``.
"""

from __future__ import annotations

import pathlib
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "SLAM.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "SLAM.md"


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m experiments.real_logs", description=__doc__)
    parser.add_argument("log_dir", help="folder holding the NAME-corrected.log.gz files")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="odometry-corruption seeds (default %(default)s)")
    parser.add_argument("--particles", type=int, default=5, help="particles (default 5)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/SLAM.md instead")
    args = parser.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        parser.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
    if not seeds or args.particles < 1:
        parser.error("--seeds needs at least one seed and --particles at least 1")
    if not pathlib.Path(args.log_dir).is_dir():
        parser.error(f"{args.log_dir}: not a folder")

    from activeslam.bench.real_logs import LOGS, log_path, markdown, real_log_table
    from activeslam.runs.machine import machine_info

    if not any(log_path(args.log_dir, name).exists() for name in LOGS):
        parser.error(f"{args.log_dir} holds none of " + ", ".join(f"{n}-corrected.log.gz" for n in LOGS))
    machine = machine_info()

    def on_run(name, seed, summary):
        print(f"{name} noise seed {seed}: ATE {summary['ate_filter']['rmse']:.3f} m, dead reckoning "
              f"{summary['ate_dead_reckoning']['rmse']:.2f} m, {summary['scans_per_s']:.0f} scans/s", flush=True)

    rows = real_log_table(args.log_dir, seeds, args.particles, on_run=on_run)
    command = "python -m experiments.real_logs LOG_DIR " + " ".join(
        a for a in (argv if argv is not None else sys.argv[1:]) if a != args.log_dir)
    per_seed = "; ".join(f"{r['log']} " + " / ".join(f"{a:.3f}" for a in r["ate"]) for r in rows)
    text = "\n".join([
        f"Command: `{command.strip()}`. Machine: {machine}. Noise seeds {', '.join(map(str, seeds))}; "
        f"{args.particles} particles; filter seed 0.",
        "",
        markdown(rows),
        "",
        f"ATE per noise seed (m): {per_seed}.",
    ])
    path = DOC if args.docs else pathlib.Path(args.out)
    write_section("real-logs", text, path)
    print(text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
