"""The filter on the Radish CARMEN logs: ``python -m experiments.real_logs LOG_DIR [--docs]``.

For each of ``intel``, ``aces``, ``csail`` and ``freiburg-079`` found in LOG_DIR (as
``NAME-corrected.log.gz``), corrupts the odometry by 5 % translational and 5 % rotational
noise plus a 0.02 rad/m yaw bias under each noise seed, runs the filter (5 particles, 0.05 m
cells, the offline runner's defaults, as ``python -m experiments.slam_log``) and reports the
median and worst ATE over the seeds, dead reckoning's, and the throughput. Writes the table
as a section of ``runs/benchmarks/SLAM.md`` (``--out``), or of docs/SLAM.md with ``--docs``.

``--corruption TRANS ROT BIAS`` sets the odometry corruption (default 0.05 0.05 0.02).
``--split-bias`` also runs the filter under the corruption's two parts alone, the random
noise (TRANS ROT 0) and the yaw bias (0 0 BIAS), and writes a second table (section
``real-logs-bias``): which part of the corruption a log fails on. ``--proposal gaussian``
draws the matched particles from a Gaussian fit of the scan likelihood (docs/SLAM.md) and
writes its tables to their own sections (``real-logs-gaussian``, ``real-logs-bias-gaussian``).
"""

from __future__ import annotations

import math
import pathlib
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser, add_proposal_flag

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "SLAM.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "SLAM.md"


def _slashed(corruption) -> str:
    """``0.05 / 0.05 / 0.02``: a corruption as the tables' captions write it."""
    return " / ".join(f"{c:g}" for c in corruption)


def section_suffix(proposal: str, particles: int, corruption: tuple, usable_range: float | None) -> str:
    """What a run's section names add to ``real-logs``: each setting that is not the default
    (``-gaussian-particles-30``), so that such a run never writes over the defaults' tables."""
    from activeslam.bench.real_logs import CORRUPTION

    suffix = "" if proposal == "mode" else f"-{proposal}"
    suffix += "" if particles == 5 else f"-particles-{particles}"
    suffix += "" if tuple(corruption) == tuple(CORRUPTION) else "-corruption-" + "-".join(f"{c:g}" for c in corruption)
    return suffix + ("" if usable_range is None else f"-usable-range-{usable_range:g}")


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m experiments.real_logs", description=__doc__)
    parser.add_argument("log_dir", help="folder holding the NAME-corrected.log.gz files")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="odometry-corruption seeds (default %(default)s)")
    parser.add_argument("--particles", type=int, default=5, help="particles (default 5)")
    parser.add_argument("--corruption", type=float, nargs=3, metavar=("TRANS", "ROT", "BIAS"), default=None,
                        help="odometry corruption: noise per metre, per radian, yaw bias in rad per metre "
                        "(default 0.05 0.05 0.02)")
    parser.add_argument("--usable-range", type=float, default=None, metavar="M",
                        help="longest reading used (m; default: gmapping's maxUrange, 80, capped by each log's no-return "
                        "value)")
    add_proposal_flag(parser)
    parser.add_argument("--split-bias", action="store_true", help="also run the noise alone and the bias alone "
                        "(three times the runs) and write their table")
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
    if args.corruption is not None and not all(math.isfinite(c) and c >= 0 for c in args.corruption):
        parser.error(f"--corruption needs three finite numbers >= 0, got {args.corruption}")
    if args.usable_range is not None and not (math.isfinite(args.usable_range) and args.usable_range > 0):
        parser.error(f"--usable-range must be a positive number of metres, got {args.usable_range}")
    if not pathlib.Path(args.log_dir).is_dir():
        parser.error(f"{args.log_dir}: not a folder")

    from activeslam.bench.real_logs import (
        CORRUPTION,
        LOGS,
        bias_markdown,
        bias_split,
        log_path,
        markdown,
        real_log_table,
    )
    from activeslam.runs.machine import machine_info

    if not any(log_path(args.log_dir, name).exists() for name in LOGS):
        parser.error(f"{args.log_dir} holds none of " + ", ".join(f"{n}-corrected.log.gz" for n in LOGS))
    machine = machine_info()

    def on_run(name, seed, summary):
        print(f"{name} noise seed {seed}: ATE {summary['ate_filter']['rmse']:.3f} m, dead reckoning "
              f"{summary['ate_dead_reckoning']['rmse']:.2f} m, {summary['scans_per_s']:.0f} scans/s", flush=True)

    corruption = tuple(args.corruption) if args.corruption is not None else CORRUPTION
    rows = real_log_table(args.log_dir, seeds, args.particles, corruption=corruption, usable_range=args.usable_range,
                          proposal=args.proposal, on_run=on_run)
    suffix = section_suffix(args.proposal, args.particles, corruption, args.usable_range)
    proposal_note = "" if args.proposal == "mode" else f"; proposal {args.proposal}"
    command = "python -m experiments.real_logs LOG_DIR " + " ".join(
        a for a in (argv if argv is not None else sys.argv[1:]) if a != args.log_dir)
    per_seed = "; ".join(f"{r['log']} " + " / ".join(f"{a:.3f}" for a in r["ate"]) for r in rows)
    text = "\n".join([
        f"Command: `{command.strip()}`. Machine: {machine}. Corruption {_slashed(corruption)} "
        f"(translation, rotation, yaw bias); noise seeds {', '.join(map(str, seeds))}; {args.particles} particles; "
        f"filter seed 0{proposal_note}.",
        "",
        markdown(rows),
        "",
        f"ATE per noise seed (m): {per_seed}.",
    ])
    path = DOC if args.docs else pathlib.Path(args.out)
    write_section("real-logs" + suffix, text, path)
    print(text)
    if args.split_bias:
        parts = bias_split(corruption)
        tables = {"both": rows}
        for name in ("noise only", "bias only"):
            tables[name] = real_log_table(args.log_dir, seeds, args.particles, corruption=parts[name],
                                          usable_range=args.usable_range, proposal=args.proposal, on_run=on_run)
        split = "\n".join([
            f"Command: `{command.strip()}`. Machine: {machine}. Columns: the corruption {_slashed(parts['both'])}, "
            f"its noise alone ({_slashed(parts['noise only'])}), its yaw bias alone ({_slashed(parts['bias only'])}); "
            f"noise seeds {', '.join(map(str, seeds))}; {args.particles} particles; filter seed 0{proposal_note}.",
            "",
            bias_markdown(tables),
        ])
        write_section("real-logs-bias" + suffix, split, path)
        print(split)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
