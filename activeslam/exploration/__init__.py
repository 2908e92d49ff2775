"""Exploration rollouts and their scores: ``metrics`` (pure NumPy per-episode metrics of the
recorded decisions, coverage curves, and bootstrap confidence intervals with their verdicts)."""
