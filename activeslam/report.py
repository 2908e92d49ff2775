"""The reproduction report: Table 3 beside the paper's, the paper's claims checked, RESULTS.md.

:func:`write_report` takes the evaluation results (:mod:`activeslam.evaluation`) and the
training workdirs of ``python -m experiments.reproduce`` and writes ``RESULTS.md`` with its
figures. Every number in it comes from those files; the paper's numbers are quoted from its
Table 3 (``PAPER_TABLE3``) for comparison only.
"""

from __future__ import annotations

import os

import numpy as np

# Paper Table 3: (SR %, steps, R extrinsic) per map and agent.
PAPER_TABLE3 = {
    "env1": {"DQN": (100, 500, 352.1), "DDQN": (100, 500, 337.6), "D3QN": (100, 500, 355.3), "D3QN‡": (100, 500, 300.1)},
    "env2": {"DQN": (72.8, 312, 95.6), "DDQN": (100, 500, 192.5), "D3QN": (89.3, 419, 196.5), "DQN†": (100, 500, 270.0),
             "D3QN‡": (100, 500, 241.1)},
    "env3": {"DQN": (0, 170, -24.9), "DDQN": (0, 253, -42.2), "D3QN": (0, 432, 241.6), "D3QN‡": (26, 459, 261.6)},
}
PAPER_DOPT_REDUCTION_ENV3 = 0.34
RF_AGENTS = ("DQN", "DDQN", "D3QN")
CONTROL = "D3QN+"  # D3QN trained on with R_F as long as D3QN‡ (not in the paper)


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
            p = paper.get(label)
            ours = [_fmt(100 * s["success_rate"]["mean"], 100 * s["success_rate"]["std"]),
                    _fmt(s["steps"]["mean"], s["steps"]["std"], 0), _fmt(s["return"]["mean"], s["return"]["std"]),
                    f"{s['d_opt_mean']['mean']:.3g}", f"{100 * s['collision_rate']['mean']:.0f}"]
            theirs = [f"{p[0]:g}", f"{p[1]:g}", f"{p[2]:g}"] if p else ["–", "–", "–"]
            lines.append(f"| {map_name} | {label} | " + " | ".join(ours + theirs) + " |")
    return "\n".join(lines)


def step_matched_dopt(results: dict, map_name: str, a: str, b: str) -> tuple[float, float, int]:
    """Mean per-step D-opt of agents ``a`` and ``b`` over the steps where both have episodes alive
    (D-opt grows along an episode, so agents that crash early would look certain otherwise);
    returns ``(mean_a, mean_b, steps)``."""
    pa = results["maps"][map_name]["agents"][a]["per_step"]
    pb = results["maps"][map_name]["agents"][b]["per_step"]
    t = min(len(pa["n"]), len(pb["n"]))
    na, nb = np.asarray(pa["n"][:t], float), np.asarray(pb["n"][:t], float)
    ma = np.asarray([np.nan if v is None else v for v in pa["d_opt"]["mean"][:t]], float)
    mb = np.asarray([np.nan if v is None else v for v in pb["d_opt"]["mean"][:t]], float)
    both = (na > 0) & (nb > 0) & np.isfinite(ma) & np.isfinite(mb)
    if not both.any():
        return float("nan"), float("nan"), 0
    return float(ma[both].mean()), float(mb[both].mean()), int(both.sum())


def dopt_table(results: dict, ours: str = "D3QN‡", base: str = "D3QN") -> tuple[str, dict]:
    """Markdown table of D3QN‡'s D-opt reduction against D3QN per map, and the numbers by map."""
    lines = [f"**{ours} against {base}**", "",
             f"| env | {base} mean D-opt | {ours} mean D-opt | reduction (episode means) | "
             f"step-matched {base} | step-matched {ours} | reduction (step-matched) | steps compared |",
             "|---|---|---|---|---|---|---|---|"]
    out = {}
    for map_name, entry in results["maps"].items():
        if ours not in entry["agents"] or base not in entry["agents"]:
            continue
        db = _summary(results, map_name, base)["d_opt_mean"]["mean"]
        do = _summary(results, map_name, ours)["d_opt_mean"]["mean"]
        mo, mb, n = step_matched_dopt(results, map_name, ours, base)
        red, red_m = 1 - do / db, 1 - mo / mb
        out[map_name] = {"episode": red, "step_matched": red_m}
        lines.append(f"| {map_name} | {db:.3g} | {do:.3g} | {100 * red:.1f} % | {mb:.3g} | {mo:.3g} | "
                     f"{100 * red_m:.1f} % | {n} |")
    return "\n".join(lines), out


def check_claims(results: dict) -> list[dict]:
    """The paper's claims (its Sec. 4), each ``{"claim", "held", "numbers", "note"}``."""
    claims = []
    srs = {a: _summary(results, "env1", a) for a in RF_AGENTS}
    present = {a: s for a, s in srs.items() if s is not None}
    held = bool(present) and all(s["success_rate"]["mean"] == 1.0 for s in present.values())
    claims.append({
        "claim": "All R_F agents (DQN, DDQN, D3QN) reach 100 % success in env1",
        "held": held,
        "numbers": ", ".join(f"{a} {100 * s['success_rate']['mean']:.1f} %" for a, s in present.items()),
        "note": "" if held else "some seeds' final greedy policies fail in env1 (see Table 3's std and the training curves)",
    })
    env3 = set(results["maps"].get("env3", {}).get("agents", {}))
    # The paper's D3QN‡, then any variant of it (labels "D3QN‡ ...": beyond the paper).
    for aug in sorted((a for a in env3 if a.startswith("D3QN‡")), key=lambda a: (a != "D3QN‡", a)):
        if "D3QN" not in env3:
            break
        tag = "" if aug == "D3QN‡" else f" (beyond the paper: {aug})"
        _, red = dopt_table(results, ours=aug)
        r = red["env3"]
        held = r["step_matched"] > 0
        numbers = f"reduction {100 * r['step_matched']:.1f} % step-matched, {100 * r['episode']:.1f} % of episode means"
        note = "see the notes on R_aug's uncertainty term below" if aug == "D3QN‡" else ""
        if CONTROL in env3:
            c = dopt_table(results, ours=CONTROL)[1]["env3"]
            numbers += (f"; the control {CONTROL} (as long on R_F): {100 * c['step_matched']:.1f} % step-matched, "
                        f"{100 * c['episode']:.1f} % of episode means")
            if held and c["step_matched"] >= r["step_matched"]:
                note = (f"held against D3QN, but not against {CONTROL}: the reduction comes with the extra "
                        "training, not with the uncertainty term")
        claims.append({
            "claim": f"{aug} has lower D-opt than D3QN in env3 (paper: about {100 * PAPER_DOPT_REDUCTION_ENV3:.0f} %){tag}",
            "held": held,
            "numbers": numbers,
            "note": note,
        })
        s_aug = _summary(results, "env3", aug)["success_rate"]["mean"]
        rf = {a: _summary(results, "env3", a)["success_rate"]["mean"] for a in RF_AGENTS
              if _summary(results, "env3", a) is not None}
        held = all(s_aug > v for v in rf.values())
        numbers = f"{aug} {100 * s_aug:.1f} %; " + ", ".join(f"{a} {100 * v:.1f} %" for a, v in rf.items())
        note = ""
        if CONTROL in env3:
            s_c = _summary(results, "env3", CONTROL)["success_rate"]["mean"]
            numbers += f"; the control {CONTROL} {100 * s_c:.1f} %"
            if held and s_c >= s_aug:
                note = f"but the control {CONTROL}, trained as long on R_F, does as well"
        claims.append({
            "claim": f"{aug}'s success rate in env3 is above the R_F agents'{tag}",
            "held": held,
            "numbers": numbers,
            "note": note,
        })
    return claims


def write_report(path: str, results: dict, figures: dict[str, str], *, command: str, wall_s: float,
                 protocol: list[dict], notes: list[str] | None = None, title: str = "Reproduction of Placed & Castellanos (2020)") -> str:
    """Write the Markdown report to ``path``; ``figures`` maps a caption to a PNG path (made relative
    to the report), ``protocol`` lists the training steps (name, flags, wall time)."""
    base = os.path.dirname(os.path.abspath(path))
    aug = [a for a in results["agents"] if a.startswith("D3QN‡") or a == CONTROL]
    dopt_md = "\n\n".join(dopt_table(results, ours=a)[0] for a in aug)
    claims = check_claims(results)
    lines = [f"# {title}", "",
             f"Command: `{command}`  ", f"Machine: {results['machine']}  ",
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
              "Episode means average D-opt over each episode's steps; step-matched means compare the "
              "per-step means over the steps where both agents still have episodes running.", "", dopt_md, "",
              "## The paper's claims", "", "| claim | held? | numbers | note |", "|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['claim']} | {'held' if c['held'] else '**not held**'} | {c['numbers']} | {c['note']} |")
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

