"""The AMD network (paper Fig. 2a): agent and lane encoders, scene interaction, multi-modal decoder."""
