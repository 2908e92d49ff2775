"""Benchmarks behind ``python -m experiments.benchmark`` and docs/BENCHMARKS.md: the world
against a NumPy one and ray-casting accuracy (``world``), the world with the filter
(``slam``), the fused learner (``learner``) beside Stable-Baselines3 (``sb3_reference``), and
CARMEN logs recorded from simulated drives (``synthetic_logs``)."""
