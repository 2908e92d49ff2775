"""R_aug's η and criterion swept: ``python -m experiments.sweep [--quick] [--docs]``.

Does the uncertainty term change behaviour beyond the bonus it pays for surviving? The
protocol, each step a training workdir under ``--out`` (default ``runs/sweep``,
``runs/sweep-quick`` with ``--quick``):

1. ``d3qn``: D3QN with R_F (Eq. 11) in env1, 500 episodes, 5 seeds: every other run starts here;
2. ``d3qn_more``: the control D3QN+, trained on for 100 episodes with R_F (the reproduction trains
   D3QN‡ for 250: the sweep screens nine settings on a shorter budget, to run within the hour);
3. ``eta``: D3QN‡ (R_aug, Eq. 12, f = D-opt) trained on for 100 episodes at 5 values of η in one
   program (5 seeds each, the runs of a seed under one key): the η at which ``tanh(η / D-opt)``
   is 0.5 at the 5, 25, 50, 75 and 95 % percentiles of D-opt over heuristic episodes in env1
   (``activeslam.runs.calibration``; the 50 % one is the calibrated η);
4. ``crit_t``, ``crit_a``, ``crit_e``, ``crit_entropy``: D3QN‡ with each other criterion as f (Eq.
   1-5, the entropy as exp(H)), each at its own calibrated η (D-opt's is step 3's median point);
5. the greedy evaluation with the SLAM on of every run and of the heuristic and random policies on
   the same episodes in env3 (where the paper makes its claims, and the only map the sweep
   reports), 10 episodes per seed;
6. ``SWEEPS.md``'s sweep section (``--docs``: the project's docs/SWEEPS.md) with figures: per η
   and per criterion, the success rate in env3, the step-matched D-opt reduction against D3QN+ and
   the extrinsic return, each with its 95 % interval, the share of training steps where the term
   is above 0.99 and below 0.01, the verdicts (Holm-corrected across the sweep) and the best
   setting by one stated metric.

Interrupted? Run the same command again: finished steps are kept and a step with a checkpoint
resumes from it, as ``python -m experiments.reproduce`` does.
"""

from __future__ import annotations

import os
import pathlib
import sys
import time

from experiments.calibrate import HEADER
from experiments.cli import ArgumentParser
from experiments.protocol import CALIBRATED, flags, run_step
from experiments.protocol import evaluate as evaluate_steps

FULL = dict(episodes=500, on_episodes=100, seeds=5, eval_episodes=10, chunk_steps=10_000)
QUICK = dict(episodes=12, on_episodes=4, seeds=2, eval_episodes=2, chunk_steps=1_000)
OTHER_CRITERIA = ("t", "a", "e", "entropy")
CRITERION_LABELS = {"t": "T-opt", "a": "A-opt", "d": "D-opt", "e": "E-opt", "entropy": "exp(entropy)"}
CONTROL = "D3QN+"
MAP = "env3"  # where the paper's claims are made
DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "SWEEPS.md"
BEST_RULE = ("the largest step-matched D-opt reduction against D3QN+ in env3 among the settings whose success rate "
             "there is not significantly lower than D3QN+'s (its Holm-corrected verdict is not 'not held')")


def protocol(sizes: dict) -> list[dict]:
    """The training steps (as :func:`experiments.reproduce.protocol`'s)."""
    e, on, s = sizes["episodes"], sizes["on_episodes"], sizes["seeds"]
    steps = [
        dict(name="d3qn", what="D3QN, R_F, env1 (the start of every other run)",
             cfg=dict(agent="d3qn", map="env1", episodes=e, seeds=s)),
        dict(name="d3qn_more", what="control D3QN+: trained on for as long with R_F",
             cfg=dict(agent="d3qn", map="env1", episodes=on, seeds=s, init_from="d3qn")),
        dict(name="eta", what="D3QN‡, f = D-opt, at 5 calibrated η values (one program)",
             cfg=dict(agent="d3qn", map="env1", reward="aug", etas=CALIBRATED, episodes=on, seeds=s, init_from="d3qn")),
    ]
    for c in OTHER_CRITERIA:
        steps.append(dict(name=f"crit_{c}", what=f"D3QN‡, f = {CRITERION_LABELS[c]}, its calibrated η",
                          cfg=dict(agent="d3qn", map="env1", reward="aug", criterion=c, eta=CALIBRATED, episodes=on,
                                   seeds=s, init_from="d3qn")))
    return steps


def labels() -> dict[str, str | None]:
    """Display labels of the evaluated steps (None: the η runs keep their own, ``d3qn η=...``)."""
    return {"d3qn": "D3QN", "d3qn_more": CONTROL, "eta": None,
            **{f"crit_{c}": f"D3QN‡ {CRITERION_LABELS[c]}" for c in OTHER_CRITERIA}}


def term_shares(workdir: str, criterion: str, run_etas: list[float]) -> dict[float, tuple[float, float]]:
    """Per η of a workdir (its runs' η in order), the shares of the training steps of all its
    runs where tanh(η / f) > 0.99 and < 0.01."""
    import numpy as np

    from activeslam.runs.logs import load_step_logs
    from activeslam.uncertainty import criterion_key, reward_form

    terms: dict[float, list] = {}
    for run, eta in zip(load_step_logs(workdir, criterion_key(criterion)), run_etas):
        f = np.asarray(reward_form(criterion, np.concatenate(run).astype(np.float64)))
        terms.setdefault(eta, []).append(np.tanh(eta / np.maximum(f, 1e-300)))
    return {eta: (float((np.concatenate(t) > 0.99).mean()), float((np.concatenate(t) < 0.01).mean()))
            for eta, t in terms.items()}


def settings(out: str, results: dict) -> list[dict]:
    """Every swept setting: its label in the results, kind (eta | criterion), criterion, η, the
    training-step shares of the term, and its numbers in env3 against the control."""
    import numpy as np

    from activeslam import report
    from activeslam.exploration import metrics
    from activeslam.runs.calibration import SWEEP_PERCENTILES
    from activeslam.runs.config import load_config

    rows = []
    eta_cfg = load_config(os.path.join(out, "eta"))
    shares = term_shares(os.path.join(out, "eta"), "d", eta_cfg.run_etas())
    for k, eta in enumerate(eta_cfg.etas):
        rows.append(dict(label=f"d3qn η={eta:.3g}", kind="eta", criterion="d", eta=eta,
                         percentile=SWEEP_PERCENTILES[k], shares=shares[eta]))
    for c in OTHER_CRITERIA:
        cfg = load_config(os.path.join(out, f"crit_{c}"))
        rows.append(dict(label=f"D3QN‡ {CRITERION_LABELS[c]}", kind="criterion", criterion=c, eta=cfg.eta,
                         percentile=50, shares=term_shares(os.path.join(out, f"crit_{c}"), c,
                                                           [cfg.eta] * cfg.seeds)[cfg.eta]))
    median = next(r for r in rows if r["kind"] == "eta" and r["percentile"] == 50)
    rows.append(dict(median, kind="criterion"))  # D-opt in the criterion sweep: the η sweep's median point
    tests = []
    for r in rows:
        r["sr"] = report.episode_mean(results, MAP, r["label"], "success")
        r["ret"] = report.episode_mean(results, MAP, r["label"], "return")
        sr = report.episode_comparison(results, MAP, r["label"], CONTROL, "success")
        ret = report.episode_comparison(results, MAP, r["label"], CONTROL, "return")
        dopt = report.dopt_comparison(results, MAP, r["label"], CONTROL)
        r["sr_diff"] = (sr["diff"], *metrics.interval(sr["replicates"]))
        r["ret_diff"] = (ret["diff"], *metrics.interval(ret["replicates"]))
        lo, hi = metrics.interval(dopt["replicates"])
        r["reduction"] = (dopt["reduction"], 1 - np.exp(hi), 1 - np.exp(lo))
        if r is rows[-1]:
            continue  # the repeated D-opt row is tested once, as an η point
        tests.append(dict(row=r, what="dopt", direction=-1, replicates=dopt["replicates"]))
        tests.append(dict(row=r, what="sr", direction=+1, replicates=sr["replicates"]))
    for t in metrics.holm(tests):
        t["row"][f"{t['what']}_verdict"] = t["verdict"]
        t["row"][f"{t['what']}_confidence"] = t["confidence"]
    for key in ("dopt_verdict", "sr_verdict"):
        rows[-1][key] = median[key]
    return rows


def best(rows: list[dict]) -> dict | None:
    """The best setting by :data:`BEST_RULE` (None when no setting keeps its success rate)."""
    kept = [r for r in rows[:-1] if r["sr_verdict"] != "not held"]
    return max(kept, key=lambda r: r["reduction"][0]) if kept else None


def best_text(rows: list[dict]) -> str:
    """The best setting (:func:`best`) with its intervals against the control, in words."""
    b = best(rows)
    if b is None:
        return "none: every setting's success rate is significantly below the control's."
    return (f"**{CRITERION_LABELS[b['criterion']]} at η = {b['eta']:.3g}**, D-opt reduction {_ci(b['reduction'], 100)} % "
            f"against {CONTROL} ({b['dopt_verdict']}), success rate {_ci(b['sr_diff'], 100)} points against it.")


def cited(out: str) -> str | None:
    """The sweep in ``out`` as the reproduction's report cites it: its protocol in brief, the best
    setting by :data:`BEST_RULE` with its intervals, and whether any setting's D-opt claim holds;
    None when ``out`` holds no finished sweep (no ``results.json``, as after an interrupted one).

    The reproduction does not run the sweep (together they take over an hour): it reads it."""
    from activeslam.evaluation import load_results
    from activeslam.runs.config import load_config

    path = os.path.join(out, "results.json")
    if not os.path.exists(path):
        return None
    results = load_results(path)
    if CONTROL not in results["agents"] or not os.path.exists(os.path.join(out, "eta", "config.json")):
        raise SystemExit(f"error: {out} holds no sweep's results (no {CONTROL} or no η runs): "
                         "give the folder of python -m experiments.sweep --out")
    rows = settings(out, results)
    eta = load_config(os.path.join(out, "eta"))
    held = [r for r in rows[:-1] if r["dopt_verdict"] == "held"]
    text = (f"The sweep in `{out}` (`python -m experiments.sweep`, its tables in SWEEPS.md): {len(eta.etas)} values "
            f"of η with f = D-opt and {len(OTHER_CRITERIA)} more criteria, {eta.seeds} seeds each, every run "
            f"trained on with R_aug for {eta.episodes} episodes from the D3QN seeds, against its own control "
            f"{CONTROL} trained on as long with R_F; {results['config']['episodes']} greedy episodes per seed in "
            f"{MAP}, verdicts Holm-corrected across the sweep's tests. By {BEST_RULE}, the best is "
            f"{best_text(rows)} ")
    b = best(rows)
    if b is not None:
        text += ("Its success rate is significantly above the control's. " if b["sr_verdict"] == "held" else
                 "Its success-rate difference is inconclusive after Holm, which the rule admits (it excludes only a "
                 "significantly lower one). ")
    if held:
        text += ("D-opt is significantly lower than the control's for " + ", ".join(
            f"{CRITERION_LABELS[r['criterion']]} at η = {r['eta']:.3g}" for r in held) + ".")
    else:
        text += ("No setting's D-opt is significantly lower than the control's, so this is the screen's best "
                 "point estimate, not a finding: at no η and no criterion tried is the uncertainty reward shown to "
                 "lower D-opt.")
    return text


def _ci(v: tuple, scale: float = 1.0, digits: int = 1) -> str:
    return f"{scale * v[0]:.{digits}f} [{scale * v[1]:.{digits}f}, {scale * v[2]:.{digits}f}]"


def markdown(rows: list[dict], results: dict, command: str, wall_s: float, protocol_rows: list[dict],
             figures: dict[str, str], base: str, commit: str | None = None, machine: str | None = None) -> str:
    from activeslam import report

    control_sr = report.episode_mean(results, MAP, CONTROL, "success")
    control_ret = report.episode_mean(results, MAP, CONTROL, "return")
    heur_sr = report.episode_mean(results, MAP, "heuristic", "success")
    lines = [f"Command: `{command}`  ", f"Machine: {machine or results['machine']}  ", *([f"Commit: {commit}  "] if commit else []),
             f"Wall time: {sum(p['wall_s'] for p in protocol_rows) / 60:.1f} min for the steps below; this invocation "
             f"ran {wall_s / 60:.1f} min  ",
             f"Evaluation: greedy, SLAM on, {results['config']['episodes']} episodes per trained seed in "
             f"{', '.join(results['maps'])}", "",
             "| step | what | flags | seeds | wall (s) |", "|---|---|---|---|---|"]
    for p in protocol_rows:
        lines.append(f"| {p['name']} | {p['what']} | `{p['flags']}` | {p['seeds']} | {p['wall_s']:.0f}"
                     f"{' (kept)' if p.get('kept') else ''} |")
    lines += ["", f"In {MAP}: the control {CONTROL} succeeds in {_ci(control_sr, 100)} % of its episodes with R_F "
              f"{_ci(control_ret)}; the heuristic in {_ci(heur_sr, 100)} %. Intervals: 95 % bootstrap over seeds, then "
              "episodes; verdicts Holm-corrected across the sweep's tests (D-opt lower than the control's, success "
              "rate above it), at the claim's Holm level.", ""]
    head = ("| {} | η | term > 0.99 | term < 0.01 | SR % | SR − D3QN+ (points) | D-opt reduction vs D3QN+ % | "
            "lower D-opt? | R_F | R_F − D3QN+ |")
    for kind, first in (("eta", "f's percentile at which the term is 0.5"), ("criterion", "criterion")):
        lines += [f"**{'η sweep (f = D-opt)' if kind == 'eta' else 'Criterion sweep (each at its calibrated η)'}**",
                  "", head.format(first), "|---|---|---|---|---|---|---|---|---|---|"]
        for r in (r for r in rows if r["kind"] == kind):
            name = f"{r['percentile']} %" if kind == "eta" else CRITERION_LABELS[r["criterion"]]
            lines.append(f"| {name} | {r['eta']:.3g} | {100 * r['shares'][0]:.0f} % | {100 * r['shares'][1]:.0f} % | "
                         f"{_ci(r['sr'], 100)} | {_ci(r['sr_diff'], 100)} ({r['sr_verdict']}) | "
                         f"{_ci(r['reduction'], 100)} | {r['dopt_verdict']} | {_ci(r['ret'])} | {_ci(r['ret_diff'])} |")
        lines.append("")
    lines += [f"Best setting, by {BEST_RULE}: {best_text(rows)}", ""]
    for caption, path in figures.items():
        rel = os.path.relpath(os.path.abspath(path), base)
        lines += [f"**{caption}**", "", f"![{caption}]({rel})", ""]
    return "\n".join(lines).rstrip()


def draw(rows: list[dict], results: dict, fig_dir: str) -> dict[str, str]:
    from activeslam import report
    from activeslam.viz import save_figure
    from activeslam.viz.figures import sweep_panels

    control = {"SR %": 100 * report.episode_mean(results, MAP, CONTROL, "success")[0],
               "R_F": report.episode_mean(results, MAP, CONTROL, "return")[0]}
    heur = {"SR %": 100 * report.episode_mean(results, MAP, "heuristic", "success")[0],
            "R_F": report.episode_mean(results, MAP, "heuristic", "return")[0]}
    baselines = {k: {CONTROL: control[k], "heuristic": heur[k]} for k in control}
    figs = {}
    for kind, xlabel, log_x in (("eta", "η", True), ("criterion", "criterion", False)):
        sel = [r for r in rows if r["kind"] == kind]
        x = [r["eta"] for r in sel] if log_x else [CRITERION_LABELS[r["criterion"]] for r in sel]
        panels = {"SR %": [tuple(100 * v for v in r["sr"]) for r in sel],
                  f"D-opt reduction vs {CONTROL} %": [tuple(100 * v for v in r["reduction"]) for r in sel],
                  "R_F": [r["ret"] for r in sel]}
        fig = sweep_panels(x, panels, xlabel=xlabel, log_x=log_x, baselines=baselines)
        figs[f"{MAP}: success rate, D-opt reduction against {CONTROL} and extrinsic return vs {xlabel} "
             "(95 % intervals; dashed: the control and the heuristic)"] = save_figure(
            fig, os.path.join(fig_dir, f"sweep_{kind}.png"))
    return figs


def main(argv: list[str] | None = None) -> int:
    from experiments.benchmark import write_section

    p = ArgumentParser(prog="python -m experiments.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the same protocol, tiny: a few episodes, 2 seeds")
    p.add_argument("--out", default=None, help="folder of the protocol's workdirs (default runs/sweep[-quick])")
    p.add_argument("--docs", action="store_true", help="write the sweep section and its figures into the project's "
                   "docs/SWEEPS.md and docs/figures/ instead of OUT/SWEEPS.md and OUT/figures/")
    p.add_argument("--seed", type=int, default=0, help="first training seed and the evaluation seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if args.seed < 0:
        p.error("--seed must be >= 0")
    sizes = QUICK if args.quick else FULL
    out = args.out or os.path.join("runs", "sweep-quick" if args.quick else "sweep")
    doc = DOC if args.docs else pathlib.Path(out) / "SWEEPS.md"
    from activeslam.runs.machine import machine_info, source_commit

    os.makedirs(out, exist_ok=True)
    t0, commit, machine = time.time(), source_commit(), machine_info()  # the load before the sweep's own
    steps = protocol(sizes)
    for step in steps:
        step["cfg"]["seed"] = args.seed
        step["wall_s"] = run_step(step, out, sizes, progress=not args.no_progress)
    results = evaluate_steps(out, sizes, args.seed, labels(), maps=(MAP,))
    rows = settings(out, results)
    figs = draw(rows, results, str(doc.parent / "figures"))
    protocol_rows = [dict(name=s["name"], what=s["what"], flags=flags({k: v for k, v in s["cfg"].items() if k != "seed"}),
                          seeds=s["cfg"]["seeds"], wall_s=s["wall_s"], kept=s.get("kept", False)) for s in steps]
    protocol_rows.append(dict(name="evaluate", what="greedy evaluation, SLAM on", flags=f"--maps {MAP}",
                              seeds="all", wall_s=results["wall_s"], kept=results.get("kept", False)))
    command = "python -m experiments.sweep" + (" --quick" if args.quick else "") + (" --docs" if args.docs else "")
    text = markdown(rows, results, command, time.time() - t0, protocol_rows, figs, str(doc.parent), commit, machine)
    write_section("sweep", text, doc, header=HEADER)
    print(f"report: {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
