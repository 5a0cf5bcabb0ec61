"""Configs of the model and its losses: ModelConfig, LossConfig, ContrastiveConfig (+ AugmentConfig in it).

Defaults suit a CPU and the ETH/UCY setting (K = 20 modes); for nuScenes set `model.num_modes = 10`.
Values the paper gives are marked "(paper)"; everything else is our choice, argued in docs/model.md.
TOML has no null, so "unset" is written as a sentinel (0 or -1) where a field needs one.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class ModelConfig:
    """Sizes of the network (paper Fig. 2a)."""

    hidden_dim: int = 64            # D, every encoder's feature size
    num_heads: int = 4              # heads of every multi-head attention
    num_modes: int = 20             # K latent mode queries (20 for ETH/UCY best-of-20; >= 10 for nuScenes)
    encoder_layers: int = 1         # TrEnc (phi_T) layers over the history steps
    scene_layers: int = 1           # self-attention layers over the merged target/neighbour/lane tokens
    embedding_dim: int = 64         # size of the L2-normalised contrastive embedding (projection head output)
    dropout: float = 0.0             # off by default: ~8 % of CPU time at 0.1; TA and the contrastive terms regularise
    min_scale: float = 1e-3         # floor of the Laplace scales, metres
    refine: bool = False            # propose-then-refine: a second stage corrects each path (amdcli/model/refinement.py)


@dataclass
class LossConfig:
    """L_task = target_weight L_target + gamma1 L_reg + gamma2 L_cls; L = L_task + lambda1 L_moco + lambda2 L_dcl."""

    target_weight: float = 1.0      # weight of L_target (1 in the paper's sum)
    target_fde_weight: float = 0.0  # L_target = winner ADE + this x winner FDE (an endpoint-leaning variant)
    gamma1: float = 1.0             # L_reg, winner-takes-all Laplace NLL (paper)
    gamma2: float = 0.5             # L_cls, mode classification (paper)
    lambda1: float = 1.0            # L_moco (paper)
    lambda2: float = 0.1            # L_dcl (paper)
    winner: str = "ade"             # how the winning mode is chosen: "ade" or "fde" to the ground truth
    cls_target: str = "soft"        # L_cls towards "soft" targets softmax(-error / T) (HiVT) or the "hard" winner
    cls_temperature_m: float = 0.2  # T of the soft targets, metres (HiVT uses 1 for vehicles)
    # nested winner-takes-all: for each k, the winner among the first k modes also gets L_target and L_reg,
    # so modes 0..k-1 are a best-of-k set of their own (e.g. [1, 5]: minFDE_1, minADE_5 / MR_5; docs/model.md)
    nested_modes: list[int] = field(default_factory=list)


@dataclass
class AugmentConfig:
    """Trajectory augmentation (TA) and random rotation; parameters for 8-20 point tracks in metres.

    TrajCL's values are for long city GPS traces (epsilon 100 m, sigma 50 m); these are rescaled to
    pedestrians walking ~0.5 m per 0.4 s step (ETH/UCY) and stay sensible for vehicles (nuScenes).
    """

    p_apply: float = 0.5            # each of the four is drawn independently with this probability;
                                    # a sample that drew none gets one at random (a non-empty subset per sample)
    simplify_epsilon_m: float = 0.1  # Ramer-Douglas-Peucker tolerance
    shift_sigma_m: float = 0.1      # std of the Gaussian offset added to each valid point
    mask_ratio: float = 0.3         # share of the valid points dropped (never the last observed one)
    subset_ratio: float = 0.7       # length of the contiguous window kept, as a share of T_h
    query_p: float = 0.0            # TA on the query view too: the share of samples whose history the predictor
                                    # (and q) sees augmented; 0 = only the key view (docs/model.md "Two views")
    random_rotation: bool = False   # rotate each training sample's whole scene by a random angle
    rotation_max_deg: float = 180.0  # the angle is uniform in [-max, max]
    random_mirror: bool = False     # reflect each training sample's whole scene, y -> -y, with probability 1/2
    random_scale: bool = False      # scale each training sample's whole scene by a log-uniform factor in
    scale_min: float = 0.5          # [scale_min, scale_max] (faster / slower walkers; docs/experiments.md)
    scale_max: float = 2.0


@dataclass
class ContrastiveConfig:
    """MoCo-DT, iterative clustering and DCL (paper Fig. 2b, 2c)."""

    queue_size: int = 4096          # keys kept; must stay below the training set size (MODELLING.md)
    top_k: int = 256                # K hard negatives taken from the queue (0 = all of it)
    moco_temperature: float = 0.07  # tau of L_moco
    dcl_temperature: float = 0.07   # tau of L_dcl
    alpha: float = 0.11             # DCL weight of the sample's own augmented view (DSCL beta = 8)
    m_early: float = 0.95           # momentum while progress t/T < stage_boundaries[0] (paper)
    m_mid: float = 0.99             # ... while stage_boundaries[0] <= t/T < stage_boundaries[1] (paper)
    m_late: float = 0.999           # ... from stage_boundaries[1] on (paper)
    stage_boundaries: list[float] = field(default_factory=lambda: [1.0 / 3.0, 2.0 / 3.0])
    n_clusters: int = 20            # k of the iterative-clustering k-means (pseudo-labels)
    kmeans_n_init: int = 1          # k-means restarts (k-means++ seeding); more is slower
    # what the pseudo-labels cluster: "embedding" (the model's contrastive feature), "motion" (the window's
    # future minus its constant-velocity extrapolation; fixed), "motion+embedding" (motion first, then IC on
    # both side by side); amdcli/contrastive/motion_labels.py, docs/model.md "Pseudo-labels"
    label_source: str = "embedding"
    motion_stride: int = 2          # every this many future steps form the motion descriptor
    diag_every: int = 50            # contrastive-to-task gradient diagnostics every this many steps (0 = off)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
