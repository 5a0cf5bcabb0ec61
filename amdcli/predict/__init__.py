"""`amd predict`: multimodal trajectories from an AMD checkpoint or a baseline, written to predictions.parquet."""
