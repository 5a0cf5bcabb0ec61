"""ClusterConfig: what `amd cluster` reads (TOML via --config, key=value via --set); saved as cluster.toml."""

from __future__ import annotations

from dataclasses import dataclass

from amdcli.errors import AmdInputError


@dataclass
class ClusterConfig:
    part: str = ""              # "" = the part DATA_DIR is, else the part the run trained on
    checkpoint: str = "best"    # "best", "last" (of RUN_DIR) or a path to a checkpoint
    n_clusters: int = 0         # 0 = the run's contrastive.n_clusters (the k of its iterative clustering)
    seed: int = -1              # -1 = the run's seed
    tails: str = ""             # "" = tails.parquet beside the part's agents.parquet, where present
    tsne_samples: int = 2000    # t-SNE runs on an evenly spaced subsample of at most this many samples
    tsne_perplexity: float = 30.0
    batch_size: int = 512
    device: str = "cpu"

    def check(self) -> None:
        """Refuse out-of-range settings, naming every one."""
        bad = [k for k, ok in (("n_clusters", self.n_clusters >= 0), ("seed", self.seed >= -1),
                               ("tsne_samples", self.tsne_samples >= 1), ("tsne_perplexity", self.tsne_perplexity > 0),
                               ("batch_size", self.batch_size >= 1)) if not ok]
        if bad:
            raise AmdInputError(None, f"config: {', '.join(f'{k}={getattr(self, k)!r}' for k in bad)} out of range "
                                      "(n_clusters >= 0, seed >= -1, tsne_samples >= 1, tsne_perplexity > 0, "
                                      "batch_size >= 1)")
