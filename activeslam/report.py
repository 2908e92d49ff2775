"""The reproduction report: Table 3 beside the paper's, the paper's claims checked, RESULTS.md.

:func:`write_report` takes the evaluation results (:mod:`activeslam.evaluation`) and the
training workdirs of ``python -m experiments.reproduce`` and writes ``RESULTS.md`` with its
figures. Every number in it comes from those files; the paper's numbers are quoted from its
Table 3 (``PAPER_TABLE3``) for comparison only.
"""

from __future__ import annotations

import os

import numpy as np

from activeslam.exploration import metrics

# Paper Table 3: (SR %, steps, R extrinsic) per map and agent.
PAPER_TABLE3 = {
    "env1": {"DQN": (100, 500, 352.1), "DDQN": (100, 500, 337.6), "D3QN": (100, 500, 355.3), "D3QN‡": (100, 500, 300.1)},
    "env2": {"DQN": (72.8, 312, 95.6), "DDQN": (100, 500, 192.5), "D3QN": (89.3, 419, 196.5), "DQN†": (100, 500, 270.0),
             "D3QN‡": (100, 500, 241.1)},
    "env3": {"DQN": (0, 170, -24.9), "DDQN": (0, 253, -42.2), "D3QN": (0, 432, 241.6), "D3QN‡": (26, 459, 261.6)},
}
PAPER_DOPT_REDUCTION_ENV3 = 0.34
RF_AGENTS = ("DQN", "DDQN", "D3QN")
PAPER_INIT = " (paper init)"  # label suffix of the agents initialised as the paper does (no margin term)
CONTROL = "D3QN+"  # D3QN trained on with R_F as long as D3QN‡ (not in the paper)
BASELINES = ("heuristic", "random")  # policies that do not learn, evaluated beside the agents
N_BOOT = 10_000  # bootstrap replicates per claim (Holm's smallest level, 0.05 / m, needs the tails)


def _summary(results: dict, map_name: str, label: str) -> dict | None:
    entry = results["maps"].get(map_name, {}).get("agents", {}).get(label)
    return entry["summary"] if entry else None


def _fmt(mean: float, std: float, digits: int = 1) -> str:
    return f"{mean:.{digits}f} ({std:.{digits}f})"


def table3(results: dict) -> str:
    """Markdown: per map and agent, our SR %, steps, R (mean (std) over seeds), D-opt, and the paper's."""
    lines = ["| env | agent | SR % | steps | R (extrinsic) | mean D-opt | collisions % | paper SR % | paper steps | paper R |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for map_name, entry in results["maps"].items():
        paper = PAPER_TABLE3.get(map_name, {})
        for label in entry["agents"]:
            s = _summary(results, map_name, label)
            p = paper.get(label.removesuffix(PAPER_INIT))
            ours = [_fmt(100 * s["success_rate"]["mean"], 100 * s["success_rate"]["std"]),
                    _fmt(s["steps"]["mean"], s["steps"]["std"], 0), _fmt(s["return"]["mean"], s["return"]["std"]),
                    f"{s['d_opt_mean']['mean']:.3g}", f"{100 * s['collision_rate']['mean']:.0f}"]
            theirs = [f"{p[0]:g}", f"{p[1]:g}", f"{p[2]:g}"] if p else ["–", "–", "–"]
            lines.append(f"| {map_name} | {label} | " + " | ".join(ours + theirs) + " |")
    return "\n".join(lines)


def _episodes(results: dict, map_name: str, label: str) -> dict | None:
    entry = results["maps"].get(map_name, {}).get("agents", {}).get(label)
    return entry.get("per_episode") if entry else None


def _seed_groups(per_episode: dict) -> np.ndarray:
    """The trained seed of each episode, in ``_flat``'s order (the bootstrap's groups)."""
    return np.repeat(per_episode["seed"], [len(v) for v in per_episode["success"]])


def _pairs(results: dict, map_name: str, a: str, b: str) -> tuple[dict, dict, bool, np.ndarray, tuple]:
    """The per-episode entries of ``a`` and ``b``, whether their episodes pair up (the same run
    seeds and episode count: common random numbers, so episode ``i`` of seed ``s`` starts alike),
    the seed label of each paired episode, and each side's seed labels."""
    ea, eb = _episodes(results, map_name, a), _episodes(results, map_name, b)
    for label, e in ((a, ea), (b, eb)):
        if e is None:
            raise ValueError(f"{label} in {map_name}: the results hold no per-episode values (an evaluation from "
                             "before they were recorded, or no such agent); evaluate again")
    ga, gb = _seed_groups(ea), _seed_groups(eb)
    paired = ea["seed"] == eb["seed"] and [len(v) for v in ea["success"]] == [len(v) for v in eb["success"]]
    return ea, eb, paired, ga, (ga, gb)


def _flat(per_episode: dict, key: str) -> np.ndarray:
    return np.asarray([v for run in per_episode[key] for v in run], np.float64)


def step_matched_log_dopt(results: dict, map_name: str, a: str, b: str) -> dict:
    """Per paired episode, the mean log D-opt of ``a`` minus that of ``b`` over the steps both ran.

    Agents that crash early stop before D-opt has grown, and D-opt spans orders of magnitude
    along an episode, so the comparison is step-matched and in logs: episode ``i`` of seed ``s``
    of either agent starts alike (common random numbers); over its first ``min(T_a, T_b)``
    decisions, ``delta = mean log D_a - mean log D_b``, and ``1 - exp(mean delta)`` is the
    reduction of the geometric-mean D-opt. Returns ``{"delta": f[P], "groups": seeds [P],
    "paired": bool}`` (``delta`` empty when the episodes do not pair up).
    """
    ea, eb, paired, groups, _ = _pairs(results, map_name, a, b)
    if not paired:
        return {"delta": np.empty(0), "groups": np.empty(0, int), "paired": False}
    delta = []
    for run_a, run_b in zip(ea["d_opt"], eb["d_opt"]):
        for da, db in zip(run_a, run_b):
            t = min(len(da), len(db))
            if t == 0:
                delta.append(np.nan)
                continue
            la = np.log(np.maximum(np.asarray(da[:t], np.float64), 1e-30))
            lb = np.log(np.maximum(np.asarray(db[:t], np.float64), 1e-30))
            delta.append(float(la.mean() - lb.mean()))
    return {"delta": np.asarray(delta), "groups": groups, "paired": True}


def dopt_comparison(results: dict, map_name: str, ours: str, base: str, seed: int = 0) -> dict:
    """``ours`` against ``base`` in D-opt (:func:`step_matched_log_dopt`): the reduction of the
    geometric-mean D-opt, its bootstrap replicates of ``mean delta`` (seeds, then episodes within
    a seed) and the episode pairs compared."""
    m = step_matched_log_dopt(results, map_name, ours, base)
    d, reps = metrics.diff_replicates(m["delta"], np.zeros_like(m["delta"]), N_BOOT, seed, groups=m["groups"])
    return {"delta": d, "replicates": reps, "pairs": int(np.isfinite(m["delta"]).sum()),
            "reduction": 1 - np.exp(d) if np.isfinite(d) else float("nan")}


def episode_comparison(results: dict, map_name: str, a: str, b: str, key: str = "success", seed: int = 0) -> dict:
    """A per-episode number (``key`` of ``per_episode``: success, return, steps, ...) of ``a``
    minus ``b``: the difference of means and its bootstrap replicates (paired by episode when the
    episodes pair up, else each side resampled alone; seeds, then episodes within a seed)."""
    ea, eb, paired, groups, both = _pairs(results, map_name, a, b)
    d, reps = metrics.diff_replicates(_flat(ea, key), _flat(eb, key), N_BOOT, seed,
                                      groups=groups if paired else both, paired=paired)
    return {"diff": d, "replicates": reps, "paired": paired}


def episode_mean(results: dict, map_name: str, label: str, key: str = "success", seed: int = 0) -> tuple:
    """(mean, lo, hi): a per-episode number of one agent with its 95 % interval (seeds, then episodes)."""
    e = _episodes(results, map_name, label)
    return metrics.mean_ci(_flat(e, key), N_BOOT, seed, groups=_seed_groups(e))


def dopt_table(results: dict, ours: str = "D3QN‡", base: str = "D3QN") -> tuple[str, dict]:
    """Markdown: ``ours`` against ``base`` in D-opt per map (step-matched, paired by episode,
    95 % bootstrap interval over seeds then episodes), and the numbers by map."""
    lines = [f"**{ours} against {base}**", "",
             f"| env | {base} mean D-opt | {ours} mean D-opt | reduction of the geometric-mean D-opt, step-matched "
             "[95 % CI] | episode pairs |", "|---|---|---|---|---|"]
    out = {}
    for map_name, entry in results["maps"].items():
        if ours not in entry["agents"] or base not in entry["agents"]:
            continue
        c = dopt_comparison(results, map_name, ours, base)
        lo, hi = metrics.interval(c["replicates"])
        red_lo, red_hi = 1 - np.exp(hi), 1 - np.exp(lo)
        out[map_name] = {"step_matched": c["reduction"], "lo": red_lo, "hi": red_hi}
        db = _summary(results, map_name, base)["d_opt_mean"]["mean"]
        do = _summary(results, map_name, ours)["d_opt_mean"]["mean"]
        lines.append(f"| {map_name} | {db:.3g} | {do:.3g} | {100 * c['reduction']:.1f} % "
                     f"[{100 * red_lo:.1f}, {100 * red_hi:.1f}] | {c['pairs']} |")
    return "\n".join(lines), out


def _threshold_claim(results: dict, suffix: str = "") -> dict | None:
    env1 = results["maps"].get("env1", {}).get("agents", {})
    rows = {a + suffix: env1[a + suffix]["seeds"] for a in RF_AGENTS if a + suffix in env1 and env1[a + suffix]["seeds"]}
    if not rows:
        return None
    failing = [f"{a} seed {r['seed']} {100 * r['success_rate']:.0f} %" for a, rs in rows.items() for r in rs
               if r["success_rate"] < 1.0]
    n = sum(len(rs) for rs in rows.values())
    return {
        "claim": f"All R_F agents ({', '.join(rows)}) reach 100 % success in env1",
        "source": "paper", "kind": "threshold", "verdict": "not held" if failing else "held",
        "effect": f"{n - len(failing)} of {n} trained seeds at 100 %",
        "numbers": ", ".join(f"{a} {100 * np.mean([r['success_rate'] for r in rs]):.1f} %" for a, rs in rows.items()),
        "note": "a threshold claim: held only when every seed meets it" + (f"; below it: {', '.join(failing)}"
                                                                             if failing else ""),
    }


def check_claims(results: dict, seed: int = 0) -> list[dict]:
    """The paper's claims (its Sec. 4) and the controls' (ours), each with its verdict.

    Every comparison is a difference with a bootstrap interval resampled by trained seed, then by
    episode within a seed, paired by episode; the tests are Holm-corrected together
    (:func:`activeslam.exploration.metrics.holm`): "held" when the interval at the claim's Holm
    level excludes zero in the claimed direction, "not held" when it excludes zero the other way,
    "inconclusive" otherwise. The threshold claim (100 % in env1) is held only when every seed
    meets it. Each claim: ``{"claim", "source" ("paper" | "control" | "baseline"), "kind", "verdict",
    "effect", "numbers", "note"}`` (tests add ``p``, ``p_holm``, ``confidence``, ``lo``, ``hi``).
    """
    claims = [c for c in (_threshold_claim(results), _threshold_claim(results, PAPER_INIT)) if c]
    env3 = set(results["maps"].get("env3", {}).get("agents", {}))
    tests = []

    def sr(a):
        return _summary(results, "env3", a)["success_rate"]["mean"]

    def dopt_test(aug, base, source, claim, note=""):
        c = dopt_comparison(results, "env3", aug, base, seed)
        tests.append(dict(claim=claim, source=source, kind="dopt", agent=aug, direction=-1, replicates=c["replicates"],
                          value=c["delta"], note=note,
                          numbers=f"reduction {100 * c['reduction']:.1f} % over {c['pairs']} episode pairs"))

    def sr_test(a, b, source, claim, note=""):
        c = episode_comparison(results, "env3", a, b, "success", seed)
        tests.append(dict(claim=claim, source=source, kind="success", agent=a, direction=+1, replicates=c["replicates"],
                          value=c["diff"], note=note, numbers=f"{a} {100 * sr(a):.1f} %, {b} {100 * sr(b):.1f} %"))

    # The paper's D3QN‡, then any variant of it (labels "D3QN‡ ...": beyond the paper).
    for aug in sorted((a for a in env3 if a.startswith("D3QN‡")), key=lambda a: (a != "D3QN‡", a)):
        tag = "" if aug == "D3QN‡" else f" (beyond the paper: {aug})"
        if "D3QN" in env3:
            dopt_test(aug, "D3QN", "paper", f"{aug} has lower D-opt than D3QN in env3 (paper: about "
                      f"{100 * PAPER_DOPT_REDUCTION_ENV3:.0f} %){tag}")
        for a in RF_AGENTS:
            if a in env3:
                sr_test(aug, a, "paper", f"{aug}'s success rate in env3 is above {a}'s{tag}")
        if CONTROL in env3:
            dopt_test(aug, CONTROL, "control", f"{aug} has lower D-opt than the control {CONTROL} in env3",
                      "the uncertainty term's own effect: the control trains as long, on R_F")
            sr_test(aug, CONTROL, "control", f"{aug}'s success rate in env3 is above the control {CONTROL}'s")
    for base in BASELINES:
        for a in ("D3QN", "D3QN‡"):
            if base in env3 and a in env3:
                sr_test(a, base, "baseline", f"{a}'s success rate in env3 is above the {base} policy's",
                        "the deep agents start from the heuristic: does learning add to it?"
                        if base == "heuristic" else "")
    for t in metrics.holm(tests):
        lo, hi = t["lo"], t["hi"]
        if t["kind"] == "dopt":
            effect = (f"{100 * (1 - np.exp(t['value'])):+.1f} % [{100 * (1 - np.exp(hi)):+.1f}, "
                      f"{100 * (1 - np.exp(lo)):+.1f}] reduction")
        else:
            effect = f"{100 * t['value']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}] points"
        p_text = f"< {1 / N_BOOT:g}" if t["p_holm"] == 0 else f"= {t['p_holm']:.3g}"  # below the replicates' resolution
        t["effect"] = f"{effect} ({100 * t['confidence']:.2f} % interval, Holm p {p_text})"
        del t["replicates"]
        claims.append(t)
    return claims


def claims_table(claims: list[dict]) -> str:
    """Markdown: one row per claim, its verdict and its interval."""
    lines = ["| claim | from | verdict | effect [interval] | numbers | note |", "|---|---|---|---|---|---|"]
    for c in claims:
        v = c["verdict"] if c["verdict"] == "held" else f"**{c['verdict']}**"
        lines.append(f"| {c['claim']} | {c['source']} | {v} | {c['effect']} | {c['numbers']} | {c['note']} |")
    return "\n".join(lines)


def survival_answer(claims: list[dict], saturation: dict[str, float]) -> str:
    """One paragraph: does the uncertainty reward change behaviour beyond the survival bonus?

    Read from the claims against the control D3QN+ (trained as long, on R_F alone), for every
    D3QN‡ variant, with ``saturation[label]`` the share of its training steps where the term was
    above 0.99 (a constant bonus there).
    """
    against = [c for c in claims if c["source"] == "control"]
    if not against:
        return f"Not measured: the results hold no control {CONTROL}."
    held = [c for c in against if c["verdict"] == "held"]
    parts = []
    for c in against:
        sat = saturation.get(c["agent"])
        parts.append(f"{c['claim']}: {c['verdict']}, {c['effect']}"
                     + (f" (its term above 0.99 on {100 * sat:.0f} % of training steps)" if sat is not None else ""))
    verdict = ("Yes, in part: " if held else "No, not shown: ") + (
        "the claims below hold against the control, so the uncertainty term moves behaviour beyond what as much "
        "training on R_F does. " if held else
        f"no claim against the control {CONTROL} holds, so nothing D3QN‡ does differently from D3QN is shown to "
        "come from seeking low uncertainty rather than from the extra training and the term's bonus for surviving. ")
    return verdict + "; ".join(parts) + "."


def write_report(path: str, results: dict, figures: dict[str, str], *, command: str, wall_s: float,
                 protocol: list[dict], notes: list[str] | None = None, title: str = "Reproduction of Placed & Castellanos (2020)",
                 saturation: dict[str, float] | None = None, commit: str | None = None,
                 machine: str | None = None, best_setting: str | None = None) -> str:
    """Write the Markdown report to ``path``; ``figures`` maps a caption to a PNG path (made relative
    to the report), ``protocol`` lists the training steps (name, flags, wall time), ``saturation``
    the share of each D3QN‡ variant's training steps where its term was above 0.99, ``commit`` the
    code's commit and ``machine`` the machine line (its load) when the command started
    (:mod:`activeslam.runs.machine`; default: the evaluation's, taken when it started) and
    ``best_setting`` a paragraph naming the best η and criterion of a sweep (a section of its own)."""
    base = os.path.dirname(os.path.abspath(path))
    aug = [a for a in results["agents"] if a.startswith("D3QN‡") or a == CONTROL]
    dopt_md = "\n\n".join(dopt_table(results, ours=a)[0] for a in aug)
    claims = check_claims(results)
    lines = [f"# {title}", "",
             f"Command: `{command}`  ", f"Machine: {machine or results['machine']}  ",
             *([f"Commit: {commit}  "] if commit else []),
             f"Wall time: {sum(p['wall_s'] for p in protocol) / 60:.1f} min for the protocol's steps (the sum of "
             f"the table below"
             + (f"; {sum(p['wall_s'] for p in protocol if not p.get('beyond')) / 60:.1f} min without the --beyond "
                "step" if any(p.get("beyond") for p in protocol) else "")
             + f"); this invocation ran {wall_s / 60:.1f} min"
             + (f", keeping {', '.join(p['name'] for p in protocol if p.get('kept'))} from an earlier one"
                if any(p.get("kept") for p in protocol) else "") + "  ",
             f"Evaluation: greedy, SLAM on, {results['config']['episodes']} episodes per trained seed, "
             f"evaluation seed {results['config']['seed']}", "",
             "## Protocol", "", "| step | what | flags | seeds | wall (s) |", "|---|---|---|---|---|"]
    for p in protocol:
        wall = f"{p['wall_s']:.0f}" + (" (kept)" if p.get("kept") else "")
        lines.append(f"| {p['name']} | {p['what']} | `{p['flags']}` | {p['seeds']} | {wall} |")
    lines += ["", "## Table 3", "",
              "Ours: mean (std over seeds, population std as in the paper). Paper: its Table 3 (Gazebo, "
              "gmapping, 5 seeds). R is the extrinsic return R_F (Eq. 11) alone.", "", table3(results), "",
              "## D-opt of D3QN‡ against D3QN", "",
              "Mean D-opt: the mean over seeds of each episode's mean (it favours agents that crash early, before "
              "D-opt has grown). The reduction compares paired episodes (the same seed and evaluation key, so the "
              "same start) over the decisions both ran: one minus the ratio of their geometric-mean D-opt, with a "
              "95 % bootstrap interval over seeds, then episodes.", "", dopt_md, "",
              "## The paper's claims", "",
              "Each claim is a difference with a bootstrap interval (resampled by trained seed, then by episode "
              "within a seed; episodes paired by their common random numbers), Holm-corrected across the claims "
              "tested: held when the interval at the claim's Holm level excludes zero in the claimed direction, "
              "not held when it excludes zero the other way, inconclusive otherwise. A threshold claim is held "
              "only when every seed meets it.", "", claims_table(claims), "",
              "## Does the uncertainty reward change behaviour beyond the survival bonus?", "",
              survival_answer(claims, saturation or {})]
    if best_setting:
        lines += ["", "## The best η and criterion", "", best_setting]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    lines += ["", "## Figures", ""]
    for caption, fig_path in figures.items():
        rel = os.path.relpath(os.path.abspath(fig_path), base)
        lines += [f"**{caption}**", "", f"![{caption}]({rel})", ""]
    text = "\n".join(lines) + "\n"
    os.makedirs(base, exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)
    return text

