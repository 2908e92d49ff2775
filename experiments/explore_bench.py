"""The exploration benchmark: ``python -m experiments.explore_bench [--docs]``.

Runs every policy (random, the reactive heuristic, nearest-frontier and the TOED planner by
default) with the particle filter on, under one decision budget rule, on the map suites:
the built-in env1-env3 and held-out procedural mazes and rooms-and-corridors (seeds
disjoint from any training seed; from env1's size up to 30 x 25 m). Reports per suite and
policy: success (coverage > 95 %), the area under the coverage curve, decisions to 90 % and
95 % coverage, collisions, distance driven, the ATE of the filter's mean, the map accuracy
of the best particle's map and the median D-opt, each with a 95 % bootstrap interval (by
map, then by episode), and every policy's paired difference against the heuristic.
``--workdir`` adds trained agents (every run of each workdir, greedy, the same keys).

Writes ``runs/benchmarks/EXPLORATION.md`` (``--out``) with a coverage figure beside it and
the raw results as JSON, or the project's docs/EXPLORATION.md with ``--docs``.
"""

from __future__ import annotations

import json
import pathlib
import re
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "EXPLORATION.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "EXPLORATION.md"
HEADER = """# Exploration benchmark

Every figure here comes from `python -m experiments.explore_bench` (the command and the
machine are stated above each table); the policies are in `activeslam/policies/`, the map
suites in `activeslam/world/suites.py`, the metrics in `activeslam/exploration/`.

## What runs

Every policy drives the same simulated robot (100-beam lidar, the paper's three actions)
with the same particle filter (5 particles, gmapping's update schedule) and the same
evaluation: the robot starts at the map's own start pose, an episode ends at a collision or
at its decision budget, and every policy sees the same noise streams on the same map
(common random numbers). A policy sees what the robot sees (its lidar and its filter),
never the ground truth. Each episode runs alone, on its map padded with free, unreachable
cells to one of a few size buckets shared by the suites (one program per policy and
bucket; the padding changes no record).

- **random**: uniformly random actions.
- **heuristic**: the reactive lidar rule the deep agents are initialised with: forward while
  the front sector reads more than 0.9 m, else turn to the freer side.
- **frontier**: nearest-frontier exploration on the best particle's map, pooled to 0.1 m
  cells: the nearest reachable frontier by path cost (4-connected, walls inflated by
  0.2 m, steps near walls cost more) becomes the target and is kept until it is explored,
  unreachable or timed out; a follower drives toward the path's waypoint 0.5 m ahead,
  checks the band a forward step sweeps and the creep of its turns against the lidar.
  The planner plans (map, path costs, target, path) every 4th decision, and at once when
  its target is explored (checked on the filter's cells around it at every decision),
  reached or timed out, or the robot has left the stored path or come to its end; in
  between the follower drives along the stored path (about a third of the decisions
  plan).
- **toed**: the same machinery, on the same schedule, with candidates (frontier cells, and
  places at least 3 m away that re-observe mapped structure) scored by utility
  `IG − 0.03 log(D(Σ')/D(Σ)) − l / 10 m`: IG the frontier cells in a 4 × 4 m footprint, Σ'
  the filter's Σ composed by Eq. A14 with the motion noise of the path and blended toward
  a matched pose's covariance where the footprint holds mapped walls, l the path length.
- **trained agents** (`--workdir`): every run of a training workdir, greedy.

## Suites and budgets

- **builtin**: env1, env2, env3 (the paper's worlds).
- **mazes**, **rooms**: held-out procedural maps (randomized-DFS mazes with loops;
  rooms joined by corridors), seeds from 10^9 up, disjoint from every training seed
  (0 to 10^6), sizes from 10 × 10 m to 30 × 25 m spread evenly in log-area over the suite,
  corridors from 0.7 m wide.
- **budget**: 500 decisions at env1's reachable area (46.4 m²), proportional to the area
  beyond, rounded up to 25: `max(500, 25 ceil(500 A / 46.36 / 25))`.

## Metrics

Per episode: success (coverage above 95 % of the reachable free cells, ground truth),
the area under coverage against decisions up to the budget, decisions to 90 % and 95 %
coverage (an episode that never gets there counts its budget), collision, distance
driven, the ATE (RMS position error of the filter's mean pose, no alignment: both are in
the world frame), map accuracy (the fraction of the best particle's observed cells whose
occupancy agrees with the true map) and the median D-opt. Each is given as mean [95 %
interval], the interval a percentile bootstrap resampling maps, then episodes within each
map; the paired differences against the heuristic resample the same way, and "held" means
the policy is better with the interval excluding zero ("not held": worse, excluding zero).
"""


def main(argv: list[str] | None = None) -> int:
    from activeslam.policies.base import PLANNERS, POLICY_NAMES, parse_policy_name
    from activeslam.world.suites import SUITES

    parser = ArgumentParser(prog="python -m experiments.explore_bench", description=__doc__)
    parser.add_argument("--policies", default=",".join(POLICY_NAMES),
                        help=f"comma-separated policies of {', '.join(POLICY_NAMES)}; {' or '.join(PLANNERS)}@K plans "
                        "every K decisions (default every 4th, and at once when its target may be lost), and beside "
                        "its default it adds the paired difference between the two (default %(default)s)")
    parser.add_argument("--suites", default=",".join(SUITES),
                        help=f"comma-separated suites of {', '.join(SUITES)} (default %(default)s)")
    parser.add_argument("--workdir", default="", help="trained agents to add, comma-separated training workdirs, "
                        "each LABEL=DIR or DIR (every run of a workdir, greedy)")
    parser.add_argument("--n-maps", type=int, default=20, help="maps per procedural suite (default 20)")
    parser.add_argument("--take", type=int, default=None,
                        help="run only the first N maps of each procedural suite (its smallest; default all)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per map and policy (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    parser.add_argument("--buckets", type=int, default=None,
                        help="size buckets the maps of all suites are padded to (one compiled program per policy "
                        "and bucket; default 4)")
    parser.add_argument("--workers", type=int, default=None,
                        help="episodes run at a time, each from its own thread (the numbers do not depend on it; "
                        "default the CPU count, at most 8)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/EXPLORATION.md instead")
    parser.add_argument("--section", default="exploration",
                        help="the marked section of the Markdown file the tables replace (letters, digits and '-'; "
                        "default %(default)s); its figure is SECTION_coverage.png and, with --docs, its raw results "
                        "SECTION.json, both in docs/figures")
    parser.add_argument("--from-json", default=None, metavar="PATH",
                        help="run nothing: render the tables and the figure again from the results JSON of an earlier "
                        "run (its command is the one stated)")
    args = parser.parse_args(argv)
    policies = [p for p in args.policies.split(",") if p]
    suites = [s for s in args.suites.split(",") if s]
    if not re.fullmatch(r"[a-z0-9][a-z0-9-]*", args.section):
        parser.error(f"--section {args.section!r}: use lower-case letters, digits and '-'")

    def known(name):
        try:
            return bool(parse_policy_name(name))
        except ValueError:
            return False

    bad = [p for p in policies if not known(p)] + [s for s in suites if s not in SUITES]
    if bad or not policies or not suites:
        parser.error(f"unknown or no policies/suites {bad}: policies are {', '.join(POLICY_NAMES)} (and "
                     f"{' / '.join(PLANNERS)}@K); suites {', '.join(SUITES)}")
    if len(set(policies)) != len(policies):
        parser.error(f"--policies {args.policies} lists a policy twice")
    if args.n_maps < 1 or args.episodes < 1 or (args.take is not None and args.take < 1) or (
            args.buckets is not None and args.buckets < 1) or (args.workers is not None and args.workers < 1):
        parser.error("--n-maps, --episodes, --take, --buckets and --workers must be >= 1")

    from activeslam.exploration.bench import DEFAULT_BUCKETS, benchmark, coverage_figure, default_suites, markdown

    agents = {}
    for item in [w for w in args.workdir.split(",") if w]:
        label, _, path = item.rpartition("=")
        label = label or pathlib.Path(path).name
        if label in agents or label in policies:
            parser.error(f"--workdir: the label {label} is given twice; write LABEL=DIR")
        agents[label] = path
    from activeslam.evaluation import EvaluationError, check_workdir

    try:
        for path in agents.values():
            check_workdir(path)
    except EvaluationError as err:
        parser.error(str(err))
    command = "python -m experiments.explore_bench " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.from_json:
        from activeslam.exploration.bench import add_agent_comparisons

        results = json.loads(pathlib.Path(args.from_json).read_text())
        add_agent_comparisons(results, results["config"]["seed"])
        command = results["config"].get("command", command)
    else:
        maps = default_suites(suites, args.n_maps, args.take)
        results = benchmark(policies, maps, args.episodes, args.seed, progress=lambda s: print(s, flush=True),
                            agents=agents, buckets=args.buckets or DEFAULT_BUCKETS, workers=args.workers)
        results["config"]["command"] = command.strip()
    path = DOC if args.docs else pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = path.parent / ("figures" if args.docs else "") / f"{args.section}_coverage.png"
    figure.parent.mkdir(parents=True, exist_ok=True)
    coverage_figure(results, str(figure))
    if args.docs:
        raw = path.parent / "figures" / f"{args.section}.json"
    else:
        raw = path.with_suffix(".json") if args.section == "exploration" else path.with_name(f"{path.stem}.{args.section}.json")
    raw.write_text(json.dumps(results, default=lambda x: None if x != x else x))
    wall = sum(p["wall_s"] for e in results["suites"].values() for p in e["policies"].values())
    compiling = sum(p.get("compile_s", 0.0) for e in results["suites"].values() for p in e["policies"].values())
    text = "\n".join([f"Command: `{command.strip()}`; machine: {results['machine']}; {wall:.0f} s of rollouts "
                      f"({compiling:.0f} s of it compiling).", "", markdown(results),
                      f"![coverage]({figure.relative_to(path.parent).as_posix()})"])
    if not path.exists() or not path.read_text().startswith(HEADER):
        # A new file, or one whose prose before the first section has changed: the header
        # is written anew, and every section and the text after it kept.
        old = path.read_text() if path.exists() else ""
        first = re.search(r"<!-- [a-z0-9-]+:start -->", old)
        path.write_text(HEADER + ("\n" + old[first.start():] if first else ""))
    write_section(args.section, text, path)
    print(f"wrote {path}, {figure} and {raw}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
