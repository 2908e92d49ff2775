"""The fused trainer with the particle filter in its envs: a chunk's loop never copies the maps."""

import re

import jax
import pytest

from activeslam.agents.dqn import DQN, dqn_config
from activeslam.agents.trainer import TrainConfig, Trainer
from activeslam.task import ActiveSLAMEnv


def _computations(hlo: str) -> dict[str, list[str]]:
    comps, name = {}, None
    for line in hlo.split("\n"):
        head = re.match(r"(?:ENTRY )?(%[\w.\-]+) \(", line)
        if head and not line.startswith(" "):
            name = head.group(1)
            comps[name] = []
        elif name:
            comps[name].append(line)
    return comps


def _loop_map_copies(hlo: str, map_dims: str) -> int:
    """Copies of a particle-map-shaped array inside any while loop of an optimised HLO module."""
    comps = _computations(hlo)
    callees = {n: set(re.findall(r"(?:calls|body|condition|to_apply)=(%[\w.\-]+)", "\n".join(lines)))
               for n, lines in comps.items()}
    in_loop = set(re.findall(r"body=(%[\w.\-]+)", hlo))
    todo = list(in_loop)
    while todo:
        for c in callees.get(todo.pop(), ()):
            if c not in in_loop:
                in_loop.add(c)
                todo.append(c)
    copy = re.compile(r"= f32\[[\d,]*" + map_dims + r",\d\]\{[\d,]*\} copy\(")
    return sum(bool(copy.search(line)) for n in in_loop for line in comps.get(n, ()))


@pytest.mark.parametrize("num_envs", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_a_slam_chunk_copies_no_particle_map_inside_its_loop(num_envs):
    # One env per run (the paper's D3QN-ddagger setting) once made XLA lay the maps of the
    # scan's carry out along the size-1 env axis and copy them twice at every step.
    env = ActiveSLAMEnv(slam=True, reward="aug", coverage=False, slam_matcher_iters=2, slam_free_samples=2)
    params = env.make_params("env1")
    learner = DQN(dqn_config("d3qn", init="random", hidden=(8,), buffer_size=64, batch_size=8, learning_starts=8),
                  env.num_actions, input_scale=1.0 / float(params.lidar_max_range))
    trainer = Trainer(env, params, learner, TrainConfig(episodes=4, num_envs=num_envs, chunk_steps=4))
    runs, _ = trainer.init(jax.random.split(jax.random.key(0), 2))
    h, w = runs.env_state.slam.counts.shape[-3:-1]
    hlo = jax.jit(jax.vmap(lambda r: trainer._chunk(r, None, 4))).lower(runs).compile().as_text()
    assert re.search(rf"f32\[[\d,]*{h},{w},4\]", hlo)  # the maps are in the program
    assert _loop_map_copies(hlo, f"{h},{w}") == 0
