"""Small pure-JAX environments for checking the learners (gymnax-1.0 style)."""

from activeslam.agents.envs.cartpole import CartPole, CartPoleParams, CartPoleState

__all__ = ["CartPole", "CartPoleParams", "CartPoleState"]
