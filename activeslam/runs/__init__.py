"""Training runs: configuration (``config``: ExperimentConfig, presets, ``--set``), building
(``build``: envs, learner, trainer), the loop (``experiment``), checkpoints (``checkpoints``:
orbax, ``load_policy``), files (``logs``: CSV, npz, TensorBoard) and the machine line (``machine``)."""
