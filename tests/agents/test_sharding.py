"""Sharding over devices: 2 forced host devices give the same metrics as 1."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np

SCRIPT = textwrap.dedent(
    """
    import json, jax, numpy as np
    from tests.agents.test_trainer import small_trainer, train
    assert jax.device_count() == 2
    out = {}
    for name, agent, seeds, envs in [("runs", "d3qn", [0, 1], 1), ("envs", "dqn", [0], 2)]:
        for n in (1, 2):
            t = small_trainer(agent, num_envs=envs)
            t.devices = jax.devices()[:n]
            t.mesh = jax.sharding.Mesh(np.asarray(t.devices), ("d",))
            runs, returns = train(t, seeds)
            out[f"{name}{n}"] = {
                "returns": [r.tolist() for r in returns],
                "params": [float(np.asarray(x).astype(np.float64).sum()) for x in jax.tree.leaves(runs.agent.params)],
                "shardings": sorted({str(x.sharding.spec) for x in jax.tree.leaves(runs)}),
                "devices": sorted({d.id for x in jax.tree.leaves(runs) for d in x.sharding.device_set}),
            }
    print(json.dumps(out))
    """
)


def test_two_host_devices_give_the_same_metrics_as_one():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, cwd=root, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # Two seeds: the run axis is split over the two devices.
    assert out["runs1"]["devices"] == [0] and out["runs2"]["devices"] == [0, 1]
    assert "P('d',)" in out["runs2"]["shardings"]
    # One learner with two envs: the env axis is split.
    assert "P(None, 'd')" in out["envs2"]["shardings"]
    for name in ("runs", "envs"):
        one, two = out[f"{name}1"], out[f"{name}2"]
        # The same episodes, return for return. Per-device batches can change XLA's fusion
        # and so the last bits of the parameters, nothing more.
        assert one["returns"] == two["returns"]
        assert sum(len(r) for r in one["returns"]) >= 6
        np.testing.assert_allclose(one["params"], two["params"], rtol=1e-5, atol=1e-6)
