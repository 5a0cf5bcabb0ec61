"""`amd evaluate`: metrics, subsets, the paper's tables, reports and figures."""
