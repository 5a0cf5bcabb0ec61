"""The figures that say whether AMD's contrastive parts act (amdcli/contrastive/diagnostics.py), on hand-made cases."""

import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from amdcli.losses.dcl_loss import dcl_loss
from amdcli.losses.moco_loss import moco_loss
from amdcli.contrastive.diagnostics import (STATE_TAGS, chance_losses, gradient_alignment, label_diagnostics,
                                            queue_diagnostics, tail_tags)


def test_cluster_sizes_entropy_and_the_tail_in_small_clusters():
    # 90 samples in cluster 0, 10 in cluster 1; the Top 1 % (one sample) and Top 5 % (five) lie in cluster 1
    labels = np.array([0] * 90 + [1] * 10)
    top1 = np.zeros(100, bool); top1[95] = True
    top5 = np.zeros(100, bool); top5[95:] = True
    tags = {"top_1pct": top1, "top_5pct": top5, "state": np.zeros(100, int)}
    d = label_diagnostics(labels, tags)
    assert d["label_max_share"] == 0.9 and d["label_min_share"] == 0.1
    h = -(0.9 * math.log(0.9) + 0.1 * math.log(0.1)) / math.log(2)
    assert math.isclose(d["label_entropy"], h)
    assert d["label_small_share"] == 0.1 and d["label_small_top1"] == 1.0 and d["label_small_top5"] == 1.0
    assert d["label_nmi_top5"] > 0.3 and d["label_nmi_state"] == 0.0


def test_balanced_clusters_unrelated_to_the_tail():
    labels = np.arange(100) % 4                                       # four equal clusters
    top5 = np.zeros(100, bool); top5[[0, 1, 2, 3]] = True             # one tail sample in each
    d = label_diagnostics(labels, {"top_1pct": top5, "top_5pct": top5, "state": np.zeros(100, int)})
    assert math.isclose(d["label_entropy"], 1.0) and d["label_nmi_top5"] < 1e-9
    assert d["label_small_share"] == 0.25                             # no cluster below 10 %: the smallest one
    assert d["label_small_top5"] == 0.25


def test_unlabelled_samples_are_left_out_and_no_labels_give_nothing():
    assert label_diagnostics(np.full(5, -1), None) == {}
    d = label_diagnostics(np.array([-1, 0, 0, 1]), None)
    assert math.isclose(d["label_max_share"], 2 / 3) and "label_nmi_top1" not in d


def test_chance_losses_match_the_losses_on_equal_similarities():
    b, q, k, d = 4, 12, 5, 8
    z = torch.zeros(b, d); z[:, 0] = 1.0                              # every embedding the same
    queue = torch.zeros(q, d); queue[:, 0] = 1.0
    c = chance_losses(b, q, k)
    assert math.isclose(float(moco_loss(z, z, torch.ones(b, k), 0.07)), c["moco_chance"], rel_tol=1e-5)
    labels = torch.tensor([0, 0, 1, 1])
    l_dcl = dcl_loss(z, z, queue, labels, torch.full((q,), 2), 0.11, 0.07)
    assert math.isclose(float(l_dcl), c["dcl_chance"], rel_tol=1e-5)
    assert chance_losses(b, q, 0)["moco_chance"] == math.log(1 + q)   # top_k 0 = the whole queue


def test_gradient_ratio_and_cosine_on_shared_parameters_only():
    trunk = torch.nn.Parameter(torch.tensor([1.0, 2.0]))
    head = torch.nn.Parameter(torch.tensor([3.0]))                    # reached by the task alone
    task = (trunk * torch.tensor([1.0, 0.0])).sum() + 10 * head.sum()  # d/dtrunk = (1, 0)
    contrastive = (trunk * torch.tensor([1.0, 1.0])).sum() * 2        # d/dtrunk = (2, 2)
    ratio, cos = gradient_alignment(task, contrastive, [trunk, head])
    assert math.isclose(ratio, math.sqrt(8)) and math.isclose(cos, 1 / math.sqrt(2))
    (task + contrastive).backward()                                   # the graph is still there for the step
    assert trunk.grad.tolist() == [3.0, 2.0]


def test_tail_tags_align_by_sample_id(tmp_path):
    cols = {"sample_id": ["b", "a", "c"], "top_1pct": [True, False, False], "top_5pct": [True, True, False]}
    cols.update({n: [False, False, n == "sharp_turn"] for n in STATE_TAGS})
    pq.write_table(pa.table(cols), tmp_path / "tails.parquet")
    tags = tail_tags(tmp_path, np.array(["a", "b", "c"]))
    assert tags["top_1pct"].tolist() == [False, True, False] and tags["top_5pct"].tolist() == [True, True, False]
    assert tags["state"].tolist() == [0, 0, 4]
    assert tail_tags(tmp_path, np.array(["a", "x"])) is None and tail_tags(tmp_path / "none", np.array(["a"])) is None


def test_tail_silhouette_is_high_where_the_tail_has_its_own_region():
    from amdcli.contrastive.diagnostics import tail_silhouette

    rng = np.random.default_rng(0)
    rest = rng.normal([1.0, 0.0], 0.05, (200, 2))
    tail = rng.normal([0.0, 1.0], 0.05, (20, 2))
    flag = np.r_[np.zeros(200, bool), np.ones(20, bool)]
    assert tail_silhouette(np.r_[rest, tail], flag) > 0.8
    mixed = rng.normal([1.0, 1.0], 0.3, (220, 2))
    assert tail_silhouette(mixed, flag) < 0.1                 # a random minority: no region of its own
    assert math.isnan(tail_silhouette(mixed, np.zeros(220, bool)))


def test_queue_hard_negatives_and_dcl_positives_on_a_hand_made_queue():
    # training set of 6 samples, 1 and 4 in the Top 5 %; the queue holds samples 0, 1, 4 and one empty slot
    tail = torch.tensor([False, True, False, False, True, False])
    labels = torch.tensor([0, 1, 0, 1, 1, -1])
    queue_index = torch.tensor([0, 1, 4, -1])
    e = torch.eye(3)
    queue = torch.stack([e[0], e[1], e[2], e[0]])                     # [Q, D]
    q = torch.stack([e[1], e[0]])                                     # query 0 is like queue key 1, query 1 like key 0
    anchors = torch.tensor([4, 2])                                    # a tail anchor, then a head anchor
    exclude = torch.tensor([[False, False, True, False], [False] * 4])  # anchor 4's own key is no negative
    d = queue_diagnostics(q, queue, queue_index, exclude, 1, anchors, tail, labels)
    assert math.isclose(d["queue_top5"], 2 / 3)                       # the empty slot does not count
    assert d["hard_top5_tail"] == 1.0 and d["hard_top5_head"] == 0.0  # hardest: key 1 (tail) and key 0 (head)
    # |P_i|: anchor 4 (label 1) has no other anchor of label 1 and queue keys 1, 4 -> 2; anchor 2 (label 0) key 0 -> 1
    assert d["dcl_pos_tail"] == 2.0 and d["dcl_pos_head"] == 1.0
    wide = queue_diagnostics(q, queue, queue_index, exclude, 0, anchors, tail)   # top_k 0: the whole queue
    assert math.isclose(wide["hard_top5_tail"], 1 / 2) and math.isclose(wide["hard_top5_head"], 2 / 3)
    assert "dcl_pos_tail" not in wide
