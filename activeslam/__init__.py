"""activeslam: active SLAM with deep reinforcement learning in pure JAX.

After Placed & Castellanos (2020), "A Deep Reinforcement Learning Approach for Active SLAM".
The layers, bottom to top (docs/ARCHITECTURE.md): ``se2``, ``uncertainty``, ``autoreset`` →
``world`` → ``slam`` → ``task`` → ``policies``, ``agents``, ``viz`` → ``runs`` →
``evaluation``, ``bench``, ``report`` → ``experiments``.
"""

__version__ = "0.1.0"

ENV_ID = "activeslam/ActiveSLAM-v0"
"""The Gymnasium id of :class:`activeslam.task.gym_adapter.ActiveSLAMGymEnv`."""


def _register_gymnasium() -> None:
    # By its entry point's name: registering imports nothing of the project (idempotent).
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        # The env truncates at its own max_steps: no TimeLimit on top (max_episode_steps=None).
        gymnasium.register(
            id=ENV_ID,
            entry_point="activeslam.task.gym_adapter:ActiveSLAMGymEnv",
            vector_entry_point="activeslam.task.gym_adapter:ActiveSLAMVectorEnv",
            max_episode_steps=None,
        )


_register_gymnasium()
