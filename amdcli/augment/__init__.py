"""Batch-time augmentations of trajectories (TA: Simplify, Shift, Mask, Subset; random scene rotation)."""
