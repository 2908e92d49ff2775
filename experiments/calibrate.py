"""η of R_aug calibrated to the filter: ``python -m experiments.calibrate [--maps env1] [--docs]``.

The rule (``activeslam.runs.calibration``): η = atanh(0.5) × the median of f over the
decisions of heuristic episodes with the filter on in the training map, so that R_aug's term
tanh(η / f) (Eq. 12) is 0.5 at the median decision. For every criterion (T, A, D, E and the
entropy as exp(H)) and map, prints f's 5/50/95 % percentiles, the η, the term's 5 % and 95 %
percentiles at that η and the shares of decisions where it is above 0.99 and below 0.01, beside
the share above 0.99 at the paper's η. ``python -m experiments.train --reward aug --eta
calibrated`` computes the same η for its own map and criterion and records it in config.json.

Writes the table as a section of ``runs/benchmarks/SWEEPS.md`` (``--out``), or of the project's
docs/SWEEPS.md with ``--docs``.
"""

from __future__ import annotations

import pathlib
import sys

from experiments.benchmark import write_section
from experiments.cli import ArgumentParser

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "SWEEPS.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "SWEEPS.md"
HEADER = "# R_aug's η and criterion\n"  # of a SWEEPS.md written anew (--out)


def markdown(rows: list[dict], machine: str, command: str, paper_eta: dict) -> str:
    from activeslam.runs.calibration import RULE

    lines = [f"Command: `{command}`. Machine: {machine}.", "",
             f"Rule: {RULE} (the entropy H enters as exp(H)).", "",
             "| map | criterion | decisions | f 5 % | f 50 % | f 95 % | calibrated η | term 5 % | term 95 % | "
             "term > 0.99 | term < 0.01 | term > 0.99 at the paper's η |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['map']} | {r['criterion']} | {r['decisions']:,} | {r['f_p5']:.3g} | {r['f_median']:.3g} | "
                     f"{r['f_p95']:.3g} | {r['eta']:.3g} | {r['term_p5']:.2f} | {r['term_p95']:.2f} | "
                     f"{100 * r['above_0.99']:.0f} % | {100 * r['below_0.01']:.0f} % | "
                     f"{100 * r['paper_above_0.99']:.0f} % (η = {paper_eta[r['criterion']]:g}) |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m experiments.calibrate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", default="env1", help="comma-separated built-in maps (default %(default)s)")
    parser.add_argument("--criteria", default="t,a,d,e,entropy", help="comma-separated criteria (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=8, help="heuristic episodes per map (default 8)")
    parser.add_argument("--steps", type=int, default=None, help="decisions per episode (default: the task's max_steps)")
    parser.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/SWEEPS.md instead")
    args = parser.parse_args(argv)
    maps = [m for m in args.maps.split(",") if m]
    criteria = [c for c in args.criteria.split(",") if c]
    if not maps or not criteria:
        parser.error("--maps and --criteria must name at least one each")
    if args.episodes < 1 or (args.steps is not None and args.steps < 2) or args.seed < 0:
        parser.error("--episodes must be >= 1, --steps >= 2 and --seed >= 0")
    from activeslam.runs.calibration import calibrate, heuristic_runs, term
    from activeslam.runs.machine import machine_info
    from activeslam.task.rewards import ETA, ETA_QLEARNING
    from activeslam.uncertainty import CRITERIA, criterion_key, reward_form

    unknown = [c for c in criteria if c not in CRITERIA]
    if unknown:
        parser.error(f"--criteria: unknown {unknown[0]!r}; choose from {', '.join(CRITERIA)}")
    from activeslam.evaluation import EvaluationError, load_grid

    try:
        grids = {m: load_grid(m) for m in maps}
    except EvaluationError as err:
        parser.error(str(err))
    # The paper's eta per criterion: 0.01 for the deep agents' D-opt, 1 for Q-learning's entropy.
    paper_eta = {c: ETA_QLEARNING if c == "entropy" else ETA for c in CRITERIA}
    rows = []
    for m in maps:
        runs = heuristic_runs(grids[m], args.episodes, args.steps, args.seed)
        for c in criteria:
            r = calibrate(grids[m], c, runs=runs, seed=args.seed, label=m)
            f = reward_form(c, runs[criterion_key(c)][runs["alive"]])
            r["paper_above_0.99"] = float((term(paper_eta[c], f) > 0.99).mean())
            rows.append(r)
            print(f"{m} {c}: eta {r['eta']:.4g} (median f {r['f_median']:.3g}); term 5-95 % {r['term_p5']:.2f}-"
                  f"{r['term_p95']:.2f}, > 0.99 on {100 * r['above_0.99']:.0f} % (paper's eta: "
                  f"{100 * r['paper_above_0.99']:.0f} %)", flush=True)
    command = "python -m experiments.calibrate " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(rows, machine_info(), command.strip(), paper_eta)
    path = DOC if args.docs else pathlib.Path(args.out)
    write_section("calibration", text, path, header=HEADER)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
