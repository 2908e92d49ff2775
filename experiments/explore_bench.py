"""The exploration benchmark: ``python -m experiments.explore_bench [--docs]``.

Runs every policy (random, the reactive heuristic, nearest-frontier and the TOED planner by
default) with the particle filter on, under one decision budget rule, on the map suites:
the built-in env1-env3 and held-out procedural mazes and rooms-and-corridors (seeds
disjoint from any training seed; from env1's size up to 30 x 25 m). Reports per suite and
policy: success (coverage > 95 %), the area under the coverage curve, decisions to 90 % and
95 % coverage, collisions, distance driven, the ATE of the filter's mean, the map accuracy
of the best particle's map and the median D-opt, each with a 95 % bootstrap interval (by
map, then by episode), and every policy's paired difference against the heuristic.

Writes ``runs/benchmarks/EXPLORATION.md`` (``--out``) with a coverage figure beside it and
the raw results as JSON, or the project's docs/EXPLORATION.md with ``--docs``.
"""

from __future__ import annotations

import json
import pathlib
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "EXPLORATION.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "EXPLORATION.md"
HEADER = """# Exploration benchmark

Every figure here comes from `python -m experiments.explore_bench`; the policies are in
`activeslam/policies/`, the suites in `activeslam/world/suites.py`, the metrics in
`activeslam/exploration/metrics.py`.
"""


def main(argv: list[str] | None = None) -> int:
    from activeslam.policies.base import POLICY_NAMES
    from activeslam.world.suites import SUITES

    parser = ArgumentParser(prog="python -m experiments.explore_bench", description=__doc__)
    parser.add_argument("--policies", default=",".join(POLICY_NAMES),
                        help=f"comma-separated policies of {', '.join(POLICY_NAMES)} (default %(default)s)")
    parser.add_argument("--suites", default=",".join(SUITES),
                        help=f"comma-separated suites of {', '.join(SUITES)} (default %(default)s)")
    parser.add_argument("--n-maps", type=int, default=20, help="maps per procedural suite (default 20)")
    parser.add_argument("--take", type=int, default=None,
                        help="run only the first N maps of each procedural suite (its smallest; default all)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per map and policy (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/EXPLORATION.md instead")
    args = parser.parse_args(argv)
    policies = [p for p in args.policies.split(",") if p]
    suites = [s for s in args.suites.split(",") if s]
    bad = [p for p in policies if p not in POLICY_NAMES] + [s for s in suites if s not in SUITES]
    if bad or not policies or not suites:
        parser.error(f"unknown or no policies/suites {bad}: policies are {', '.join(POLICY_NAMES)}; suites "
                     f"{', '.join(SUITES)}")
    if args.n_maps < 1 or args.episodes < 1 or (args.take is not None and args.take < 1):
        parser.error("--n-maps, --episodes and --take must be >= 1")

    from activeslam.exploration.bench import benchmark, coverage_figure, default_suites, markdown

    maps = default_suites(suites, args.n_maps, args.take)
    results = benchmark(policies, maps, args.episodes, args.seed, progress=lambda s: print(s, flush=True))
    path = DOC if args.docs else pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = path.parent / ("figures" if args.docs else "") / "exploration_coverage.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    coverage_figure(results, str(figure))
    raw = path.with_suffix(".json") if not args.docs else path.parent / "figures" / "exploration.json"
    raw.write_text(json.dumps(results, default=lambda x: None if x != x else x))
    command = "python -m experiments.explore_bench " + " ".join(argv if argv is not None else sys.argv[1:])
    wall = sum(p["wall_s"] for e in results["suites"].values() for p in e["policies"].values())
    text = "\n".join([f"Command: `{command.strip()}`; machine: {results['machine']}; {wall:.0f} s of rollouts "
                      "(compile included).", "", markdown(results),
                      f"![coverage]({figure.relative_to(path.parent).as_posix()})"])
    if not path.exists():
        path.write_text(HEADER)
    write_section("exploration", text, path)
    print(f"wrote {path}, {figure} and {raw}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
