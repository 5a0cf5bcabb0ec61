"""Raw data set adapters (one file per source layout) and the one writer they all share."""
