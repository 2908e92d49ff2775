"""Run the particle filter over a CARMEN log: ``python -m experiments.slam_log LOG --out DIR``.

Writes DIR/trajectory.tum (TUM format, one line per scan, the scan's own timestamp),
DIR/map.yaml + DIR/map.pgm (the best particle's grid, ROS map_server) and DIR/map.png,
and prints the SE(2)-aligned ATE of the filter and of dead reckoning against the logged
poses. The outputs appear all or nothing: DIR must be absent or empty (or --overwrite
given), and a failed run leaves it as it was.

The logs: 2-D lidar logs in CARMEN format from Radish, the Robotics Data Set Repository
(A. Howard and N. Roy, 2003, http://radish.sourceforge.net/), such as the Intel Research
Lab, ACES, MIT CSAIL and Freiburg building 079 logs; their "corrected" versions are also
distributed with the SLAM benchmark of the University of Freiburg (R. Kümmerle et al.,
"On measuring the accuracy of SLAM algorithms", Autonomous Robots 27(4), 2009). In a
corrected log the odometry equals the corrected poses, so dead reckoning is already exact:
corrupt it with --odom-noise to give the filter something to correct.

Bad input stops the run before the filter starts, with one line ``error: ...`` on stderr
(naming the file, and the line where there is one) and exit status 2: a missing,
truncated or malformed log, NaN or infinite poses or odometry, fewer than 2 beams or
scans, an out-of-range flag, an --out that is a file or a non-empty folder. Range
readings that are NaN, infinite, zero or negative are read as no-returns and counted.

Example (5 % translational and 5 % rotational noise, a 0.02 rad/m yaw bias)::

    python -m experiments.slam_log LOGS/intel-corrected.log.gz --out /tmp/intel \\
        --odom-noise 0.05 0.05 0.02
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from experiments.cli import ArgumentParser, add_proposal_flag


def _checked(convert, ok, need: str):
    """An argparse type: ``convert`` the text, refuse a value failing ``ok`` ("must be {need}")."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"must be {need}, got {text}")
        return value

    return parse


POSITIVE = _checked(float, lambda x: math.isfinite(x) and x > 0, "a positive number")
FRACTION = _checked(float, lambda x: 0 < x <= 1, "in (0, 1]")
DEGREES = _checked(float, lambda x: 0 < x <= 360, "in (0, 360] degrees")
FINITE = _checked(float, math.isfinite, "a finite number")


def _at_least(low: int):
    return _checked(int, lambda n: n >= low, f"an integer >= {low}")


def _parser() -> argparse.ArgumentParser:
    ap = ArgumentParser(
        prog="python -m experiments.slam_log",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("log", help="CARMEN log (plain or .gz) with FLASER lines")
    ap.add_argument("--out", default=None, help="output folder (trajectory.tum, map.yaml/pgm, map.png)")
    ap.add_argument("--overwrite", action="store_true", help="write into a non-empty --out (replacing the run's files)")
    ap.add_argument("--particles", type=_at_least(1), default=5)
    ap.add_argument(
        "--odom-noise",
        type=FINITE,
        nargs="+",
        default=None,
        metavar="X",
        help="corrupt the odometry: TRANS ROT BIAS (per metre, per radian, rad per metre; "
        "e.g. 0.05 0.05 0.02) or the 5 numbers of the world's odometry model",
    )
    ap.add_argument("--noise-seed", type=int, default=0, help="seed of the odometry corruption")
    ap.add_argument("--seed", type=int, default=0, help="seed of the filter")
    ap.add_argument("--resolution", type=POSITIVE, default=0.05, help="grid cell size (m)")
    ap.add_argument("--usable-range", type=POSITIVE, default=80.0,
                    help="longest reading used (m; default %(default)s, gmapping's maxUrange; the log's no-return "
                    "value caps it)")
    ap.add_argument(
        "--resample-threshold",
        type=FRACTION,
        default=0.5,
        help="resample when N_eff < this x particles (gmapping 0.5; the paper and the env 0.25)",
    )
    ap.add_argument(
        "--motion-noise",
        type=_checked(float, lambda x: math.isfinite(x) and x >= 0, "a number >= 0"),
        default=0.05,
        help="motion-model noise srr = srt = str = stt (default 0.05; gmapping's ROS defaults are 0.1 0.2 0.1 0.2)",
    )
    ap.add_argument("--matcher-iters", type=_at_least(0), default=18, help="hill-climbing iterations (6 poses each)")
    ap.add_argument("--free-samples", type=_at_least(0), default=16, help="free-space samples per beam")
    add_proposal_flag(ap)
    ap.add_argument("--fov", type=DEGREES, default=None, help="laser field of view (degrees; default: the log's PARAM or 180)")
    ap.add_argument("--max-scans", type=_at_least(2), default=None, help="use only the first scans")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    return ap


def _draw_map(folder: Path, summary: dict, result, logged: np.ndarray) -> None:
    """map.png: the best particle's grid with the filter's, the logged and the dead-reckoned paths."""
    from activeslam.slam.offline import best_particle
    from activeslam.viz.maps import plot_map_and_trajectory

    plot_map_and_trajectory(
        folder / "map.png",
        np.asarray(result.state.counts[best_particle(result.state)]),
        np.asarray(result.state.origin),
        summary["resolution"],
        result.mu,
        reference=logged,
        dead_reckoning=result.dead_reckoning,
        resampled=result.resampled,
        title=f"{Path(summary['log']).name}: ATE {summary['ate_filter']['rmse']:.3f} m "
        f"(dead reckoning {summary['ate_dead_reckoning']['rmse']:.2f} m)",
    )


def main(argv: list[str] | None = None) -> dict:
    """Parse the flags, run the filter over the log, write and print the results.

    Returns the summary of ``activeslam.slam.offline.run_carmen_log``. Bad input ends the
    run as argparse's own errors do: one line ``error: ...`` on stderr, ``SystemExit(2)``.
    """
    ap = _parser()
    args = ap.parse_args(argv)
    if args.odom_noise is not None:
        if len(args.odom_noise) not in (3, 5):
            ap.error("--odom-noise takes 3 numbers (TRANS ROT BIAS) or 5")
        if min(args.odom_noise[:-1]) < 0:  # the last number, the yaw bias, may be negative
            ap.error(f"--odom-noise: the noise levels must be >= 0, got {args.odom_noise}")

    from activeslam.slam.carmen import CarmenError
    from activeslam.slam.offline import run_carmen_log
    from activeslam.slam.types import SLAMConfig

    config = SLAMConfig(
        n_particles=args.particles,
        resolution=args.resolution,
        matcher_iters=args.matcher_iters,
        n_free_samples=args.free_samples,
        proposal=args.proposal,
    )
    try:
        summary, _, _ = run_carmen_log(
            args.log,
            args.out,
            config=config,
            odom_noise=args.odom_noise,
            noise_seed=args.noise_seed,
            seed=args.seed,
            usable_range=args.usable_range,
            resample_threshold=args.resample_threshold,
            motion_noise=args.motion_noise,
            fov=None if args.fov is None else math.radians(args.fov),
            max_scans=args.max_scans,
            overwrite=args.overwrite,
            extra_outputs=_draw_map,
            return_result=True,
        )
    except (CarmenError, OSError) as e:  # the log, or --out (the messages name the file)
        ap.exit(2, f"error: {e}\n")
    if args.json:
        print(json.dumps(summary, indent=2))
        return summary
    f, d = summary["ate_filter"], summary["ate_dead_reckoning"]
    print(
        f"{summary['log']}: {summary['scans']} scans x {summary['beams']} beams, {summary['particles']} particles, "
        f"grid {summary['map_shape'][0]}x{summary['map_shape'][1]} at {summary['resolution']} m"
    )
    print(f"  filter          ATE {f['rmse']:.3f} m RMSE (max {f['max']:.3f} m, rotation {math.degrees(f['rot_rmse']):.2f} deg)")
    print(f"  dead reckoning  ATE {d['rmse']:.3f} m RMSE (max {d['max']:.3f} m, rotation {math.degrees(d['rot_rmse']):.2f} deg)")
    print(
        f"  {summary['resamples']} resamplings; {summary['seconds']:.1f} s ({summary['scans_per_s']:.0f} scans/s), "
        f"compile {summary['compile_seconds']:.1f} s"
    )
    if summary["invalid_ranges"]:
        print(f"  note: {summary['invalid_ranges']} range readings NaN, infinite or <= 0, read as no-returns")
    if summary["odometry_equals_poses"]:
        print(
            "  note: dead reckoning ATE is 0: this log's odometry equals its corrected poses; "
            "pass --odom-noise TRANS ROT BIAS (e.g. 0.05 0.05 0.02) to corrupt it"
        )
    if args.out:
        print(f"  wrote {args.out}/trajectory.tum, map.yaml, map.pgm, map.png")
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
