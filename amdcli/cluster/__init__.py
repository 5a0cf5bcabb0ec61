"""`amd cluster`: encode samples with a run's encoder, K-means them, and report how the tail tags spread."""
