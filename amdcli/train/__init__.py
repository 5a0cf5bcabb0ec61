"""Training: the one loop for every ablation, its config, checkpoints, metrics and DDP helpers."""
