"""What the reproduction and the sweep share: a protocol step trained (or resumed, or kept) as
``python -m experiments.train FLAGS`` would, and the greedy evaluation of a protocol's steps
beside the baseline policies, kept when nothing it covers changed since."""

from __future__ import annotations

import json
import os
import time

# Beyond the paper: with our filter's Σ, D-opt is ~1e-5 along an episode, so the paper's η = 0.01
# makes tanh(η / D-opt) ≈ 1 (the uncertainty term is a constant); the calibrated η
# (activeslam.runs.calibration: 0.5 at the median heuristic decision in env1) puts it in tanh's
# sensitive range. Q-learning's entropy reward takes it too (f = exp(H): with η = 1 it is constant).
CALIBRATED = "calibrated"
MAPS = ("env1", "env2", "env3")


def flags(cfg: dict) -> str:
    out = []
    for k, v in cfg.items():
        if k == "chunk_steps":
            continue
        if v is True:
            out.append(f"--{k.replace('_', '-')}")
        else:
            out.append(f"--{k.replace('_', '-')} {os.path.basename(v) if k == 'init_from' else v}")
    return " ".join(out)


def run_step(step: dict, out: str, sizes: dict, progress: bool) -> float:
    """Train one step (or resume it, or keep it if done); returns its training wall time (s)."""
    from activeslam.runs.config import ExperimentConfig, has_checkpoint, load_config
    from activeslam.runs.experiment import run_experiment

    workdir = os.path.join(out, step["name"])
    # The train CLI's defaults otherwise: a step is exactly `python -m experiments.train FLAGS`.
    cfg = dict(step["cfg"], chunk_steps=sizes["chunk_steps"])
    if "init_from" in cfg:
        cfg["init_from"] = os.path.join(out, cfg["init_from"])
    if CALIBRATED in (cfg.get("eta"), cfg.get("etas")):  # the rule's η for this step's map and criterion
        from activeslam.runs.calibration import calibrate_config, rule_text

        sweep = cfg.get("etas") == CALIBRATED
        stored = load_config(workdir) if os.path.exists(os.path.join(workdir, "config.json")) else None
        if stored is not None and (stored.eta_rule or "").startswith("calibrated"):
            cfg.update(eta=stored.eta, etas=stored.etas, eta_rule=stored.eta_rule)  # computed when the step started
        else:
            c = calibrate_config(ExperimentConfig(**dict(cfg, eta=None, etas=None)))
            if sweep:
                cfg.update(etas=tuple(c["etas"]), eta=None)
            else:
                cfg["eta"] = c["eta"]
            cfg["eta_rule"] = rule_text(c, sweep=sweep)
    config = ExperimentConfig(**cfg)
    summary_path = os.path.join(workdir, "summary.json")
    if os.path.exists(os.path.join(workdir, "config.json")):
        stored = load_config(workdir).to_json()
        mine = config.resolved().to_json()
        diff = [k for k in mine if k != "init_from" and stored.get(k) != mine[k]]
        if diff:
            raise SystemExit(f"error: {workdir} holds another run ({diff[0]}={stored.get(diff[0])!r}, the protocol "
                             f"wants {mine[diff[0]]!r}); remove it or choose another --out")
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            wall = json.load(f)["wall_s"]
        print(f"[{step['name']}] done before ({wall:.0f} s): kept")
        step["kept"] = True
        return wall
    resume = has_checkpoint(workdir)
    if not resume and os.path.exists(os.path.join(workdir, "config.json")):
        import shutil

        print(f"[{step['name']}] interrupted before its first checkpoint: starting it again")
        shutil.rmtree(workdir)
    print(f"[{step['name']}] {step['what']}: {flags(step['cfg'])}" + (" (resuming)" if resume else ""))
    summary = run_experiment(config, workdir, resume=resume, progress=progress,
                             print_fn=lambda s: None)
    return summary["wall_s"]


def evaluate(out: str, sizes: dict, seed: int, labels: dict[str, str | None], maps: tuple = MAPS) -> dict:
    """The greedy evaluation of the steps ``labels`` names (``{step name: display label, or None
    for the run's own agent labels}``) and of the baseline policies on the same episodes, in
    ``maps``; kept when ``OUT/results.json`` is newer than every step it covers and was made
    with the same workdirs, maps, episodes, seed and policies."""
    from activeslam.evaluation import evaluate_workdirs, load_results, write_results
    from activeslam.report import BASELINES

    t = time.time()
    workdirs = [os.path.join(out, name) for name in labels]
    names = {os.path.join(out, name): label for name, label in labels.items() if label is not None}
    path = os.path.join(out, "results.json")
    if os.path.exists(path):
        kept = load_results(path)
        c = kept["config"]
        newest = max(os.path.getmtime(os.path.join(w, "summary.json")) for w in workdirs)
        if (c["workdirs"] == workdirs and c["maps"] == list(maps) and c["episodes"] == sizes["eval_episodes"]
                and c["seed"] == seed and c.get("policies") == list(BASELINES)
                and c.get("policy_seeds") == list(range(seed, seed + sizes["seeds"])) and os.path.getmtime(path) > newest
                and "wall_s" in kept):
            print(f"[evaluate] done before ({kept['wall_s']:.0f} s): kept")
            kept["kept"] = True
            return kept
    shown = [label or name for name, label in labels.items()]
    print(f"[evaluate] {', '.join(shown)}, and the {' and '.join(BASELINES)} policies, in {', '.join(maps)}: "
          f"{sizes['eval_episodes']} greedy episodes per seed, SLAM on")
    # The policies run the episodes of every trained seed (their keys): paired with the agents'.
    results = evaluate_workdirs(workdirs, list(maps), sizes["eval_episodes"], seed=seed, names=names,
                                policies=list(BASELINES), policy_seeds=list(range(seed, seed + sizes["seeds"])))
    results["wall_s"] = time.time() - t
    write_results(results, os.path.join(out, "results.json"))
    return results
