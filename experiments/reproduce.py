"""Reproduce the paper's experiments (Sec. 4): ``python -m experiments.reproduce [--quick]``.

The protocol, each step a training workdir under ``--out`` (default ``runs/reproduce``,
``runs/reproduce-quick`` with ``--quick``):

1. DQN, DDQN and D3QN with R_F (Eq. 11) for 500 episodes in env1, 5 seeds each;
2. D3QN‡: every D3QN seed trained on for 250 episodes with R_aug (Eq. 12, f = D-opt, η = 0.01);
3. DQN†: every DQN seed trained on for 65 episodes in env2;
4. tabular Q-learning on five readings, pre-trained in env1 and trained in env2, with the
   entropy reward (η = 1) and with R_F (the filter run alongside to record the entropy);
5. the greedy evaluation with the SLAM on (``activeslam.evaluation``) of DQN, DDQN, D3QN,
   D3QN‡, the control D3QN+ and DQN† in env1, env2 and env3, 10 episodes per trained seed (50
   per agent and map, the paper's 50 test episodes of Fig. 6), and of the reactive heuristic
   and a random policy on the same episodes (the keys of every trained seed);
6. ``RESULTS.md`` in ``--out`` (with ``--docs``: the project's docs/RESULTS.md)
   with Table 3 beside the paper's, the D-opt of D3QN‡ against D3QN, the paper's claims
   checked (held / not held / inconclusive, Holm-corrected bootstrap intervals:
   ``activeslam.report.check_claims``), the best η and criterion of the sweep in ``--sweep``
   (``python -m experiments.sweep``, read, not run: the two take over an hour together), and
   Figures 3-7 as PNGs in ``figures/`` beside it.

Interrupted? Run the same command again: finished steps are kept, a step with a checkpoint
resumes from it (bit-identical to an uninterrupted run), and an evaluation that finished
after every step it covers (``results.json``, same maps, episodes and seed) is kept; the
report and figures are always redrawn.
``--quick`` runs the same protocol with a handful of episodes and 2 seeds (a few minutes).
"""

from __future__ import annotations

import os
import sys
import time

from experiments.cli import ArgumentParser
from experiments.protocol import CALIBRATED, MAPS, evaluate, flags, run_step
from experiments.sweep import cited as sweep_cited

FULL = dict(episodes=500, on_episodes=250, retrain_episodes=65, ql_pre_episodes=100, ql_episodes=200, seeds=5,
            ql_seeds=1, eval_episodes=10, chunk_steps=10_000)
QUICK = dict(episodes=12, on_episodes=4, retrain_episodes=4, ql_pre_episodes=6, ql_episodes=8, seeds=2, ql_seeds=1,
             eval_episodes=2, chunk_steps=1_000)
LABELS = {"dqn": "DQN", "ddqn": "DDQN", "d3qn": "D3QN", "d3qn_aug": "D3QN‡", "d3qn_more": "D3QN+", "dqn_env2": "DQN†",
          "dqn_paper": "DQN (paper init)", "ddqn_paper": "DDQN (paper init)", "d3qn_paper": "D3QN (paper init)",
          "d3qn_aug_cal": "D3QN‡ η calibrated"}
FIG6_AGENTS = ("DQN", "DDQN", "D3QN", "D3QN‡", "D3QN+", "heuristic")
"""Fig. 6's agents: the paper's four, the control and the heuristic (eleven curves are unreadable)."""


def protocol(sizes: dict, beyond: bool = False) -> list[dict]:
    """The training steps: ``name``, what it is, and its ExperimentConfig fields (``init_from``
    names an earlier step); ``beyond`` adds D3QN‡ with η = 1e-4 (not the paper's)."""
    e, s, qs = sizes["episodes"], sizes["seeds"], sizes["ql_seeds"]
    return [
        dict(name="dqn", what="DQN, R_F, env1", cfg=dict(agent="dqn", map="env1", episodes=e, seeds=s)),
        dict(name="ddqn", what="DDQN, R_F, env1", cfg=dict(agent="ddqn", map="env1", episodes=e, seeds=s)),
        dict(name="d3qn", what="D3QN, R_F, env1", cfg=dict(agent="d3qn", map="env1", episodes=e, seeds=s)),
        dict(name="d3qn_aug", what="D3QN‡: D3QN trained on with R_aug (D-opt), env1",
             cfg=dict(agent="d3qn", map="env1", reward="aug", episodes=sizes["on_episodes"], seeds=s, init_from="d3qn")),
        dict(name="d3qn_more", what="control: D3QN trained on for as long with R_F (D3QN‡ without the uncertainty term)",
             cfg=dict(agent="d3qn", map="env1", episodes=sizes["on_episodes"], seeds=s, init_from="d3qn")),
        dict(name="dqn_paper", what="paper-faithful DQN: random initialisation",
             cfg=dict(agent="dqn", map="env1", episodes=e, seeds=s, init="random")),
        dict(name="ddqn_paper", what="paper-faithful DDQN: random initialisation",
             cfg=dict(agent="ddqn", map="env1", episodes=e, seeds=s, init="random")),
        dict(name="d3qn_paper", what="paper-faithful D3QN: heuristic initialisation, no margin loss during RL",
             cfg=dict(agent="d3qn", map="env1", episodes=e, seeds=s, margin=0.0)),
    ] + ([
        dict(name="d3qn_aug_cal", what="beyond the paper: D3QN‡ with the calibrated η (R_aug not saturated)",
             cfg=dict(agent="d3qn", map="env1", reward="aug", eta=CALIBRATED, episodes=sizes["on_episodes"], seeds=s,
                      init_from="d3qn")),
    ] if beyond else []) + [
        dict(name="dqn_env2", what="DQN†: DQN trained on in env2",
             cfg=dict(agent="dqn", map="env2", episodes=sizes["retrain_episodes"], seeds=s, init_from="dqn")),
        dict(name="ql_rf_env1", what="Q-learning, R_F, pre-training in env1",
             cfg=dict(agent="qlearning", map="env1", episodes=sizes["ql_pre_episodes"], seeds=qs)),
        dict(name="ql_rf_env2", what="Q-learning, R_F, env2 (entropy recorded)",
             cfg=dict(agent="qlearning", map="env2", episodes=sizes["ql_episodes"], seeds=qs, log_uncertainty=True,
                      init_from="ql_rf_env1")),
        dict(name="ql_aug_env1", what="Q-learning, entropy reward (f = exp(H), η calibrated), pre-training in env1",
             cfg=dict(agent="qlearning", map="env1", reward="aug", eta=CALIBRATED, episodes=sizes["ql_pre_episodes"],
                      seeds=qs)),
        dict(name="ql_aug_env2", what="Q-learning, entropy reward (f = exp(H), η calibrated in env2), env2",
             cfg=dict(agent="qlearning", map="env2", reward="aug", eta=CALIBRATED, episodes=sizes["ql_episodes"], seeds=qs,
                      init_from="ql_aug_env1")),
    ]


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m experiments.reproduce", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the same protocol, tiny: a few episodes, 2 seeds")
    p.add_argument("--out", default=None, help="folder of the protocol's workdirs (default runs/reproduce[-quick])")
    p.add_argument("--docs", action="store_true", help="write RESULTS.md and its figures into the project's docs/ "
                   "(what docs/RESULTS.md comes from) instead of OUT/RESULTS.md and OUT/figures/")
    p.add_argument("--beyond", action="store_true", help="also train and evaluate D3QN‡ with the calibrated eta "
                   "(tanh(eta / D-opt) is 0.5 at the median decision of heuristic episodes in env1), where R_aug's "
                   "uncertainty term is not saturated for this filter (beyond the paper; about 20 min more)")
    p.add_argument("--sweep", default=None, metavar="DIR", help="folder of a finished python -m experiments.sweep "
                   "(its --out; default runs/sweep[-quick]): the report names its best eta and criterion, or says "
                   "it is not measured when DIR holds none")
    p.add_argument("--seed", type=int, default=0, help="first training seed and the evaluation seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    out = args.out or os.path.join("runs", "reproduce-quick" if args.quick else "reproduce")
    sweep = args.sweep or os.path.join("runs", "sweep-quick" if args.quick else "sweep")
    if args.sweep is not None and not os.path.isdir(args.sweep):
        p.error(f"--sweep {args.sweep}: no such folder")
    if args.docs:
        report = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "RESULTS.md")
    else:
        report = os.path.join(out, "RESULTS.md")
    if args.seed < 0:
        print("error: --seed must be >= 0", file=sys.stderr)
        return 2
    from activeslam.runs.machine import machine_info, source_commit

    os.makedirs(out, exist_ok=True)
    t0, commit, machine = time.time(), source_commit(), machine_info()  # the load before the protocol's own
    steps = protocol(sizes, args.beyond)
    for step in steps:
        step["cfg"]["seed"] = args.seed
        step["wall_s"] = run_step(step, out, sizes, progress=not args.no_progress)
    trained = [s["name"] for s in steps]
    results = evaluate(out, sizes, args.seed, {name: label for name, label in LABELS.items() if name in trained})
    command = ("python -m experiments.reproduce" + (" --quick" if args.quick else "") + (" --beyond" if args.beyond else "")
               + (" --docs" if args.docs else ""))
    write(report, out, results, steps, command, time.time() - t0, commit, machine, sweep=sweep)
    print(f"report: {report}")
    return 0


def fig6_agents(results: dict) -> list[str]:
    """The agents of :data:`FIG6_AGENTS` that ``results`` holds on every map (what Fig. 6 draws)."""
    return [a for a in FIG6_AGENTS if all(a in m["agents"] for m in results["maps"].values())]


def write(report: str, out: str, results: dict, steps: list[dict], command: str, wall_s: float,
          commit: str | None = None, machine: str | None = None, sweep: str | None = None) -> None:
    import numpy as np

    from activeslam.report import write_report
    from activeslam.runs.config import load_config
    from activeslam.runs.logs import load_step_logs
    from activeslam.viz import figures as eval_figures
    from activeslam.viz import save_figure
    from activeslam.viz import training as tp

    fig_dir = os.path.join(os.path.dirname(os.path.abspath(report)), "figures")
    figs = {}
    trad = load_step_logs(os.path.join(out, "ql_rf_env2"), "entropy")[0]
    unc = load_step_logs(os.path.join(out, "ql_aug_env2"), "entropy")[0]
    figs["Fig. 3: occurrence of the filter's entropy along Q-learning's training episodes in env2 "
         "(left: R_F; right: entropy reward)"] = save_figure(tp.fig3_entropy_occurrence(trad, unc),
                                                          os.path.join(fig_dir, "fig3_entropy.png"))
    curves = {LABELS[n]: os.path.join(out, n) for n in ("dqn", "ddqn", "d3qn")}
    figs["Fig. 4: training curves in env1 (R_F; mean over seeds, moving average bold, ±1 std shaded)"] = save_figure(
        tp.fig4_training_curves(curves), os.path.join(fig_dir, "fig4_training.png"))
    env2 = results["maps"]["env2"]["agents"]
    baselines = {a: (env2[a]["summary"]["return"]["mean"], env2[a]["summary"]["return"]["std"])
                 for a in ("DQN", "DDQN", "D3QN") if a in env2}
    figs["Fig. 5: DQN† retraining in env2, beside the greedy test returns of the agents trained in env1"] = save_figure(
        tp.fig5_retraining(os.path.join(out, "dqn_env2"), baselines), os.path.join(fig_dir, "fig5_retraining.png"))
    shown = fig6_agents(results)
    figs[f"Fig. 6: D-opt per step, mean and 95 % CI over the evaluation episodes ({', '.join(shown)}; every agent's "
         "numbers are in the tables)"] = eval_figures.save_figure(
        eval_figures.fig6_grid(results, agents=shown, background=False), os.path.join(fig_dir, "fig6_dopt.png"))
    figs["Fig. 7: first evaluation episode of seed 0: start (red circle), trajectory (arrows), resampling "
         "(black stars), 95 % xy uncertainty ellipses (yellow); top D3QN, bottom D3QN‡"] = eval_figures.save_figure(
        eval_figures.fig7_grid(results, agents=["D3QN", "D3QN‡"]), os.path.join(fig_dir, "fig7_maps.png"))
    protocol_rows = [dict(name=s["name"], what=s["what"], flags=flags({k: v for k, v in s["cfg"].items() if k != "seed"}),
                          seeds=s["cfg"]["seeds"], wall_s=s["wall_s"], kept=s.get("kept", False),
                          beyond=s["name"] == "d3qn_aug_cal") for s in steps]
    protocol_rows.append(dict(name="evaluate", what="greedy evaluation, SLAM on", flags=f"--maps {','.join(MAPS)} "
                              f"--episodes {results['config']['episodes']}", seeds="all", wall_s=results["wall_s"],
                              kept=results.get("kept", False)))
    h_rf = np.concatenate(trad).mean() if trad else float("nan")
    h_aug = np.concatenate(unc).mean() if unc else float("nan")
    names = [s["name"] for s in steps]
    ql_eta = load_config(os.path.join(out, "ql_aug_env2")).eta if "ql_aug_env2" in names else float("nan")
    notes = [f"Q-learning in env2 (Fig. 3): mean entropy H of Σ per step {h_rf:.2f} nats with R_F, {h_aug:.2f} "
             f"with the entropy reward (lower is more certain). H is negative for this filter's Σ, so the reward "
             f"takes it as exp(H), proportional to sqrt(det Σ): tanh(η / exp(H)) with η = {ql_eta:.3g}, calibrated "
             "(0.5 at the median decision of heuristic episodes in the training map)."]
    saturation = {}
    for name in ("d3qn_aug", "d3qn_aug_cal"):
        if not os.path.isdir(os.path.join(out, name, "steps")) or name not in names:
            continue
        eta = load_config(os.path.join(out, name)).resolved().eta
        d = np.concatenate([np.concatenate(run) for run in load_step_logs(os.path.join(out, name), "d_opt")])
        term = np.tanh(eta / np.maximum(d, 1e-30))
        saturated, flat = (term > 0.99).mean(), (term < 0.01).mean()
        saturation[LABELS[name]] = float(saturated)
        text = (f"R_aug's uncertainty term while training {LABELS[name]} (η = {eta:.3g}): D-opt per step median "
                f"{np.median(d):.2g} (5-95 %: {np.percentile(d, 5):.2g}-{np.percentile(d, 95):.2g}); tanh(η / D-opt) "
                f"median {np.median(term):.3f}, above 0.99 on {100 * saturated:.0f} % of the steps and below 0.01 on "
                f"{100 * flat:.0f} %. ")
        if saturated > 0.95:
            text += ("The term is then a constant bonus of about +1 for every step survived and carries no "
                     "information about uncertainty: whatever this agent does differently from the control D3QN+ "
                     "(trained as long on R_F) comes from that survival bonus, not from seeking low D-opt. The "
                     "paper's η suits gmapping's Σ in ROS (referenced to the previous pose, another scale), not this "
                     "filter's.")
        notes.append(text)
    notes.append("Our R_F agents start from the heuristic initialisation and keep a DQfD margin term toward it "
                 "during RL; the paper initialises only D3QN non-randomly and has no margin term. The rows "
                 "'(paper init)' are trained as the paper does (DQN and DDQN from random weights, D3QN from the "
                 "heuristic with no margin term), and the heuristic and random policies run the same episodes: "
                 "compare them to see how much of each score is the heuristic's.")
    best = sweep_cited(sweep) if sweep else None
    if best is None:
        best = (f"Not measured: `{sweep or 'no folder'}` holds no finished sweep. Run "
                "`python -m experiments.sweep` (the η and criterion sweeps against the control), then this command "
                "again: its finished steps and evaluation are kept, so it only redraws the report.")
    write_report(report, results, figs, command=command, wall_s=wall_s, protocol=protocol_rows, notes=notes,
                 saturation=saturation, commit=commit, machine=machine, best_setting=best)


if __name__ == "__main__":
    sys.exit(main())
