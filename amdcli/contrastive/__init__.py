"""Contrastive machinery: MoCo-DT (momentum key encoder, queue, Top-K negatives) and iterative clustering."""
