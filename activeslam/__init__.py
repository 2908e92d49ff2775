"""activeslam: active SLAM with deep reinforcement learning in pure JAX.

After Placed & Castellanos (2020), "A Deep Reinforcement Learning Approach for Active SLAM".
"""

__version__ = "0.1.0"

import activeslam.world.gym_adapter  # noqa: E402,F401  (registers "activeslam/ActiveSLAM-v0" with Gymnasium)
