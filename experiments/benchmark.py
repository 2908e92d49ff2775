"""Benchmarks: ``python -m experiments.benchmark env [--quick] [--no-write]``.

Prints a table and writes it into docs/BENCHMARKS.md (its own section, replaced in place),
with the machine it ran on.
"""

from __future__ import annotations

import argparse
import datetime
import pathlib
import re
import sys

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "BENCHMARKS.md"


def env_section(rows: list[dict], machine: str, command: str) -> str:
    numpy_rate = next(r["steps_per_s"] for r in rows if r["impl"] == "numpy")
    lines = [
        "| world | coverage | N envs | compile (s) | env-steps/s | × NumPy |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        impl = "JAX (jit, vmap, scan)" if r["impl"] == "jax" else "NumPy, one env"
        lines.append(
            f"| {impl} | {'on' if r['coverage'] else 'off'} | {r['n_envs']:,} | {r['compile_s']:.2f} | "
            f"{r['steps_per_s']:,.0f} | {r['steps_per_s'] / numpy_rate:,.1f} |"
        )
    best = max(r["steps_per_s"] for r in rows if r["impl"] == "jax" and not r["coverage"])
    return "\n".join(
        [
            "## World (env)",
            "",
            f"Command: `{command}`  ",
            f"Machine: {machine}  ",
            f"Date: {datetime.date.today().isoformat()}",
            "",
            "One env-step = one decision of one environment: 1 s of unicycle motion checked at 10",
            "substeps for collision, a 100-beam lidar scan (noise, rounding, clipping), noisy",
            "odometry, the R_F reward and the auto-reset; with coverage on, also the visibility-fan",
            "update of the swept cells. Random actions; the NumPy world does the same on one",
            "environment (exact cell-by-cell ray marching).",
            "",
            *lines,
            "",
            f"Best world-only rate: {best:,.0f} env-steps/s.",
        ]
    )


def raycast_section(rows: list[dict], machine: str, command: str) -> str:
    lines = [
        "| map | vs grid traversal: ≤ 2 cm | ≤ 5 cm | vs true walls: median | ≤ 5 cm | raster limit: ≤ 5 cm | raster limit, plain lattice |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['map']} | {100 * r['grid_2cm']:.2f} % | {100 * r['grid_5cm']:.2f} % | {100 * r['walls_median_m']:.2f} cm | "
            f"{100 * r['walls_5cm']:.2f} % | {100 * r['raster_walls_5cm']:.2f} % | {100 * r['lattice_walls_5cm']:.2f} % |"
        )
    return "\n".join(
        [
            "## Ray-casting accuracy",
            "",
            f"Command: `{command}`  ",
            f"Machine: {machine}  ",
            f"Date: {datetime.date.today().isoformat()}",
            "",
            "Noise-free 100-beam scans from 300 random poses per world (uniform over the reachable",
            "free space with ≥ 0.2 m clearance), against the exact cell-by-cell traversal of the",
            "same 5 cm grid and against exact ray casting on the true walls. The raster limit is",
            "the exact grid traversal against the walls; the last column is the same limit for the",
            "world rasterised on the plain resolution lattice, without face alignment.",
            "",
            *lines,
        ]
    )


def slam_section(rows: list[dict], world_rows: list[dict] | None, machine: str, command: str) -> str:
    lines = [
        "| N envs | particles | beams | cells | matcher iters | SLAM grid | compile (s) | SLAM env-steps/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        h, w = r["map_shape"]
        lines.append(
            f"| {r['n_envs']:,} | {r['particles']} | {r['beams']} | {r['resolution']} m | {r['matcher_iters']} | "
            f"{h}×{w} | {r['compile_s']:.2f} | {r['steps_per_s']:,.0f} |"
        )
    best = max(rows, key=lambda r: r["steps_per_s"])
    out = [
        "## SLAM (world + particle filter)",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}  ",
        f"Date: {datetime.date.today().isoformat()}",
        "",
        "One SLAM env-step = one world step (the reactive heuristic's action) plus one full filter",
        "step for that environment: gmapping's motion model on every particle, the hill-climbing",
        "scan matcher with its whole iteration budget, weights, resampling when due, Σ and the",
        "criteria, and the map update. gmapping (C++, 5 particles) processes about 130 scans/s",
        "on one core (docs: reference/anchors.md).",
        "",
        *lines,
        "",
        f"Best: {best['steps_per_s']:,.0f} SLAM env-steps/s at N = {best['n_envs']:,}.",
    ]
    if world_rows:
        world = max(r["steps_per_s"] for r in world_rows if r["impl"] == "jax" and not r["coverage"])
        out.append(f"Beside it, the world alone (same run, coverage off): {world:,.0f} env-steps/s.")
    return "\n".join(out)


def write_section(name: str, text: str) -> None:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    block = f"{start}\n{text}\n{end}"
    doc = DOC.read_text() if DOC.exists() else "# Benchmarks\n\nEvery figure here comes from `python -m experiments.benchmark`.\n"
    if start in doc:
        doc = re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: block, doc, flags=re.S)
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(doc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.benchmark", description=__doc__)
    parser.add_argument("what", choices=["env", "raycast", "slam"], help="which benchmark to run")
    parser.add_argument("--map", default="env1", help="built-in map name (default env1)")
    parser.add_argument("--quick", action="store_true", help="small sizes, few steps (a smoke test)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/BENCHMARKS.md alone")
    args = parser.parse_args(argv)

    from activeslam.benchmarks import benchmark_env, machine_info, raycast_accuracy

    command = "python -m experiments.benchmark " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.what == "env":
        if args.quick:
            rows = benchmark_env(args.map, sizes=(1, 64), coverage_sizes=(1,), steps=5, coverage_steps=2, repeats=1, numpy_steps=20)
        else:
            rows = benchmark_env(args.map)
        text = env_section(rows, machine_info(), command)
    elif args.what == "slam":
        from activeslam.slam.benchmark import benchmark_slam

        if args.quick:
            rows, world = benchmark_slam((1,), args.map, steps=2, repeats=1), None
        else:
            rows = benchmark_slam((1, 16, 256), args.map, steps=10)
            world = benchmark_env(args.map, sizes=(4096,), coverage_sizes=(), numpy_steps=50)
        text = slam_section(rows, world, machine_info(), command)
    elif args.what == "raycast":
        text = raycast_section(raycast_accuracy(n_poses=30 if args.quick else 300), machine_info(), command)
    print(text)
    if not args.no_write and not args.quick:
        write_section(args.what, text)
        print(f"\nwritten to {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
