"""activeslam: active SLAM with deep reinforcement learning in pure JAX.

After Placed & Castellanos (2020), "A Deep Reinforcement Learning Approach for Active SLAM".
"""

__version__ = "0.1.0"
