"""Run the particle filter over a CARMEN log: ``python -m experiments.slam_log LOG --out DIR``.

Writes DIR/trajectory.tum (TUM format, one line per scan, the scan's own timestamp),
DIR/map.yaml + DIR/map.pgm (the best particle's grid, ROS map_server) and DIR/map.png,
and prints the SE(2)-aligned ATE of the filter and of dead reckoning against the logged
poses. Example (the Done-when check of the SLAM issue)::

    python -m experiments.slam_log LOGS/intel-corrected.log.gz --out /tmp/intel \
        --odom-noise 0.05 0.05 0.02
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m experiments.slam_log", description=__doc__.split("\n")[0])
    ap.add_argument("log", help="CARMEN log (plain or .gz) with FLASER lines")
    ap.add_argument("--out", default=None, help="output folder (trajectory.tum, map.yaml/pgm, map.png)")
    ap.add_argument("--particles", type=int, default=5)
    ap.add_argument(
        "--odom-noise",
        type=float,
        nargs="+",
        default=None,
        metavar="X",
        help="corrupt the odometry: TRANS ROT BIAS (per metre, per radian, rad per metre; "
        "e.g. 0.05 0.05 0.02) or the 5 numbers of the world's odometry model",
    )
    ap.add_argument("--noise-seed", type=int, default=0, help="seed of the odometry corruption")
    ap.add_argument("--seed", type=int, default=0, help="seed of the filter")
    ap.add_argument("--resolution", type=float, default=0.05, help="grid cell size (m)")
    ap.add_argument("--usable-range", type=float, default=30.0, help="longest reading used (m)")
    ap.add_argument(
        "--resample-threshold", type=float, default=0.5, help="resample when N_eff < this x particles (gmapping 0.5; the paper and the env 0.25)"
    )
    ap.add_argument("--matcher-iters", type=int, default=18, help="hill-climbing iterations (6 poses each)")
    ap.add_argument("--free-samples", type=int, default=16, help="free-space samples per beam")
    ap.add_argument("--fov", type=float, default=None, help="laser field of view (degrees; default: the log's PARAM or 180)")
    ap.add_argument("--max-scans", type=int, default=None)
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)

    from activeslam.slam.offline import run_carmen_log
    from activeslam.slam.types import SLAMConfig

    if args.odom_noise is not None and len(args.odom_noise) not in (3, 5):
        ap.error("--odom-noise takes 3 numbers (TRANS ROT BIAS) or 5")
    config = SLAMConfig(
        n_particles=args.particles,
        resolution=args.resolution,
        matcher_iters=args.matcher_iters,
        n_free_samples=args.free_samples,
    )
    summary = run_carmen_log(
        args.log,
        args.out,
        config=config,
        odom_noise=args.odom_noise,
        noise_seed=args.noise_seed,
        seed=args.seed,
        usable_range=args.usable_range,
        resample_threshold=args.resample_threshold,
        fov=None if args.fov is None else math.radians(args.fov),
        max_scans=args.max_scans,
        return_result=True,
    )
    summary, result, logged = summary
    if args.out:
        from pathlib import Path

        from activeslam.slam.offline import best_particle
        from activeslam.viz.maps import plot_map_and_trajectory

        plot_map_and_trajectory(
            Path(args.out) / "map.png",
            np.asarray(result.state.counts[best_particle(result.state)]),
            np.asarray(result.state.origin),
            summary["resolution"],
            result.mu,
            reference=logged,
            dead_reckoning=result.dead_reckoning,
            resampled=result.resampled,
            title=f"{Path(args.log).name}: ATE {summary['ate_filter']['rmse']:.3f} m "
            f"(dead reckoning {summary['ate_dead_reckoning']['rmse']:.2f} m)",
        )
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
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
        if args.out:
            print(f"  wrote {args.out}/trajectory.tum, map.yaml, map.pgm, map.png")
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
