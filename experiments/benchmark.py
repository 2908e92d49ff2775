"""Benchmarks: ``python -m experiments.benchmark {env,raycast,slam,learner,ppo,soak,progress,processes,against} [--quick] [--docs]``.

Prints a table and writes it, with the machine it ran on, as its own section (replaced in
place) of ``runs/benchmarks/BENCHMARKS.md`` (``--out``), or of the project's
docs/BENCHMARKS.md with ``--docs``.
"""

from __future__ import annotations

import datetime
import pathlib
import re
import sys

import numpy as np

from experiments.cli import ArgumentParser

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "BENCHMARKS.md"
DEFAULT_OUT = pathlib.Path("runs") / "benchmarks" / "BENCHMARKS.md"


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
    on = [r["steps_per_s"] for r in rows if r["impl"] == "jax" and r["coverage"] and r["n_envs"] == 4096]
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
            "odometry, the R_F reward and the auto-reset; with coverage on, also the tiled visibility-fan",
            "update of the swept cells (docs/WORLD.md). Random actions; the NumPy world does the same on one",
            "environment (exact cell-by-cell ray marching).",
            "",
            *lines,
            "",
            f"Best world-only rate: {best:,.0f} env-steps/s.",
            *([f"With coverage on at N = 4,096: {on[0]:,.0f} env-steps/s."] if on else []),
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


def slam_section(rows: list[dict], world_rows: list[dict] | None, machine: str, command: str,
                 training: dict | None = None, learner: dict | None = None) -> str:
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
        "One SLAM env-step = one world step (the reactive heuristic's action) plus one filter step",
        "for that environment, every decision counted: gmapping's motion model on every particle, Σ",
        "and the criteria at every decision; at the updates of gmapping's schedule (1 m or 0.5 rad",
        "of odometry since the last: about 28 % of the heuristic's decisions) the hill-climbing scan",
        "matcher with its whole iteration budget, weights, resampling when due and the map update.",
        "Under vmap only the filters due an update are matched and mapped (in passes). Each timed",
        "call is 40 decisions (about ten updates per filter). gmapping (C++, 5 particles)",
        "processes about 130 scans/s on one core.",
        "",
        *lines,
        "",
        f"Best: {best['steps_per_s']:,.0f} SLAM env-steps/s at N = {best['n_envs']:,}.",
    ]
    if world_rows:
        world = max(r["steps_per_s"] for r in world_rows if r["impl"] == "jax" and not r["coverage"])
        out.append(f"Beside it, the world alone (same run, coverage off): {world:,.0f} env-steps/s.")
    if training:
        out += ["", f"Training with the filter (D3QN on R_aug, {training['map']}, {training['seeds']} seeds vmapped, "
                f"one env each, {training['steps']}-step chunks after the first): "
                f"{training['env_steps_per_s']:,.0f} env-steps/s (first chunk, compiling: {training['compile_s']:.1f} s)."]
    if learner:
        out.append(f"The same runs on R_F without the filter (the learner's and the world's share, the ceiling of "
                   f"training with it): {learner['env_steps_per_s']:,.0f} env-steps/s.")
    return "\n".join(out)


def learner_ratios(rows: list[dict], sb3: dict | None) -> dict[str, float]:
    """The fused trainer's rates over SB3's DQN for the comparable settings (pure ratios).

    ``single``: one learner on one env (mode ``runs``, N = 1), its decisions/s over SB3's
    env-steps/s; ``seeds``: the largest ``runs`` row (seeds vmapped, one env each), all
    learners' env-steps/s over one SB3 process; ``updates``: update-only rates of the
    single learner. Only rows of SB3's agent (``dqn``) count; a missing setting is left out.
    """
    if sb3 is None:
        return {}
    same = [r for r in rows if r["mode"] == "runs" and r["agent"] == sb3["agent"]]
    out = {}
    single = next((r for r in same if r["n"] == 1), None)
    if single is not None:
        out["single"] = single["learner_steps_per_s"] / sb3["env_steps_per_s"]
        out["updates"] = single["updates_per_s"] / sb3["updates_per_s"]
    seeds = max((r for r in same if r["n"] > 1), key=lambda r: r["n"], default=None)
    if seeds is not None:
        out["seeds"] = seeds["env_steps_per_s"] / sb3["env_steps_per_s"]
        out["seeds_n"] = seeds["n"]
    return out


def learner_section(rows: list[dict], sb3: dict | None, machine: str, command: str, note: str | None = None) -> str:
    """docs/BENCHMARKS.md's learner section: fused rows, SB3's row (or ``note``), the ratios."""
    lines = [
        "| learner | agent | learners | envs each | compile (s) | updates/s | env-steps/s | one learner's decisions/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        learners, envs = (r["n"], 1) if r["mode"] == "runs" else (1, r["n"])
        lines.append(
            f"| fused JAX trainer | {r['agent'].upper()} | {learners:,} | {envs:,} | {r['compile_s']:.2f} | "
            f"{r['updates_per_s']:,.0f} | {r['env_steps_per_s']:,.0f} | {r['learner_steps_per_s']:,.0f} |"
        )
    if sb3 is not None:
        lines.append(
            f"| SB3 {sb3['sb3_version']} (PyTorch {sb3['torch_version']}, {sb3['threads']} thread{'s' if sb3['threads'] > 1 else ''}) | DQN | 1 | 1 | — | "
            f"{sb3['updates_per_s']:,.0f} | {sb3['env_steps_per_s']:,.0f} | {sb3['env_steps_per_s']:,.0f} |"
        )
    warm, eps = (sb3["learning_starts"], sb3["epsilon"]) if sb3 is not None else (1_000, 0.02)
    out = [
        "## Learner (fused trainer vs Stable-Baselines3)",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}  ",
        f"Date: {datetime.date.today().isoformat()}",
        "",
        "One env-step = one decision of one environment inside training (coverage off): the",
        "ε-greedy forward pass, the world step, storing the transition and the learner's updates,",
        "here one gradient update (a batch of 64 from replay, RMSProp, paper network and Table 2",
        "settings, random init) per step of a learner's envs; updates/s times the update alone.",
        "SB3 runs its DQN with the same network and hyper-parameters on the Gymnasium adapter in",
        f"the same world, one env, one update per step, timed after its {warm:,}-step warm-up with",
        f"ε fixed at {eps} (so the network acts on almost every step, as the fused trainer's does).",
        "",
        *lines,
        "",
    ]
    if sb3 is None:
        out.append(note or "SB3 reference not run.")
    else:
        ratios = learner_ratios(rows, sb3)
        if "single" in ratios:
            out.append(
                f"Fused / SB3, one learner on one env, one update per step: ×{ratios['single']:,.1f} "
                f"decisions/s (updates alone: ×{ratios['updates']:,.1f})."
            )
        if "seeds" in ratios:
            out.append(
                f"Fused / SB3, {ratios['seeds_n']} seeds vmapped in one program against one SB3 process: "
                f"×{ratios['seeds']:,.1f} env-steps/s."
            )
        out.append(
            f"The Gymnasium adapter alone (random actions, one env): {sb3['gym_env_steps_per_s']:,.0f} env-steps/s, "
            "the ceiling of any learner that steps it from the host."
        )
    return "\n".join(out)


def ppo_section(r: dict | None, machine: str, command: str, note: str | None = None) -> str:
    """docs/BENCHMARKS.md's ppo section: wall-clock to SB3 PPO's final return, both learners."""
    out = ["## PPO: wall-clock to the same return (fused PPO vs Stable-Baselines3's PPO)", "",
           f"Command: `{command}`  ", f"Machine: {machine}  ", f"Date: {datetime.date.today().isoformat()}", ""]
    if r is None:
        return "\n".join(out + [note or "SB3 reference not run."])
    sb3, fused = r["sb3"], r["fused"]
    steps = lambda v: "never" if v is None else f"{v:,}"  # noqa: E731
    secs = lambda v: "never" if v is None else f"{v:,.0f}"  # noqa: E731
    out += [
        f"SB3 {sb3['sb3_version']}'s PPO with its defaults (`PPO(\"MlpPolicy\", env)`; PyTorch {sb3['torch_version']}, "
        f"{sb3['threads']} thread) trains for {sb3['env_steps']:,} env steps on "
        "an SB3 VecEnv (`make_vec_env`, one env) over the Gymnasium adapter, coverage off, as the fused trainer trains. "
        f"Its final return, the mean of its last 100 training episodes, is the target: **{r['target']:.1f}**. "
        f"The fused PPO (`--agent ppo --preset scaled`, one seed, {fused['num_envs']:,} envs) then trains until the mean "
        "of its last 100 training episodes reaches the target. Each side's time counts from its learner's construction "
        "(the fused side's compilation included) to the first episode end where its 100-episode mean reaches the target.",
        "",
        "| learner | envs | time to the target (s) | env steps to the target | total wall (s) | final 100-episode mean |",
        "|---|---|---|---|---|---|",
        f"| SB3 PPO | 1 | {secs(r['sb3_s'])} | {steps(r['sb3_env_steps_to'])} | {sb3['train_s']:,.0f} | "
        f"{sb3['final_return']:.1f} |",
        f"| fused PPO | {fused['num_envs']:,} | {secs(r['fused_s'])} | {steps(r['fused_env_steps_to'])} | "
        f"{fused['train_s']:,.0f} (compile {fused['compile_s']:.0f}) | "
        f"{sum(fused['episode_return'][-100:]) / max(1, len(fused['episode_return'][-100:])):.1f} |",
        "",
    ]
    if r["ratio"] is None:
        out.append("The fused PPO did not reach the target within its budget: no ratio.")
    else:
        out.append(f"Wall-clock to SB3 PPO's final return, SB3 / fused: **×{r['ratio']:,.1f}**, measured in this one run.")
    return "\n".join(out)


def soak_section(r: dict, machine: str, command: str) -> str:
    """The soak's section: memory at the start of the warm phase and at the end, and its slope."""
    return "\n".join([
        "## Soak (training loop memory)",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}  ",
        f"Date: {datetime.date.today().isoformat()}",
        "",
        f"`run_experiment` (D3QN, scaled preset: {r['num_envs']:,} envs, {r['seeds']} seed, random init, env1; CSV, "
        "TensorBoard and checkpoint writes included) for "
        f"{r['env_steps']:,} env steps in {r['chunks']} chunks, {r['wall_s']:.0f} s ({r['env_steps_per_s']:,.0f} "
        "env-steps/s). Host memory is the process's resident set; device memory the bytes of all live JAX arrays, "
        f"sampled every second. Warm = after the first chunk ({r['warm_s']:.0f} s: compilation, buffers allocated).",
        "",
        "| memory | warm start (MB) | end (MB) | max (MB) | slope over the second half (MB per 10⁶ env steps) |",
        "|---|---|---|---|---|",
        f"| host (RSS) | {r['rss_start_mb']:,.0f} | {r['rss_end_mb']:,.0f} | {r['rss_max_mb']:,.0f} | "
        f"{r['rss_slope_mb_per_1e6']:+.2f} |",
        f"| device (live arrays) | {r['live_start_mb']:,.1f} | {r['live_end_mb']:,.1f} | {r['live_max_mb']:,.1f} | "
        f"{r['live_slope_mb_per_1e6']:+.3f} |",
    ])


def progress_section(r: dict, machine: str, command: str) -> str:
    """The progress bar's section: its longest pauses and its cost in training throughput."""
    train = "python -m experiments.train" + ("".join(f" {a}" for a in r["args"]) if r["args"] else "")
    return "\n".join([
        "## Progress bar",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}  ",
        f"Date: {datetime.date.today().isoformat()}",
        "",
        f"`{train}` run twice in subprocesses, with its progress bar and with `--no-progress` ({r['chunks']} chunks). "
        "The bar moves on reports from inside the compiled chunk (each run's episodes, every 256 of its env steps) "
        "and from the greedy evaluations (every 25 decisions), and redraws with each (the step of the chunk, the "
        "decision of the evaluation). The longest pause is the longest time between two redraws from the end of "
        "the first chunk (the training program compiled) to the end of the run, the starts of the greedy "
        "evaluations aside: there, the first time, an evaluation program compiles (the chunk's one-episode check, "
        "the final evaluation, the heuristic's baseline); the longest of those is given beside it. The cost "
        "compares the training env-steps/s of the two runs' chunks after the first.",
        "",
        "| longest pause (s) | longest evaluation start, compiling (s) | redraws | "
        "training env-steps/s with the bar | without | cost |",
        "|---|---|---|---|---|---|",
        f"| {r['max_pause_s']:.2f} | {r['max_eval_start_s']:.2f} | {r['redraws']} | "
        f"{r['train_env_steps_per_s_on']:,.0f} | {r['train_env_steps_per_s_off']:,.0f} | {100 * r['cost']:+.1f} % |",
    ])


def processes_section(rows: list[dict], machine: str, command: str) -> str:
    """The multi-process section: the same two runs in one process, in two, on two forced devices."""
    lines = ["| set-up | devices | total (s) | first chunk, compiling (s) | per 500-step chunk after (s) | episodes "
             "(seed 0, seed 1) |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['setup']} | {r['devices']} | {r['total_s']:.1f} | {r['first_chunk_s']:.2f} | "
                     f"{r['steady_chunk_s']:.3f} | {r['episodes'][0]:,}, {r['episodes'][1]:,} |")
    return "\n".join([
        "## Training across processes (jax.distributed)",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}  ",
        f"Date: {datetime.date.today().isoformat()}",
        "",
        f"Two D3QN learners (seeds 0, 1) on the pure-JAX CartPole, {rows[0]['chunks']} chunks of 500 steps each, the "
        "run axis sharded over the devices; two processes are started with `jax.distributed` (gloo collectives), "
        "one CPU device and one run each, and read the logs through `process_allgather`. The faster of two "
        "repeats. tests/agents/test_distributed.py checks that two processes train the same episodes as one.",
        "",
        *lines,
        "",
        _processes_note(rows),
    ])


def _processes_note(rows: list[dict]) -> str:
    by = {r["setup"]: r for r in rows}
    one, two, forced = (by.get(k) for k in ("1 process, 1 device", "2 processes, 1 device each",
                                             "1 process, 2 forced host devices"))
    if not (one and two and forced):
        return ""
    same = "the same episodes as" if two["episodes"] == forced["episodes"] else "other episodes than"
    parted = "the same episodes" if one["episodes"] == two["episodes"] else (
        "other episode counts (the last-bit differences of a per-device batch of one run grow, over thousands of "
        "updates, into other actions; the short test run agrees exactly)")
    faster = two["steady_chunk_s"] < one["steady_chunk_s"]
    return (f"Two processes train {same} one process on two devices, and against one device {parted}. Per chunk "
            f"they are {'faster' if faster else 'slower'} than one process ({two['steady_chunk_s']:.3f} s against "
            f"{one['steady_chunk_s']:.3f} s) and compile for longer (two programs compiling on two cores): on one "
            "two-core machine a single process already uses both cores, so the multi-process path is for hosts "
            "with devices of their own, and this measures its overhead and its agreement.")





def against_section(results: list[dict], machine: str, command: str) -> str:
    """This checkout against an earlier commit: each measurement's pairs, medians and ratio."""
    heading = f"### Against commit {results[0]['commit'][:7]}, interleaved: {', '.join(r['what'] for r in results)}"
    out = [heading, "",
           f"Command: `{command}`  ", f"Machine: {machine}  ", f"Date: {datetime.date.today().isoformat()}", "",
           "The same measurement in a fresh process, alternately against a worktree of the earlier commit and "
           "against this checkout (the order swapped every pair), so that both sides see the machine's drift "
           "alike. The interval is a 95 % percentile bootstrap of the ratio of medians, each side resampled.", ""]
    for r in results:
        pairs = ", ".join(f"{o:,.0f} / {n:,.0f}" for o, n in zip(r["old"], r["new"]))
        out += [f"**{r['label']}**, {r['commit'][:7]} / this checkout, pair by pair: {pairs}.", "",
                "| measurement | pairs | median, earlier commit | median, this checkout | ratio of medians [95 % CI] "
                "| pairs faster |", "|---|---|---|---|---|---|",
                f"| {r['what']} | {len(r['old'])} | {np.median(r['old']):,.0f} | {np.median(r['new']):,.0f} | "
                f"×{r['ratio']:.2f} [{r['lo']:.2f}, {r['hi']:.2f}] | {r['faster']} of {len(r['old'])} |", ""]
    return "\n".join(out).rstrip()


def policies_section(rows: list[dict], machine: str, command: str) -> str:
    lines = ["## Policies: decision latency", "",
             f"Command: `{command}`; machine: {machine}. Filter states after 60 decisions of the heuristic in the "
             "map (SLAM on); median of 20 calls of the jitted, vmapped `act` (compile excluded, shown apart). "
             "The D3QN row is the dueling network's forward pass and argmax.", "",
             "| policy | batch | ms per call | ms per environment | compile (s) |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['batch']} | {r['latency_ms']:.3f} | {r['per_env_ms']:.3f} | "
                     f"{r['compile_s']:.1f} |")
    return "\n".join(lines)


def write_section(name: str, text: str, path: pathlib.Path = DOC,
                  header: str = "# Benchmarks\n\nEvery figure here comes from `python -m experiments.benchmark`.\n") -> None:
    """Replace (or append) section ``name`` of the Markdown file ``path``; a new file starts with ``header``."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    block = f"{start}\n{text}\n{end}"
    doc = path.read_text() if path.exists() else header
    if start in doc:
        doc = re.sub(re.escape(start) + r".*?" + re.escape(end), lambda _: block, doc, flags=re.S)
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(doc)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m experiments.benchmark", description=__doc__)
    parser.add_argument("what", choices=["env", "raycast", "slam", "learner", "ppo", "policies", "soak", "progress",
                                         "processes", "against"],
                        help="which benchmark to run (ppo: wall-clock to Stable-Baselines3 PPO's final return, its defaults "
                        "and 2 M env steps, the fused PPO against it; soak: 10 million env steps of the training loop, host and device "
                        "memory sampled; progress: the default training run with and without its progress bar; processes: "
                        "training in 1 process and in 2 with jax.distributed; policies: the decision latency of every policy, "
                        "one environment and batched, beside a DQN forward pass; against: this checkout against --commit, "
                        "interleaved)")
    parser.add_argument("--map", default="env1", help="built-in map name (default env1)")
    parser.add_argument("--quick", action="store_true", help="small sizes, few steps (a smoke test)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file whose section is replaced "
                        "(default %(default)s; --quick writes nothing)")
    parser.add_argument("--docs", action="store_true", help="write into the project's docs/BENCHMARKS.md instead "
                        "(what its figures come from; run on a quiet machine)")
    parser.add_argument("--commit", help="against: the earlier commit (a hash, tag or branch of this git checkout)")
    parser.add_argument("--pairs", type=int, default=12, help="against: interleaved pairs per measurement (default "
                        "%(default)s; --quick: 2)")
    parser.add_argument("--measure", default="training,slam", help="against: comma-separated measurements, of "
                        "training (SLAM training env-steps/s) and slam (SLAM env-steps/s at the best N); default "
                        "%(default)s")
    args = parser.parse_args(argv)
    if args.what == "against":
        from activeslam.bench.against import MEASUREMENTS, resolve_commit

        if not args.commit:
            parser.error("against needs --commit COMMIT")
        try:
            resolve_commit(args.commit)
        except ValueError as e:
            parser.error(f"--commit: {e}")
        measures = [m.strip() for m in args.measure.split(",") if m.strip()]
        bad = [m for m in measures if m not in MEASUREMENTS]
        if bad or not measures:
            parser.error(f"--measure: unknown {', '.join(bad) or '(none given)'}; choose from {', '.join(MEASUREMENTS)}")
        if args.pairs < 2:
            parser.error(f"--pairs must be >= 2, got {args.pairs}")

    from activeslam.bench.world import benchmark_env, raycast_accuracy
    from activeslam.runs.machine import machine_info

    command = "python -m experiments.benchmark " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.what == "env":
        if args.quick:
            rows = benchmark_env(args.map, sizes=(1, 64), coverage_sizes=(1,), steps=5, coverage_steps=2, repeats=1, numpy_steps=20)
        else:
            rows = benchmark_env(args.map)
        text = env_section(rows, machine_info(), command)
    elif args.what == "slam":
        from activeslam.bench.slam import benchmark_slam, benchmark_slam_training

        machine = machine_info()
        if args.quick:
            rows, world = benchmark_slam((1,), args.map, steps=4, repeats=1), None
            training = benchmark_slam_training(seeds=2, map_name=args.map, steps=8, repeats=1)
            learner = benchmark_slam_training(seeds=2, map_name=args.map, steps=8, repeats=1, slam=False)
        else:
            rows = benchmark_slam((1, 16, 64, 256), args.map, steps=40)
            world = benchmark_env(args.map, sizes=(4096,), coverage_sizes=(), numpy_steps=50)
            training = benchmark_slam_training(seeds=5, map_name="env2", steps=200)
            learner = benchmark_slam_training(seeds=5, map_name="env2", steps=200, slam=False)
        text = slam_section(rows, world, machine, command, training, learner)
    elif args.what == "learner":
        from activeslam.bench.learner import benchmark_learner
        from activeslam.bench.sb3_reference import benchmark_sb3_dqn, sb3_missing

        machine = machine_info()  # before the runs: the load average at start
        if args.quick:
            rows = benchmark_learner([1], agent="dqn", map=args.map, mode="runs", steps=100, updates=50, repeats=1)
            rows += benchmark_learner([64], agent="dqn", map=args.map, mode="envs", steps=20, updates=50, repeats=1)
            sb3_kw = dict(steps=300, updates=100, env_steps=200, learning_starts=200)
        else:
            rows = benchmark_learner([1, 5], agent="dqn", map=args.map, mode="runs")
            rows += benchmark_learner([64, 1024], agent="dqn", map=args.map, mode="envs")
            rows += benchmark_learner([1, 5], agent="d3qn", map=args.map, mode="runs")
            sb3_kw = dict(steps=5_000, updates=2_000, env_steps=2_000, repeats=3)
        note = sb3_missing()
        if note is None:
            sb3 = benchmark_sb3_dqn(args.map, **sb3_kw)
        else:
            sb3 = None
            print(note)
        text = learner_section(rows, sb3, machine, command, note)
    elif args.what == "ppo":
        from activeslam.bench.sb3_reference import ppo_wall_clock_ratio, sb3_missing

        machine = machine_info()
        note = sb3_missing()
        if note is not None:
            print(note)
            r = None
        else:
            raw = (DOC.parent / "figures" if args.docs else pathlib.Path(args.out).parent) / "ppo_reference.json"
            if args.quick:
                r = ppo_wall_clock_ratio(args.map, sb3_env_steps=4_096, fused_env_steps=4_096 * 20)
            else:
                r = ppo_wall_clock_ratio(args.map, save_to=raw)
                print(f"raw curves in {raw}")
        text = ppo_section(r, machine, command, note)
    elif args.what == "policies":
        from activeslam.bench.policies import benchmark_policies

        machine = machine_info()
        rows = benchmark_policies((1, 4) if args.quick else (1, 64), args.map, repeats=2 if args.quick else 20)
        text = policies_section(rows, machine, command)
    elif args.what == "soak":
        from activeslam.bench.soak import soak

        machine = machine_info()
        r = soak(200_000 if args.quick else 10_000_000)
        text = soak_section(r, machine, command)
    elif args.what == "progress":
        from activeslam.bench.progress import benchmark_progress

        machine = machine_info()
        r = benchmark_progress(["--episodes", "10", "--seeds", "1"] if args.quick else [])
        text = progress_section(r, machine, command)
    elif args.what == "processes":
        from activeslam.bench.distributed import benchmark_processes

        machine = machine_info()
        text = processes_section(benchmark_processes(10 if args.quick else 100, 1 if args.quick else 2), machine,
                                 command)
    elif args.what == "against":
        from activeslam.bench.against import compare

        machine = machine_info()
        pairs = 2 if args.quick else args.pairs
        results = []
        for m in measures:
            report = lambda i, o, n, m=m: print(f"{m} pair {i + 1}/{pairs}: {o:,.0f} / {n:,.0f}", flush=True)  # noqa: E731
            results.append(compare(args.commit, m, pairs, on_pair=report))
        text = against_section(results, machine, command)
    elif args.what == "raycast":
        text = raycast_section(raycast_accuracy(n_poses=30 if args.quick else 300), machine_info(), command)
    print(text)
    if not args.quick:
        path = DOC if args.docs else pathlib.Path(args.out)
        # One section per earlier commit, so that comparisons with several commits stand side by side.
        name = f"against-{results[0]['commit'][:7]}-{'-'.join(measures)}" if args.what == "against" else args.what
        write_section(name, text, path)
        print(f"\nwritten to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
